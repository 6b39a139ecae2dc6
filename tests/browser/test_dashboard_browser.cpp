// The dashboard in a real browser (Debian's headless Chromium through chromedriver):
//  - the live view during a journey of the real four-process loop (safescad-up on a
//    private domain) shows the level, alerts and table that the loop's own summary and
//    counters report;
//  - the front explorer on a real safescad-synth search output shows a selected member's
//    table grid exactly as its table file has it.
// Screenshots go to the build tree (tests/browser/artefacts/).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/launcher/process.hpp"
#include "webdriver.hpp"

using namespace safescad;
using namespace safescad::testing;
namespace fs = std::filesystem;

namespace {
const std::string kBin = SAFESCAD_BIN_DIR;
const std::string kArtefacts = SAFESCAD_ARTEFACT_DIR;

std::string test_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string d = ::testing::TempDir() + "safescad-browser-" + std::to_string(getpid()) + "-" + info->name();
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Starts safescad-dashboard on a free port and returns it once it prints its address.
struct Dashboard {
  std::unique_ptr<launcher::ChildProcess> proc;
  int port = 0;
  Dashboard(const std::string& dir, std::vector<std::string> args) {
    args.insert(args.begin(), {kBin + "/safescad-dashboard", "--port", "0"});
    proc = std::make_unique<launcher::ChildProcess>("dashboard", args, dir + "/dashboard.log");
    const std::regex re("safescad-dashboard: http://127\\.0\\.0\\.1:([0-9]+)/");
    for (int i = 0; i < 200 && port == 0; ++i) {
      std::ifstream in(dir + "/dashboard.log");
      const std::string log((std::istreambuf_iterator<char>(in)), {});
      std::smatch m;
      if (std::regex_search(log, m, re))
        port = std::stoi(m[1]);
      else
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (proc->poll()) break;
    }
    if (port == 0) throw std::runtime_error("safescad-dashboard did not start:\n" + proc->log_tail());
  }
  std::string url(const std::string& path) const { return "http://127.0.0.1:" + std::to_string(port) + path; }
  ~Dashboard() { proc->stop(3000); }
};

std::string text_of(Browser& b, const std::string& id) {
  return b.run("const e = document.getElementById(arguments[0]); return e ? e.textContent : null;", {id})
      .get<std::string>();
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))];
}
}  // namespace

TEST(Browser, LiveViewShowsWhatTheLoopsSummarySays) {
  const std::string dir = test_dir();
  use_loopback_dds();
  const uint32_t domain = private_domain(61);
  const double journey = 150, scale = 25;
  // A scripted driver: attentive, semi, then inattentive long past tau = 15 s (a transition
  // demand and an MRM), attentive again at the end.
  const std::string script = "0:A,20:S,50:I,100:A";
  Dashboard dash(dir, {"--domain", std::to_string(domain), "--time-scale", std::to_string(scale), "--journey",
                       std::to_string(journey), "--stats", dir + "/dashboard.stats.json"});
  Browser b(dir + "/browser");
  b.open(dash.url("/"));
  ASSERT_TRUE(b.wait_for("document.getElementById('status').textContent === 'live'", 15)) << text_of(b, "status");

  launcher::ChildProcess up(
      "up",
      {kBin + "/safescad-up", "--domain", std::to_string(domain), "--journey", std::to_string(journey), "--time-scale",
       std::to_string(scale), "--driver-script", script, "--startup", "1.5", "--summary", dir + "/summary.json",
       "--log-dir", dir + "/up", "--quiet"},
      dir + "/up.log");
  // The live view follows the journey while it runs: the level turns I in the middle.
  ASSERT_TRUE(
      b.wait_for("document.body.dataset.live === '1' && document.getElementById('level').textContent === 'I'", 30))
      << "level shown: " << text_of(b, "level");
  EXPECT_EQ(text_of(b, "truth"), "I");
  ASSERT_TRUE(b.wait_for("document.getElementById('mrm').textContent.startsWith('ACTIVE')", 30)) << text_of(b, "mrm");
  fs::create_directories(kArtefacts);
  b.screenshot(kArtefacts + "/live-during-mrm.png");
  // The driver is attentive again for the journey's last 50 s: alerts off (attentive
  // reset), nominal speed.
  ASSERT_TRUE(
      b.wait_for("document.getElementById('level').textContent === 'A' && "
                 "document.getElementById('acoustic').textContent === 'off' && "
                 "document.getElementById('setpoint').textContent === '60'",
                 30))
      << "level " << text_of(b, "level") << " acoustic " << text_of(b, "acoustic") << " set-point "
      << text_of(b, "setpoint");
  EXPECT_EQ(text_of(b, "truth"), "A");
  EXPECT_EQ(text_of(b, "mrm"), "no");
  b.screenshot(kArtefacts + "/live-attentive-again.png");

  int rc = -1;
  for (int i = 0; i < 600; ++i) {
    if (auto r = up.poll()) {
      rc = *r;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_EQ(rc, 0) << up.log_tail();
  std::ifstream in(dir + "/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  const auto sent = [&](const char* topic) { return s["topics"][topic]["sent"].get<uint64_t>(); };

  // Once the page has every plan and command the loop sent, what it shows is the loop's
  // own account of the journey.
  const std::string plans = std::to_string(sent("safescad_Plan")),
                    commands = std::to_string(sent("safescad_ActuatorCommand"));
  ASSERT_TRUE(b.wait_for("document.getElementById('plans').textContent === '" + plans +
                             "' && document.getElementById('commands').textContent === '" + commands + "'",
                         10))
      << "page: plans " << text_of(b, "plans") << " commands " << text_of(b, "commands") << "; summary: plans " << plans
      << " commands " << commands;
  // (The level shown now is the analyser's "unknown": safescad-up stops the monitor first,
  // and the analyser reports stale data as unknown until it is stopped itself.)
  EXPECT_EQ(text_of(b, "alerts-raised"), std::to_string(s["alerts_raised"].get<uint64_t>()));
  EXPECT_GT(s["alerts_raised"].get<uint64_t>(), 0u);
  EXPECT_EQ(text_of(b, "td-count"), std::to_string(s["transition_demands"].get<uint64_t>()));
  EXPECT_EQ(text_of(b, "mrm-count"), std::to_string(s["mrms"].get<uint64_t>()));
  EXPECT_GE(s["mrms"].get<uint64_t>(), 1u);
  EXPECT_EQ(text_of(b, "table-id"), s["active_table"]["id"].get<std::string>());
  EXPECT_EQ(text_of(b, "table-version"), std::to_string(s["active_table"]["version"].get<uint32_t>()));
  // Every Attentiveness sample the analyser sent reached the dashboard, none lost.
  const auto health = b.run(
      "return Array.from(document.querySelectorAll('#health tbody tr')).map(r => "
      "Array.from(r.cells).map(c => c.textContent));");
  bool saw_att = false;
  for (const auto& row : health)
    if (row[0] == "Attentiveness") {
      saw_att = true;
      EXPECT_EQ(row[2].get<std::string>(), std::to_string(sent("safescad_Attentiveness")));
      EXPECT_EQ(row[3].get<std::string>(), "0");
    }
  EXPECT_TRUE(saw_att);
  // Accrued objectives beside the simulator's: same rewards, same journey.
  const double nuisance = std::stod(text_of(b, "acc-nuisance")), risk = std::stod(text_of(b, "acc-risk"));
  EXPECT_NEAR(nuisance, s["nuisance"].get<double>(), 0.02 * s["nuisance"].get<double>() + 1.0);
  EXPECT_NEAR(risk, s["risk"].get<double>(), 0.02 * s["risk"].get<double>() + 1.0);
  // Nothing was fetched from anywhere but the dashboard.
  const auto origins = b.run("return performance.getEntriesByType('resource').map(e => new URL(e.name).origin);");
  for (const auto& o : origins) EXPECT_EQ(o.get<std::string>(), dash.url(""));
  // Sample-to-page latency while the journey ran (docs/dashboard.md).
  const std::vector<double> lat = b.run("return window.__latencies;").get<std::vector<double>>();
  const std::vector<double> old = b.run("return window.__oldest_latencies;").get<std::vector<double>>();
  std::printf(
      "update latency sample -> page over %zu updates: newest sample median %.0f ms, p95 %.0f ms, max %.0f ms; "
      "oldest sample median %.0f ms, p95 %.0f ms, max %.0f ms\n",
      lat.size(), percentile(lat, 0.5), percentile(lat, 0.95), percentile(lat, 1.0), percentile(old, 0.5),
      percentile(old, 0.95), percentile(old, 1.0));
  ASSERT_FALSE(old.empty());
  EXPECT_LT(percentile(old, 0.95), 1000.0);  // the goal: within 1 s of the sample
  b.screenshot(kArtefacts + "/live-end.png");
}

TEST(Browser, FrontExplorerGridMatchesTheTableFile) {
  const std::string dir = test_dir();
  launcher::ChildProcess synth("synth",
                               {kBin + "/safescad-synth", "search", "--out", dir + "/front", "--population", "24",
                                "--generations", "8", "--seed", "3"},
                               dir + "/synth.log");
  int rc = -1;
  for (int i = 0; i < 600 && rc < 0; ++i) {
    if (auto r = synth.poll())
      rc = *r;
    else
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(rc, 0) << synth.log_tail();
  std::ifstream fj(dir + "/front/front.json");
  const nlohmann::json front = nlohmann::json::parse(fj);
  const size_t n = front["members"].size();
  ASSERT_GE(n, 3u);

  Dashboard dash(dir, {"--domain", std::to_string(private_domain(62)), "--front", dir + "/front"});
  Browser b(dir + "/browser");
  b.open(dash.url("/front"));
  ASSERT_TRUE(b.wait_for("document.body.dataset.ready === '1'", 15));
  // Every member is drawn in all three projections, and the shipped default and the two
  // shipped front controllers are marked.
  for (const char* plot : {"plot-0-1", "plot-0-2", "plot-1-2"})
    EXPECT_EQ(
        b.run(std::string("return document.querySelectorAll('#") + plot + " [data-key^=\"m\"]').length;").get<size_t>(),
        n);
  EXPECT_EQ(b.run("return document.querySelectorAll('#plot-1-2 path.mark.default').length;").get<int>(), 1);
  EXPECT_EQ(b.run("return document.querySelectorAll('#plot-1-2 path.mark').length;").get<int>(), 3);
  // Axis ticks are 1-2-5 multiples.
  const auto ticks =
      b.run("return Array.from(document.querySelectorAll('#plot-0-2 text.tick')).map(t => t.textContent);");
  ASSERT_GE(ticks.size(), 4u);
  for (const auto& t : ticks)
    EXPECT_TRUE(std::regex_match(t.get<std::string>(), std::regex("-?[0-9]+(\\.[0-9]+)?"))) << t;

  // Hover a member, then select it by a real click: one that no other point covers.
  const auto free_keys = b.run(
      "return Array.from(document.querySelectorAll('#plot-0-1 circle.member')).filter(c => {"
      " const r = c.getBoundingClientRect();"
      " return document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2) === c; }).map(c => "
      "+c.dataset.key.slice(1));");
  ASSERT_FALSE(free_keys.empty());
  const size_t k = free_keys[free_keys.size() / 2].get<size_t>();
  const std::string key = "m" + std::to_string(k);
  const std::string el = b.find("#plot-0-1 [data-key='" + key + "']");
  ASSERT_FALSE(el.empty());
  b.hover(el);
  ASSERT_TRUE(b.wait_for("document.getElementById('hover').style.display === 'block'", 5));
  const std::string hover = text_of(b, "hover");
  EXPECT_NE(hover.find(front["members"][k]["id"].get<std::string>()), std::string::npos) << hover;
  EXPECT_NE(hover.find("nuisance"), std::string::npos);
  try {
    b.click(el);
  } catch (const std::exception& e) {
    // Another point drawn on top took the click: select through the same handler.
    std::printf("click intercepted (%s); dispatching it on the element\n", e.what());
    b.run("document.querySelector(\"#plot-0-1 [data-key='" + key + "']\").dispatchEvent(new MouseEvent('click'));");
  }
  ASSERT_TRUE(b.wait_for("!document.getElementById('selected').hidden", 5));

  const std::string file = dir + "/front/" + front["members"][k]["table"].get<std::string>();
  auto table = load_table_file(file);
  ASSERT_TRUE(table) << table.error().message;
  const auto cells = b.run(
      "return Array.from(document.querySelectorAll('#grid td.cell')).map(c => "
      "[+c.dataset.level, +c.dataset.combination, +c.dataset.option, c.textContent]);");
  ASSERT_EQ(cells.size(), table->options.size());
  const char* combos[8] = {"– / 60", "– / 30", "H / 60", "H / 30", "A / 60", "A / 30", "A+H / 60", "A+H / 30"};
  for (size_t i = 0; i < cells.size(); ++i) {
    const int level = cells[i][0], comb = cells[i][1], option = cells[i][2];
    EXPECT_EQ(level, 1 + static_cast<int>(i) / 8);
    EXPECT_EQ(comb, static_cast<int>(i) % 8);
    EXPECT_EQ(option, table->next(level, comb)) << "cell " << i;
    EXPECT_EQ(cells[i][3].get<std::string>(), combos[option]) << "cell " << i;
  }
  EXPECT_EQ(text_of(b, "publish"), "safescad-table publish " + fs::absolute(file).lexically_normal().string() +
                                       " --domain " + std::to_string(private_domain(62)));
  EXPECT_NE(text_of(b, "sel-id").find(table->id), std::string::npos);
  fs::create_directories(kArtefacts);
  b.screenshot(kArtefacts + "/front-selected.png");
}
