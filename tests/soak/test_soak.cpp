// The soak (issue 15): the four stages plus adapt, as real processes over real DDS
// (loopback, private domain), for a long simulated journey at high time scale, with every
// path exercised: the simulated driver's level changes, alerts and MRMs; a controller
// table hot-swapped every simulated hour; an analyser restart; 10 % message loss (Cyclone's
// XmitLossiness) on the restarted analyser's traffic for part of the journey. Each stage's
// resident set is sampled every simulated hour.
//
// It passes when:
// - no stage log holds a sanitizer report (the stages built with SAFESCAD_SANITIZE);
// - no reliable sample was lost (every reader's gap counter of a reliable topic is 0);
// - every plan was answered: execute received every plan the planner sent, and each one was
//   commanded, already in effect, or held by a running MRM;
// - memory is flat after warm-up: each stage's RSS grows by at most 1 MiB from the end of
//   the first simulated hour to the end of the journey (printed as a table);
// - state files and counters are consistent: the planner's persisted table is the one its
//   stats name, its swaps are the tables published, and sent/received agree hop by hop.
//
// Length and pace come from the environment, so one binary serves the short version CI
// runs (ctest soak_short, 2 simulated hours) and the day-long one (scripts/soak.sh, ctest
// label soak): SAFESCAD_SOAK_HOURS, SAFESCAD_SOAK_TIME_SCALE, SAFESCAD_SOAK_SEED.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"

using namespace safescad;
using safescad::testing::Loop;

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif

namespace {
double env_double(const char* name, double fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const double d = std::strtod(v, &end);
  if (end == v || *end != '\0' || !(d > 0)) {
    ADD_FAILURE() << name << "='" << v << "' is not a positive number";
    return fallback;
  }
  return d;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) return nlohmann::json::object();
  return nlohmann::json::parse(in);
}

uint64_t topic(const nlohmann::json& stats, const std::string& t, const std::string& k) {
  if (!stats.contains("topics") || !stats["topics"].contains(t)) return 0;
  return stats["topics"][t].value(k, uint64_t{0});
}

/// The shipped table `name` as a new version with a soak id (content unchanged, so every
/// hour's swap is a real swap of a valid, synthesised table).
ControllerTable shipped_as(const std::string& name, uint32_t version) {
  ControllerTable t =
      load_table_file(std::string(SAFESCAD_SOURCE_DIR) + "/deploy/controllers/" + name).value_or_throw();
  t.id = "soak-" + name.substr(0, name.find('.')) + "-" + std::to_string(version);
  t.version = version;
  seal(t);
  return t;
}

const char* const kReportMarkers[] = {"ERROR: AddressSanitizer", "ERROR: LeakSanitizer",
                                      "runtime error:", "WARNING: ThreadSanitizer",
                                      "SUMMARY: UndefinedBehaviorSanitizer"};
}  // namespace

TEST(Soak, LongJourneyWithSwapsRestartAndLossHoldsUp) {
  const double hours = env_double("SAFESCAD_SOAK_HOURS", 2.0);
  const double scale = env_double("SAFESCAD_SOAK_TIME_SCALE", 100.0);
  const auto seed = static_cast<uint64_t>(env_double("SAFESCAD_SOAK_SEED", 7.0));
  const double journey_s = hours * 3600.0;
  // The analyser restart and the lossy stretch: a quarter into the journey the analyser is
  // restarted with 10 % loss on everything it sends, and at the half restarted without.
  const double loss_from_s = journey_s / 4, loss_to_s = journey_s / 2;
  std::printf(
      "soak: %.1f simulated hours at %.0fx (%.0f s wall), seed %llu, 10 %% loss on the analyser's traffic "
      "%.0f-%.0f s\n",
      hours, scale, journey_s / scale, static_cast<unsigned long long>(seed), loss_from_s, loss_to_s);

  Loop loop(71, scale, 3.0);
  const std::string state_dir = loop.dir() + "/plan-state";
  std::filesystem::create_directories(state_dir);
  const std::string first = loop.dir() + "/table-v1.json";
  save_table_file(shipped_as("default.json", 1), first).value_or_throw();
  loop.start("execute", {"--journey", std::to_string(journey_s)});
  loop.start("plan", {"--table", first, "--state-dir", state_dir});
  loop.start("adapt", {"--table", first, "--state-file", loop.dir() + "/adapt-state.json"});
  loop.start("analyse", {"--analyser", "rules"});
  loop.observe();
  loop.start("monitor", {"--journey", std::to_string(journey_s), "--seed", std::to_string(seed)});

  const std::vector<std::string> stages = {"monitor", "analyse", "adapt", "plan", "execute"};
  std::map<std::string, std::vector<long>> rss;    // per stage, KiB at the end of each hour
  std::map<std::string, std::vector<pid_t>> pids;  // which process each sample is of
  auto sample = [&] {
    for (const auto& st : stages) {
      loop.stage(st).sample_resources();
      rss[st].push_back(loop.stage(st).rss_kib());
      pids[st].push_back(loop.stage(st).pid());
    }
  };
  const char* tables[] = {"front-low-risk.json", "default.json", "front-low-nuisance.json"};
  uint32_t version = 1;
  // The analyser's restarts: into the lossy stretch, and out of it.
  const std::vector<std::pair<double, bool>> restarts = {{loss_from_s, true}, {loss_to_s, false}};
  for (int h = 1; h <= static_cast<int>(std::ceil(hours)); ++h) {
    const double hour_start = (h - 1) * 3600.0, hour_end = std::min<double>(h * 3600.0, journey_s);
    for (const auto& [at, with_loss] : restarts) {
      if (at < hour_start || at >= hour_end) continue;
      loop.wait_until_journey(at);
      ASSERT_EQ(loop.stage("analyse").stop(5000), 0) << loop.log_of("analyse");
      if (with_loss)
        loop.start("analyse", {"--analyser", "rules"}, {safescad::testing::lossy_dds_env(100)});
      else
        loop.start("analyse", {"--analyser", "rules"});
    }
    loop.wait_until_journey(hour_end);
    sample();
    if (hour_end < journey_s) loop.publish_table(shipped_as(tables[h % 3], ++version));
    for (const auto& st : stages)
      ASSERT_FALSE(loop.stage(st).poll().has_value() && st != "monitor") << st << " ended early:\n"
                                                                         << loop.stage(st).log_tail(30);
  }
  for (int i = 0; i < 400 && !loop.stage("monitor").poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.stage("monitor").log_tail(30);
  for (const auto& st : {"analyse", "adapt", "plan", "execute"}) EXPECT_EQ(loop.stage(st).stop(10000), 0) << st;

  // Sanitizer reports: none, in any stage's log (all analyser runs append to one log).
  for (const auto& st : stages) {
    const std::string log = loop.log_of(st);
    for (const char* m : kReportMarkers) EXPECT_EQ(log.find(m), std::string::npos) << st << ": " << m;
  }

  std::map<std::string, nlohmann::json> stats;
  for (const auto& st : stages) stats[st] = read_json(loop.stats_path(st));
  const auto& mon = stats["monitor"];
  const auto& pl = stats["plan"];
  const auto& ex = stats["execute"];
  const auto& ad = stats["adapt"];

  // Every path ran: level changes, alerts, table swaps (and MRMs over a long enough day).
  EXPECT_NEAR(mon["journey"].value("sim_seconds", 0.0), journey_s, 2.0);
  EXPECT_GT(mon["journey"].value("level_changes", 0), 10);
  EXPECT_GT(ex.value("alerts_raised", 0), 0);
  if (hours >= 8) {
    EXPECT_GT(ex.value("mrms", 0), 0) << "a day without an MRM did not exercise the MRM path";
  }

  // No reliable sample lost, anywhere.
  for (const auto& [st, js] : stats)
    for (const char* t :
         {"safescad_Attentiveness", "safescad_Plan", "safescad_ActuatorCommand", "safescad_ControllerTable"})
      EXPECT_EQ(topic(js, t, "lost"), 0u) << st << " lost " << t << " samples";

  // Every plan answered.
  const uint64_t plans_sent = topic(pl, "safescad_Plan", "sent");
  EXPECT_EQ(topic(ex, "safescad_Plan", "received"), plans_sent);
  EXPECT_EQ(topic(ex, "safescad_Plan", "rejected"), 0u);
  const auto& pa = ex["plans"];
  EXPECT_EQ(pa.value("commanded", uint64_t{0}) + pa.value("in_effect", uint64_t{0}) +
                pa.value("held_by_mrm", uint64_t{0}) + pa.value("stop_notices", uint64_t{0}),
            topic(ex, "safescad_Plan", "received"))
      << pa.dump();
  EXPECT_EQ(pa.value("stop_notices", uint64_t{0}), 1u);
  // Commands: each one execute sent during the journey reached the monitor (those after its
  // end, e.g. for the analyser's stop, find the monitor gone).
  const uint64_t cmds_sent = topic(ex, "safescad_ActuatorCommand", "sent");
  uint64_t cmds_after_end = 0;
  for (const auto& c : loop.commands()) cmds_after_end += ns_to_seconds(c.cmd.stamp.sim_ns) >= journey_s - 1.0;
  EXPECT_LE(topic(mon, "safescad_ActuatorCommand", "received"), cmds_sent);
  EXPECT_GE(topic(mon, "safescad_ActuatorCommand", "received") + cmds_after_end, cmds_sent)
      << cmds_after_end << " commands observed in the journey's last second or after";
  // A clean end: the planner's stop is no fault.
  for (const auto& e : ex["events"]) EXPECT_NE(e.value("event", ""), "planner_lost") << e.dump();

  // State: the planner swapped every table published, runs the last one, and persisted it.
  const uint32_t published = version - 1;
  EXPECT_GE(pl.value("table_swaps", 0u), published);
  EXPECT_GE(pl["active_table"].value("version", 0u), version);
  const auto persisted = load_table_file(state_dir + "/active-table.json");
  ASSERT_TRUE(persisted) << persisted.error().message;
  EXPECT_EQ(persisted->version, pl["active_table"].value("version", 0u));
  EXPECT_EQ(persisted->sha256, pl["active_table"].value("sha256", std::string()));
  EXPECT_EQ(topic(ad, "safescad_ActuatorCommand", "lost"), 0u);

  // Memory: flat after the first hour.
  std::printf("\nRSS per stage (MiB) at the end of each simulated hour\n%-8s", "hour");
  for (const auto& st : stages) std::printf(" %9s", st.c_str());
  std::printf("\n");
  const size_t n = rss["plan"].size();
  for (size_t i = 0; i < n; ++i) {
    std::printf("%-8zu", i + 1);
    for (const auto& st : stages) std::printf(" %9.2f", rss[st][i] / 1024.0);
    std::printf("\n");
  }
  std::printf("%-8s", "growth");
  for (const auto& st : stages) {
    const auto& r = rss[st];
    // From the end of the first hour, or of the first hour of the process that ran last (the
    // analyser is a new process after each restart).
    size_t from = 0;
    while (from + 1 < n && pids[st][from] != pids[st].back()) ++from;
    const long growth = r.back() - r[from];
    std::printf(" %9.2f", growth / 1024.0);
    if (n - from >= 2 && !kAddressSanitizer) {
      EXPECT_LE(growth, 1024) << st << " grew " << growth << " KiB from hour " << from + 1 << " to the end";
    }
  }
  std::printf("\n");
  if (kAddressSanitizer)
    std::printf(
        "(AddressSanitizer build: RSS is its quarantine of freed memory (256 MiB, filled during the first hours), "
        "shadow memory and stack depot, so the 1 MiB bound is checked in the normal build; here LeakSanitizer "
        "checks every process for leaks at its exit)\n");
}
