// The self-contained reports in a real browser (Debian's headless Chromium through
// chromedriver), opened as file:// pages with no server anywhere:
//  - safescad-up --report after a real short journey of the four-process loop: the
//    timelines drawn match the loop's own summary (true level segments, alert marks,
//    transition demand and MRM marks, the table);
//  - safescad-validate --report: measured against predicted as the JSON report says.
// Screenshots go to the build tree (tests/browser/artefacts/).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include "loop_harness.hpp"
#include "safescad/dashboard/report.hpp"
#include "safescad/launcher/process.hpp"
#include "webdriver.hpp"

using namespace safescad;
using namespace safescad::testing;
namespace fs = std::filesystem;

namespace {
const std::string kBin = SAFESCAD_BIN_DIR;
const std::string kArtefacts = SAFESCAD_ARTEFACT_DIR;

std::string report_test_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string d = ::testing::TempDir() + "safescad-report-" + std::to_string(getpid()) + "-" + info->name();
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int wait_exit(launcher::ChildProcess& p, double timeout_s) {
  for (int i = 0; i < static_cast<int>(timeout_s * 10); ++i) {
    if (auto r = p.poll()) return *r;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return -1;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

size_t count(Browser& b, const std::string& css) {
  return b.run("return document.querySelectorAll(arguments[0]).length;", {css}).get<size_t>();
}

std::string text_by_id(Browser& b, const std::string& id) {
  return b.run("const e = document.getElementById(arguments[0]); return e ? e.textContent : null;", {id})
      .get<std::string>();
}

// The page may fetch nothing: a fetch from it is refused by its own CSP (connect-src, from
// default-src 'none'), and it loaded no resource.
void expect_nothing_fetched(Browser& b) {
  EXPECT_EQ(b.run("return performance.getEntriesByType('resource').length;").get<int>(), 0);
  const std::string violated =
      b.run(
           "return new Promise(done => {"
           " document.addEventListener('securitypolicyviolation', e => done(e.effectiveDirective), {once: true});"
           " fetch('http://127.0.0.1:9/report-probe').catch(() => {});"
           " setTimeout(() => done('no violation'), 3000); });")
          .get<std::string>();
  EXPECT_EQ(violated, "connect-src");
}
}  // namespace

TEST(BrowserReport, JourneyReportShowsWhatTheLoopsSummarySays) {
  const std::string dir = report_test_dir();
  use_loopback_dds();
  const double journey = 120, scale = 30;
  // Attentive, semi, inattentive past tau = 15 s (a transition demand and an MRM), attentive;
  // with safescad-adapt, whose rate estimate the report draws too.
  launcher::ChildProcess up(
      "up",
      {kBin + "/safescad-up", "--domain", std::to_string(private_domain(63)), "--journey", std::to_string(journey),
       "--time-scale", std::to_string(scale), "--driver-script", "0:A,20:S,45:I,90:A", "--startup", "1.5", "--summary",
       dir + "/summary.json", "--log-dir", dir + "/up", "--adapt", "--report", dir + "/journey.html",
       // The oracle (not the default dnn): the reported levels below are then the script's, a
       // hop behind, from the first sample on (the dnn's window starts with unknown).
       "--analyser", "oracle"},
      dir + "/up.log");
  ASSERT_EQ(wait_exit(up, 60), 0) << up.log_tail(40);
  const nlohmann::json s = read_json(dir + "/summary.json");
  ASSERT_TRUE(fs::exists(dir + "/journey.html")) << up.log_tail(40);
  std::printf("journey report: %.0f kB\n", static_cast<double>(fs::file_size(dir + "/journey.html")) / 1024.0);

  Browser b(dir + "/browser");
  b.open("file://" + dir + "/journey.html");
  ASSERT_TRUE(b.wait_for("document.body.dataset.ready === '1'", 15));
  // The true level as the simulator drove it: one segment per level held.
  const uint64_t changes = s["level_changes"].get<uint64_t>();
  EXPECT_EQ(changes, 3u);
  EXPECT_EQ(count(b, "#level-chart line.seg.truth"), changes + 1);
  const auto truth =
      b.run("return Array.from(document.querySelectorAll('#level-chart line.seg.truth')).map(l => l.dataset.level);");
  EXPECT_EQ(truth, nlohmann::json::parse(R"(["A", "S", "I", "A"])"));
  // The reported level: the analyser saw the same A, S, I, A (the oracle, behind by a hop).
  const auto reported = b.run(
      "return Array.from(document.querySelectorAll('#level-chart line.seg.reported')).map(l => l.dataset.level);");
  ASSERT_GE(reported.size(), 4u) << reported.dump();
  EXPECT_EQ(reported[0], "A");
  EXPECT_NE(std::find(reported.begin(), reported.end(), "I"), reported.end()) << reported.dump();
  // One mark per alert switched on, per transition demand and per MRM, as execute counted.
  EXPECT_GT(s["alerts_raised"].get<uint64_t>(), 0u);
  EXPECT_EQ(count(b, "#setpoint-chart path.alert-mark"), s["alerts_raised"].get<uint64_t>());
  EXPECT_EQ(count(b, "#setpoint-chart line.td-mark"), s["transition_demands"].get<uint64_t>());
  EXPECT_GE(s["mrms"].get<uint64_t>(), 1u);
  EXPECT_EQ(count(b, "#setpoint-chart line.mrm-mark"), s["mrms"].get<uint64_t>());
  // The state shown is the journey's at its end (the driver attentive again since 90 s, no
  // alert), not the analyser's unknown once the monitor has stopped nor the planner's answer.
  EXPECT_EQ(text_by_id(b, "level"), "A");
  EXPECT_EQ(text_by_id(b, "acoustic"), "off");
  EXPECT_EQ(text_by_id(b, "haptic"), "off");
  EXPECT_EQ(text_by_id(b, "now"), "120.0 s (journey ended)");
  EXPECT_EQ(text_by_id(b, "alerts-raised"), std::to_string(s["alerts_raised"].get<uint64_t>()));
  EXPECT_EQ(text_by_id(b, "td-count"), std::to_string(s["transition_demands"].get<uint64_t>()));
  EXPECT_EQ(text_by_id(b, "mrm-count"), std::to_string(s["mrms"].get<uint64_t>()));
  // The table and the plans.
  EXPECT_EQ(text_by_id(b, "table-id"), s["active_table"]["id"].get<std::string>());
  EXPECT_EQ(text_by_id(b, "table-version"), std::to_string(s["active_table"]["version"].get<uint32_t>()));
  EXPECT_EQ(text_by_id(b, "plans"), std::to_string(s["topics"]["safescad_Plan"]["sent"].get<uint64_t>()));
  // Objectives over the whole journey, accrued beside the table's promise, per objective.
  EXPECT_EQ(count(b, "#objectives-chart path.accrued"), 3u);
  EXPECT_EQ(count(b, "#objectives-chart path.predicted"), 3u);
  const double nuisance = std::stod(text_by_id(b, "acc-nuisance"));
  EXPECT_NEAR(nuisance, s["nuisance"].get<double>(), 0.02 * s["nuisance"].get<double>() + 1.0);
  // The report's own table of the loop's summary.
  EXPECT_EQ(count(b, "#report-summary tbody tr"), 2u);
  // Adapt ran: its last estimate, one table row per cell and one interval per cell with a
  // shipped rate, and as many personalised tables offered as adapt published.
  ASSERT_TRUE(s.contains("adaptation")) << s.dump();
  const size_t cells =
      b.run(
           "return JSON.parse(document.getElementById('report-data').textContent).state.vehicles['vehicle-1']"
           ".estimate.cells.length;")
          .get<size_t>();
  EXPECT_GT(cells, 0u);
  EXPECT_EQ(count(b, "#estimate tbody tr"), cells);
  EXPECT_FALSE(b.run("return document.getElementById('estimate-chart').hasAttribute('hidden');").get<bool>());
  EXPECT_GT(count(b, "#estimate-chart line"), 0u);
  EXPECT_EQ(count(b, "#tables tbody tr"), s["adaptation"]["tables_published"].get<uint64_t>());
  // The time axis spans the whole journey, not the live view's last 600 s.
  const auto ticks =
      b.run("return Array.from(document.querySelectorAll('#level-chart text.tick')).map(t => t.textContent);");
  EXPECT_NE(std::find(ticks.begin(), ticks.end(), "0"), ticks.end()) << ticks.dump();
  expect_nothing_fetched(b);
  fs::create_directories(kArtefacts);
  b.screenshot(kArtefacts + "/report-journey.png");
}

TEST(BrowserReport, ValidationReportShowsMeasuredAgainstPredicted) {
  const std::string dir = report_test_dir();
  const int journeys = 24;
  launcher::ChildProcess val(
      "validate",
      {kBin + "/safescad-validate", "--journeys", std::to_string(journeys), "--journey", "1800", "--seed", "11",
       "--json", dir + "/validation.json", "--report", dir + "/validation.html", "--quiet"},
      dir + "/validate.log");
  ASSERT_EQ(wait_exit(val, 60), 0) << val.log_tail(40);
  const nlohmann::json v = read_json(dir + "/validation.json");
  Browser b(dir + "/browser");
  b.open("file://" + dir + "/validation.html");
  ASSERT_TRUE(b.wait_for("document.body.dataset.ready === '1'", 15));
  EXPECT_EQ(count(b, "#vs-chart g.objective"), 3u);
  for (const char* k : {"nuisance", "progress", "risk"}) {
    const std::string g = std::string("#vs-chart g.objective[data-objective='") + k + "']";
    // One dot per journey, the measured mean and the prediction at their values.
    EXPECT_EQ(count(b, g + " circle.journey"), static_cast<size_t>(journeys)) << k;
    EXPECT_DOUBLE_EQ(
        std::stod(b.run("return document.querySelector(arguments[0]).dataset.value;", {g + " line.prediction"})
                      .get<std::string>()),
        v["objectives"][k]["predicted"].get<double>())
        << k;
    EXPECT_DOUBLE_EQ(std::stod(b.run("return document.querySelector(arguments[0]).dataset.value;", {g + " circle.mean"})
                                   .get<std::string>()),
                     v["objectives"][k]["measured"]["mean"].get<double>())
        << k;
    // The histogram holds every journey.
    EXPECT_EQ(b.run("return Array.from(document.querySelectorAll(arguments[0])).reduce((a, r) => a + "
                    "+r.dataset.count, 0);",
                    {std::string("#dist-chart g.histogram[data-objective='") + k + "'] rect.bin"})
                  .get<int>(),
              journeys)
        << k;
  }
  EXPECT_EQ(count(b, "#journeys tbody tr"), static_cast<size_t>(journeys));
  const auto rows = b.run(
      "return Array.from(document.querySelectorAll('#objectives tbody tr')).map(r => "
      "Array.from(r.cells).map(c => c.textContent));");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0][0], "nuisance");
  EXPECT_EQ(rows[0][7], v["objectives"]["nuisance"]["inside"].get<bool>() ? "yes" : "NO");
  EXPECT_NE(text_by_id(b, "report-meta").find(v["controller"].get<std::string>()), std::string::npos);
  expect_nothing_fetched(b);
  fs::create_directories(kArtefacts);
  b.screenshot(kArtefacts + "/report-validation.png");
}

TEST(BrowserReport, UnwritableReportIsRefusedBeforeTheJourney) {
  const std::string dir = report_test_dir();
  const auto t0 = std::chrono::steady_clock::now();
  launcher::ChildProcess up("up",
                            {kBin + "/safescad-up", "--domain", std::to_string(private_domain(64)), "--journey", "3600",
                             "--time-scale", "1", "--report", dir + "/no/such/dir/journey.html"},
                            dir + "/up.log");
  EXPECT_EQ(wait_exit(up, 20), 2);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 10.0);
  const std::string log = up.log_tail(10);
  EXPECT_NE(log.find("--report"), std::string::npos) << log;
  EXPECT_NE(log.find("does not exist"), std::string::npos) << log;
  launcher::ChildProcess val("validate", {kBin + "/safescad-validate", "--journeys", "1000", "--report", dir},
                             dir + "/validate.log");
  EXPECT_EQ(wait_exit(val, 20), 1);
  EXPECT_NE(val.log_tail(10).find("is a directory"), std::string::npos) << val.log_tail(10);
}

// The report's take-over countdown is execute's tau: safescad-up passes the one execute.toml in
// --config-dir sets (not the dashboard's default 15 s), and refuses a bad execute.toml before
// anything starts, naming the file and the key.
TEST(BrowserReport, JourneyReportUsesTheTakeoverWindowOfTheConfigDir) {
  const std::string dir = report_test_dir();
  use_loopback_dds();
  fs::create_directories(dir + "/conf");
  std::ofstream(dir + "/conf/execute.toml") << "takeover_window_s = 7.5\n";
  launcher::ChildProcess up("up",
                            {kBin + "/safescad-up", "--domain", std::to_string(private_domain(65)), "--journey", "20",
                             "--time-scale", "20", "--startup", "1.5", "--config-dir", dir + "/conf", "--summary",
                             dir + "/summary.json", "--log-dir", dir + "/up", "--report", dir + "/journey.html"},
                            dir + "/up.log");
  ASSERT_EQ(wait_exit(up, 60), 0) << up.log_tail(40);
  std::ifstream in(dir + "/journey.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto read = dashboard::report_data(html);
  ASSERT_TRUE(read.ok()) << read.error().message;
  const nlohmann::json& data = *read;
  EXPECT_DOUBLE_EQ(data["state"]["config"]["takeover_window_s"].get<double>(), 7.5) << data["state"]["config"];
  // The executor ran with the same tau (its log prints its effective configuration).
  std::ifstream elog(dir + "/up/execute.log");
  const std::string exec_log((std::istreambuf_iterator<char>(elog)), std::istreambuf_iterator<char>());
  EXPECT_NE(exec_log.find("takeover_window_s=7.5"), std::string::npos) << exec_log.substr(0, 2000);

  std::ofstream(dir + "/conf/execute.toml") << "takeover_window_s = 9000\n";
  launcher::ChildProcess bad("bad",
                             {kBin + "/safescad-up", "--domain", std::to_string(private_domain(66)), "--journey", "20",
                              "--config-dir", dir + "/conf", "--report", dir + "/bad.html"},
                             dir + "/bad.log");
  EXPECT_EQ(wait_exit(bad, 20), 2);
  const std::string log = bad.log_tail(10);
  EXPECT_NE(log.find("execute.toml"), std::string::npos) << log;
  EXPECT_NE(log.find("takeover_window_s"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir + "/bad.html"));
}
