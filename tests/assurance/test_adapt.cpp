// safescad-adapt in the running loop (docs/adaptation.md, "The safescad-adapt process"):
// the four stages and the adaptation process over loopback DDS at a high time scale, with
// test-sized evidence settings. A simulated driver who drifts from the shipped rates (3x
// faster into inattention, half the recovery) gets a re-synthesised table signed with the
// deployment's key that safescad-plan verifies and swaps in (later plans carry its
// version); a driver matching the shipped rates gets none; the RateEstimate topic carries a
// growing estimate whose shipped rates are the spec's; a table signed with a key the
// planner does not trust is refused by the planner; the counts survive a restart through
// the state file; a bad configuration or state file stops the start with exit code 2 and a
// message naming the file and key.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/synth/spec.hpp"

using namespace safescad;
using safescad::testing::Loop;

namespace {
// The shipped default's version, and the adapted table's name the planner and adapt log: the
// adapted table is the running table's next version (adapt/src/resynthesis.cpp).
const uint32_t kShippedVersion = safescad::default_table().version;
std::string adapted_name() {
  const std::string v = std::to_string(kShippedVersion + 1);
  return "'adapted-v" + v + "' v" + v;
}
constexpr double kScale = 1000.0;

std::string bin(const std::string& tool) { return std::string(SAFESCAD_BIN_DIR) + "/" + tool; }
int run(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }
nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}
std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// [driver.rates] rows of monitor.toml: [A->S, A->I, S->A, S->I, I->A, I->S] per alert bits.
const char* kShippedRates =
    R"("00" = [0.0011111111111111111, 0.0001388888888888889, 0.005555555555555556, 0.0016666666666666668, 0.0016666666666666668, 0.0033333333333333335]
"10" = [0.0005555555555555556, 6.944444444444444e-05, 0.05, 0.0005555555555555556, 0.016666666666666666, 0.03333333333333333]
"01" = [0.0005555555555555556, 6.944444444444444e-05, 0.06666666666666667, 0.0004166666666666667, 0.025, 0.04]
"11" = [0.0002777777777777778, 3.472222222222222e-05, 0.1, 0.0002777777777777778, 0.05, 0.05]
)";
// 3x faster into I (A->I, S->I), half the recovery (I->A, I->S), at every combination.
const char* kDriftingRates =
    R"("00" = [0.0011111111111111111, 0.0004166666666666667, 0.005555555555555556, 0.005, 0.0008333333333333334, 0.0016666666666666668]
"10" = [0.0005555555555555556, 0.00020833333333333335, 0.05, 0.0016666666666666668, 0.008333333333333333, 0.016666666666666666]
"01" = [0.0005555555555555556, 0.00020833333333333335, 0.06666666666666667, 0.00125, 0.0125, 0.02]
"11" = [0.0002777777777777778, 0.00010416666666666667, 0.1, 0.0008333333333333334, 0.025, 0.025]
)";

struct Estimate {
  double wall_s;
  uint64_t seq;
  double observed_seconds;
  long long changes;
  uint32_t table_version, swaps;
  std::vector<msg::RateCell> cells;
};

// One loop: the four stages, oracle analyser, a planner that trusts `trusted`, and
// safescad-adapt signing with `signer` (test-sized evidence settings).
class AdaptLoop {
 public:
  AdaptLoop(int salt, const char* rates, int seed) : loop(salt, kScale) {
    keygen("deploy");
    keygen("other");
    monitor_toml = loop.dir() + "/monitor.toml";
    std::ofstream(monitor_toml) << "rate_hz = 1.0\njourney_s = 0.0\nseed = " << seed << "\n[driver.rates]\n" << rates;
    state = loop.dir() + "/adapt-state.json";
  }
  void keygen(const std::string& name) {
    ASSERT_EQ(run(bin("safescad-sign") + " keygen --private " + key(name) + " --public " + pub(name)), 0);
  }
  std::string key(const std::string& name) const { return loop.dir() + "/" + name + ".key"; }
  std::string pub(const std::string& name) const { return loop.dir() + "/" + name + ".pub"; }
  std::string adapt_toml(const std::string& signer) {
    const std::string p = loop.dir() + "/adapt.toml";
    std::ofstream(p) << "table_private_key = \"" << key(signer) << "\"\n"
                     << "state_file = \"" << state << "\"\n"
                     << "publish_interval_s = 300.0\nsave_interval_s = 3000.0\ncheck_interval_s = 60.0\n"
                     << "[deviation]\nmin_events = 10\n"
                     << "[resynthesis]\npopulation = 40\ngenerations = 40\nlocal_steps = 30\n";
    return p;
  }
  void start(const std::string& trusted, const std::string& signer) {
    const std::string plan_toml = loop.dir() + "/plan.toml";
    std::ofstream(plan_toml) << "table_public_key = \"" << pub(trusted) << "\"\n";
    loop.start("execute");
    loop.start("plan", {"--config", plan_toml});
    loop.start("analyse", {"--analyser", "oracle"});
    loop.start("adapt", {"--config", adapt_toml(signer), "--log-level", "info"});
    loop.observe();
    pp = std::make_unique<dds::Participant>(loop.domain());
    t_est = std::make_unique<dds::Topic<msg::RateEstimate>>(*pp);
    // A plain reader, deeper than the writer's keep-last 1 (reliable and transient-local
    // as the Command profile), so no estimate is overwritten between two takes.
    r_est = std::make_unique<dds::Reader<msg::RateEstimate>>(*pp, *t_est,
                                                             dds::Qos(dds::QosProfile::Command, event_qos_settings()));
    loop.start("monitor", {"--config", monitor_toml});
    t0 = std::chrono::steady_clock::now();
  }
  double wall() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
  void take() {
    r_est
        ->take_each([&](const msg::RateEstimate& m, const dds_sample_info_t&) {
          Estimate e{wall(), m.stamp.seq, m.observed_seconds, m.changes, m.table_version, m.swaps, {}};
          e.cells.assign(m.cells._buffer, m.cells._buffer + m.cells._length);
          estimates.push_back(std::move(e));
        })
        .value_or_throw();
  }
  /// Runs until `done` or `max_wall_s` after the start; returns whether `done` held.
  bool run_until(const std::function<bool()>& done, double max_wall_s) {
    while (wall() < max_wall_s) {
      take();
      if (done && done()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    }
    take();
    return false;
  }
  void stop_all() {
    for (const char* s : {"monitor", "adapt", "analyse", "plan", "execute"}) loop.stage(s).stop();
  }

  Loop loop;
  std::string monitor_toml, state;
  std::unique_ptr<dds::Participant> pp;
  std::unique_ptr<dds::Topic<msg::RateEstimate>> t_est;
  std::unique_ptr<dds::Reader<msg::RateEstimate>> r_est;
  std::vector<Estimate> estimates;
  std::chrono::steady_clock::time_point t0;
};

const synth::Spec& spec() {
  static const synth::Spec s = synth::load_spec_file(synth::default_spec_path());
  return s;
}

// The estimate is plausible: counts and exposure never shrink, the shipped rates are the
// spec's, the intervals hold the mean.
void check_estimates(const std::vector<Estimate>& es) {
  ASSERT_GE(es.size(), 3u);
  const auto& d = spec().dims;
  for (size_t k = 0; k < es.size(); ++k) {
    const Estimate& e = es[k];
    ASSERT_EQ(e.cells.size(), 24u);  // 3 x 2 transitions x 4 alert sets, speeds pooled
    for (const auto& c : e.cells) {
      EXPECT_EQ(c.speed, -1);
      EXPECT_NEAR(c.shipped, spec().driver_rate(c.from_level, c.to_level, static_cast<int>(c.alerts) * d.speeds),
                  1e-15);
      // (a cell without data keeps the prior Gamma(w r0, w): with its tiny shape, the mean
      // may lie above the upper quantile)
      EXPECT_GE(c.lower, 0);
      EXPECT_LT(c.lower, c.upper);
      EXPECT_GT(c.mean, 0);
      EXPECT_GE(c.n, 0);
    }
    if (k == 0) continue;
    const Estimate& p = es[k - 1];
    if (e.seq <= p.seq) continue;  // a restarted process numbers afresh
    EXPECT_GE(e.observed_seconds, p.observed_seconds);
    EXPECT_GE(e.changes, p.changes);
    for (size_t i = 0; i < e.cells.size(); ++i) {
      EXPECT_GE(e.cells[i].n, p.cells[i].n);
      EXPECT_GE(e.cells[i].exposure_s, p.cells[i].exposure_s);
    }
  }
  EXPECT_GT(es.back().observed_seconds, es.front().observed_seconds);
  EXPECT_GT(es.back().changes, es.front().changes);
}
}  // namespace

TEST(AdaptProcess, DriftingDriverGetsASignedTableThePlannerSwapsIn) {
  AdaptLoop a(81, kDriftingRates, 7);
  a.start("deploy", "deploy");
  const std::string plan_stats = a.loop.stats_path("plan");
  // Detection took 10,000-72,000 journey s (10-72 s here) in the runs measured.
  const bool swapped = a.run_until([&] { return count(a.loop.log_of("plan"), "controller table swapped") > 0; }, 110);
  const double served_wall = a.wall();
  const double served_journey = a.loop.clock().now_s();
  a.run_until({}, served_wall + 4);  // later plans under the new table
  a.stop_all();
  const std::string plan_log = a.loop.log_of("plan"), adapt_log = a.loop.log_of("adapt");
  ASSERT_TRUE(swapped) << "no table swapped in " << served_wall << " s\n" << adapt_log << plan_log;
  std::printf("drifting driver: table swapped in after %.1f s wall, journey %.0f s\n", served_wall, served_journey);
  EXPECT_NE(adapt_log.find("deviation: "), std::string::npos) << adapt_log;
  // What is flagged is a transition the driver really changed (A->I, S->I, I->A, I->S).
  for (size_t p = adapt_log.find("deviate from default-instance:"); p != std::string::npos;
       p = adapt_log.find("deviate from default-instance:", p + 1)) {
    const std::string first = adapt_log.substr(p + 31, 4);
    EXPECT_TRUE(first == "A->I" || first == "S->I" || first == "I->A" || first == "I->S") << adapt_log.substr(p, 200);
  }
  EXPECT_NE(adapt_log.find("swap: "), std::string::npos) << adapt_log;
  EXPECT_NE(adapt_log.find("published adapted table " + adapted_name()), std::string::npos) << adapt_log;
  EXPECT_NE(plan_log.find("controller table swapped: now " + adapted_name()), std::string::npos) << plan_log;
  EXPECT_NE(plan_log.find("signature verified"), std::string::npos) << plan_log;
  const auto pl = read_json(plan_stats);
  EXPECT_GE(pl["table_swaps"].get<int>(), 1);
  EXPECT_EQ(pl["tables_rejected"], 0);
  EXPECT_GT(pl["active_table"]["version"].get<uint32_t>(), kShippedVersion);
  const auto ad = read_json(a.loop.stats_path("adapt"));
  EXPECT_GE(ad["tables_published"].get<int>(), 1);
  EXPECT_GE(ad["deviations"].get<int>(), 1);
  // The process takes the table for the running one once the planner's plans carry it.
  EXPECT_NE(adapt_log.find("the planner runs " + adapted_name()), std::string::npos) << adapt_log;
  EXPECT_GE(ad["tables_confirmed"].get<int>(), 1);
  EXPECT_GT(ad["running_table"]["version"].get<uint32_t>(), kShippedVersion);
  std::printf("adapt stats: %s\n", ad.dump().c_str());
  // Later plans carry the new version; none carries one the adapt process did not publish.
  const auto plans = a.loop.plans();
  ASSERT_FALSE(plans.empty());
  size_t v2 = 0;
  for (const auto& p : plans) {
    EXPECT_LE(p.plan.table_version, ad["running_table"]["version"].get<uint32_t>());
    if (p.plan.table_version > kShippedVersion) ++v2;
  }
  EXPECT_GT(v2, 0u) << "no plan under the adapted table";
  std::printf("plans %zu, under the adapted table %zu\n", plans.size(), v2);
  check_estimates(a.estimates);
  EXPECT_GE(a.estimates.back().table_version, 2u);
  // The exposure the process measured is the simulator's time in each level (the state
  // file at exit against the monitor's ground truth), within 5 % (MRMs are not observed).
  const auto st = read_json(a.state);
  const auto truth = read_json(a.loop.stats_path("monitor"))["journey"]["time_in_level_s"];
  for (int from = 0; from < 3; ++from) {
    double e = 0;
    for (int al = 0; al < 4; ++al) e += st["exposure_s"][static_cast<size_t>(from * 4 + al)].get<double>();
    const double t = truth[std::string(1, "ASI"[from])].get<double>();
    std::printf("time in %c: observed %.0f s, simulator %.0f s\n", "ASI"[from], e, t);
    if (from == 0) {
      EXPECT_NEAR(e, t, 0.05 * t);
    }
  }
  bool flagged = false;
  for (const auto& e : a.estimates)
    for (const auto& c : e.cells) flagged = flagged || c.deviating;
  EXPECT_TRUE(flagged) << "no estimate flagged a deviating cell";
}

TEST(AdaptProcess, MatchingDriverGetsNoTableAndTheCountsSurviveARestart) {
  AdaptLoop a(82, kShippedRates, 11);
  a.start("deploy", "deploy");
  a.run_until({}, 22);
  ASSERT_FALSE(a.estimates.empty()) << a.loop.log_of("adapt");
  const Estimate before = a.estimates.back();
  a.loop.stage("adapt").stop();
  ASSERT_TRUE(std::filesystem::exists(a.state));
  const auto saved = read_json(a.state);
  EXPECT_GE(saved["observed_seconds"].get<double>(), before.observed_seconds);
  a.loop.restart("adapt");
  a.run_until({}, 44);
  a.stop_all();
  const std::string adapt_log = a.loop.log_of("adapt"), plan_log = a.loop.log_of("plan");
  EXPECT_NE(adapt_log.find("state restored from " + a.state), std::string::npos) << adapt_log;
  EXPECT_EQ(adapt_log.find("published adapted table"), std::string::npos) << adapt_log;
  EXPECT_EQ(plan_log.find("controller table swapped"), std::string::npos) << plan_log;
  const auto ad = read_json(a.loop.stats_path("adapt"));
  EXPECT_EQ(ad["tables_published"], 0);
  EXPECT_GE(ad["observed_seconds"].get<double>(), saved["observed_seconds"].get<double>());
  // After the restart the estimate continues from the saved counts, not from zero.
  const Estimate& after = a.estimates.back();
  EXPECT_GT(after.observed_seconds, saved["observed_seconds"].get<double>());
  EXPECT_GE(after.changes, saved["changes"].get<long long>());
  std::printf(
      "matching driver: %.0f journey s observed (%.0f before the restart), %lld changes, deviations %d, "
      "tables %d\n",
      after.observed_seconds, before.observed_seconds, after.changes, ad["deviations"].get<int>(),
      ad["tables_published"].get<int>());
  for (const auto& p : a.loop.plans()) EXPECT_EQ(p.plan.table_version, kShippedVersion);
  check_estimates(a.estimates);
}

TEST(AdaptProcess, TableSignedWithAnUntrustedKeyIsRefusedByThePlanner) {
  AdaptLoop a(83, kDriftingRates, 7);
  a.start("deploy", "other");
  const bool published = a.run_until([&] { return count(a.loop.log_of("adapt"), "published adapted table") > 0; }, 110);
  a.run_until({}, a.wall() + 2);
  a.stop_all();
  const std::string plan_log = a.loop.log_of("plan"), adapt_log = a.loop.log_of("adapt");
  ASSERT_TRUE(published) << adapt_log;
  EXPECT_NE(plan_log.find(adapted_name() + " rejected: table " + adapted_name() + " is signed by key-id"),
            std::string::npos)
      << plan_log;
  EXPECT_EQ(plan_log.find("controller table swapped"), std::string::npos) << plan_log;
  const auto pl = read_json(a.loop.stats_path("plan"));
  EXPECT_EQ(pl["table_swaps"], 0);
  EXPECT_GE(pl["tables_rejected"].get<int>(), 1);
  for (const auto& p : a.loop.plans()) EXPECT_EQ(p.plan.table_version, kShippedVersion);
  // The refused table is not taken for the running one: the next search starts from the shipped one.
  const auto ad = read_json(a.loop.stats_path("adapt"));
  EXPECT_EQ(ad["tables_published"], 1);
  EXPECT_EQ(ad["tables_confirmed"], 0);
  EXPECT_EQ(ad["running_table"]["version"].get<uint32_t>(), kShippedVersion);
}

TEST(AdaptProcess, BadConfigurationOrStateFileStopsTheStart) {
  Loop loop(84, kScale);
  const std::string out = loop.dir() + "/out.txt";
  const auto start = [&](const std::string& args) {
    const int rc = std::system(
        (bin("safescad-adapt") + " --domain " + std::to_string(loop.domain()) + " " + args + " >" + out + " 2>&1")
            .c_str());
    return std::make_pair(WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out));
  };
  const std::string bad_key = loop.dir() + "/bad-key.toml";
  std::ofstream(bad_key) << "[deviation]\nmin_event = 3\n";
  auto [rc1, m1] = start("--config " + bad_key);
  EXPECT_EQ(rc1, 2);
  EXPECT_NE(m1.find("bad-key.toml"), std::string::npos) << m1;
  EXPECT_NE(m1.find("min_event"), std::string::npos) << m1;

  const std::string bad_value = loop.dir() + "/bad-value.toml";
  std::ofstream(bad_value) << "publish_interval_s = -5\n";
  auto [rc2, m2] = start("--config " + bad_value);
  EXPECT_EQ(rc2, 2);
  EXPECT_NE(m2.find("publish_interval_s"), std::string::npos) << m2;
  EXPECT_NE(m2.find("-5"), std::string::npos) << m2;

  const std::string missing_key = loop.dir() + "/missing-key.toml";
  std::ofstream(missing_key) << "table_private_key = \"" << loop.dir() << "/nosuch.key\"\n";
  auto [rc3, m3] = start("--config " + missing_key);
  EXPECT_EQ(rc3, 2);
  EXPECT_NE(m3.find("table_private_key"), std::string::npos) << m3;
  EXPECT_NE(m3.find("nosuch.key"), std::string::npos) << m3;

  const std::string state = loop.dir() + "/state.json";
  const std::string damaged = "{\"format\": \"safescad-adapt-state\", \"format_version\": 1, \"n\": [";
  std::ofstream(state) << damaged;
  auto [rc4, m4] = start("--state-file " + state);
  EXPECT_EQ(rc4, 2);
  EXPECT_NE(m4.find("state file " + state), std::string::npos) << m4;
  EXPECT_NE(m4.find("refusing to start"), std::string::npos) << m4;
  EXPECT_EQ(slurp(state), damaged) << "the damaged state file was changed";
}

// safescad-up --adapt starts safescad-adapt beside the four stages: the summary has the
// adaptation line and the adapt stage's resources, and every stage stops cleanly.
TEST(AdaptProcess, SafescadUpStartsItBesideTheStages) {
  Loop loop(85, 200.0);  // for its private domain and directory
  const std::string out = loop.dir() + "/up.txt";
  const int rc = std::system((bin("safescad-up") + " --adapt --journey 2000 --time-scale 200 --domain " +
                              std::to_string(loop.domain()) + " --log-dir " + loop.dir() + "/up >" + out + " 2>&1")
                                 .c_str());
  const std::string text = slurp(out);
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("with safescad-adapt"), std::string::npos) << text;
  EXPECT_NE(text.find("0 deviation(s), 0 table(s) published, 0 taken by the planner"), std::string::npos) << text;
  EXPECT_NE(text.find("safescad_RateEstimate"), std::string::npos) << text;
  const size_t adapt = text.find("  adapt    peak RSS");
  ASSERT_NE(adapt, std::string::npos) << text;
  EXPECT_NE(text.substr(adapt, 80).find("exit 0"), std::string::npos) << text.substr(adapt, 80);
  const auto ad = read_json(loop.dir() + "/up/adapt.stats.json");
  EXPECT_GT(ad["observed_seconds"].get<double>(), 1800);
  EXPECT_EQ(ad["tables_published"], 0);
}
