// Start-up and stop of the loop as a driver sees them (issue 15), four real processes over
// real DDS (loopback, private domain):
// - a normal start raises no alert: the planner holds the analyser's UNKNOWN (its window
//   filling) for the start-up grace and decides on the first known level, with the rules
//   and the dnn analysers alike;
// - an analyser that never speaks still gets the fail-safe, within the grace plus the
//   staleness limit;
// - a finished journey ends with no fault event: the planner's stop notice tells execute
//   that the planner's end is commanded;
// - a planner stopped mid-journey that does not come back is lost after the stop grace;
// - the stages end with their launcher even when it is killed.
// Times are journey seconds at kScale and scale with the configured limits.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/types.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>
#include <nlohmann/json.hpp>

#include "loop_harness.hpp"
#include "safescad/launcher/process.hpp"
#include "safescad/topics.hpp"

using namespace safescad;
using safescad::testing::Loop;
using safescad::testing::Received;

namespace {
constexpr double kScale = 10.0;
constexpr double kSlack = 1.5;       // journey s for DDS hops and scheduling at kScale
constexpr double kGraceS = 3.0;      // deploy/config/plan.toml startup_grace_s
constexpr double kStaleS = 2.0;      // plan.toml stale_after_s
constexpr double kStopGraceS = 5.0;  // execute.toml planner_stop_grace_s

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) return nlohmann::json::object();
  return nlohmann::json::parse(in);
}

std::vector<double> event_times(const nlohmann::json& ex, const std::string& name) {
  std::vector<double> t;
  for (const auto& e : ex.value("events", nlohmann::json::array()))
    if (e.value("event", "") == name) t.push_back(e.value("t_s", -1.0));
  return t;
}

void wait_exit(Loop& loop, const std::string& stage, double real_s) {
  for (int i = 0; i < static_cast<int>(real_s * 20) && !loop.stage(stage).poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

// A process's state letter and parent pid from /proc/<pid>/stat; nullopt once it is gone.
std::optional<std::pair<char, long>> state_and_parent(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto close = stat.rfind(')');  // the command name may hold spaces and parentheses
  if (close == std::string::npos) return std::nullopt;
  std::istringstream rest(stat.substr(close + 1));
  char state = 0;
  long ppid = 0;
  if (!(rest >> state >> ppid)) return std::nullopt;
  return std::pair{state, ppid};
}

// Whether the process still runs (a zombie has ended).
bool alive(pid_t pid) {
  const auto s = state_and_parent(pid);
  return s && s->first != 'Z';
}

// The processes whose parent is `parent` and that still run.
std::vector<pid_t> live_children(pid_t parent) {
  std::vector<pid_t> out;
  for (const auto& e : std::filesystem::directory_iterator("/proc")) {
    const std::string name = e.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const auto pid = static_cast<pid_t>(std::stol(name));
    if (const auto s = state_and_parent(pid); s && s->second == parent && s->first != 'Z') out.push_back(pid);
  }
  return out;
}

std::string config_dir() { return std::string(SAFESCAD_SOURCE_DIR) + "/deploy/config"; }

std::string plan_config() { return config_dir() + "/plan.toml"; }
}  // namespace

class NormalStart : public ::testing::TestWithParam<const char*> {};

// Requirement (issue 15): no alert at a normal start, with rules and with the dnn.
TEST_P(NormalStart, RaisesNoAlert) {
  const std::string analyser = GetParam();
  Loop loop(analyser == std::string("rules") ? 61 : 62, kScale);
  loop.start("execute");
  loop.start("plan", {"--config", plan_config()});
  loop.start("analyse", {"--analyser", analyser});
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A", "--journey", "20", "--seed", "5"});
  wait_exit(loop, "monitor", 20 / kScale + 8);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  for (const char* st : {"analyse", "plan", "execute"}) loop.stage(st).stop();

  const auto plans = loop.plans();
  ASSERT_FALSE(plans.empty()) << loop.log_of("plan");
  // The first decision is the first known level, an attentive driver's, inside the grace.
  EXPECT_EQ(plans.front().plan.level, safescad_msg_LEVEL_ATTENTIVE) << loop.log_of("analyse");
  EXPECT_EQ(plans.front().plan.alerts, 0u);
  const double grace = effective_startup_grace_s(kGraceS, kScale);
  EXPECT_LE(plans.front().t_s, grace + kSlack);
  EXPECT_NE(plans.front().plan.cause_seq, 0u);  // woken by a classification, not a timer
  // Nothing alerted the driver while the loop came up (later misreads, if any, are the
  // analyser's accuracy, not the start).
  for (const auto& c : loop.commands())
    if (c.t_s <= plans.front().t_s + kSlack) {
      EXPECT_EQ(c.cmd.alerts, 0u) << "alert at journey " << c.t_s << " s";
      EXPECT_FALSE(c.cmd.transition_demand) << "at journey " << c.t_s << " s";
    }
  const auto an = read_json(loop.stats_path("analyse"));
  std::printf("%s: first plan at %.2f s, level %d; analyser published %s\n", analyser.c_str(), plans.front().t_s,
              static_cast<int>(plans.front().plan.level),
              an.value("published", nlohmann::json::object()).dump().c_str());
}

INSTANTIATE_TEST_SUITE_P(Analysers, NormalStart, ::testing::Values("rules", "dnn"));

// Requirement (issue 15): after the grace UNKNOWN counts as I as before, so an analyser that
// never speaks gets the fail-safe within the grace plus the staleness limit.
TEST(StartUp, SilentAnalyserGetsTheFailSafeWithinGracePlusStaleness) {
  Loop loop(63, kScale);
  loop.start("execute");
  loop.start("plan", {"--config", plan_config()});
  loop.observe();  // no analyser at all
  loop.start("monitor", {"--driver-script", "0:A", "--journey", "30", "--seed", "5"});
  const double stale = effective_silence_s(kStaleS, kScale);
  const double grace = effective_startup_grace_s(kGraceS, kScale);
  loop.wait_until_journey(grace + stale + 3 * kSlack);
  for (const char* st : {"monitor", "plan", "execute"}) loop.stage(st).stop();

  const auto plans = loop.plans();
  ASSERT_FALSE(plans.empty()) << loop.log_of("plan");
  EXPECT_EQ(plans.front().plan.level, safescad_msg_LEVEL_INATTENTIVE);
  EXPECT_GE(plans.front().t_s, grace + stale - 0.5);
  EXPECT_LE(plans.front().t_s, grace + stale + kSlack);
  EXPECT_NE(plans.front().plan.alerts, 0u);  // the default table alerts an inattentive driver
  bool alerted = false;
  for (const auto& c : loop.commands()) alerted |= c.cmd.alerts != 0;
  EXPECT_TRUE(alerted) << loop.log_of("execute");
  EXPECT_NE(loop.log_of("plan").find("fail-safe"), std::string::npos) << loop.log_of("plan");
}

// Requirement (issue 15): the events of a finished journey, through the launcher a user
// runs, at scripts/run.sh's pace (100x: tau is 150 ms of wall time): the planner's end after
// the journey is a commanded stop, not a planner loss, and the analyser's UNKNOWN once the
// monitor has stopped starts no take-over sequence.
TEST(CleanStop, FinishedJourneyRecordsNoFaultEvent) {
  const std::string dir = std::filesystem::temp_directory_path() / ("safescad-cleanstop-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string summary = dir + "/summary.json", log = dir + "/up.log";
  launcher::ChildProcess up(
      "up",
      {std::string(SAFESCAD_BIN_DIR) + "/safescad-up", "--journey", "300", "--time-scale", "100", "--analyser", "rules",
       "--driver-script", "0:A,100:S,160:A", "--summary", summary, "--log-dir", dir + "/logs", "--domain",
       std::to_string(safescad::testing::private_domain(64))},
      log);
  std::optional<int> rc;
  for (int i = 0; i < 900 && !(rc = up.poll()); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  if (!rc) rc = up.stop(1000) + 1000;
  std::ifstream lf(log);
  const std::string out((std::istreambuf_iterator<char>(lf)), std::istreambuf_iterator<char>());
  ASSERT_EQ(*rc, 0) << out;
  const auto s = read_json(summary);
  ASSERT_TRUE(s.contains("events")) << s.dump();
  EXPECT_TRUE(event_times(s, "planner_lost").empty()) << s["events"].dump();
  EXPECT_TRUE(event_times(s, "mrm_started").empty()) << s["events"].dump();
  for (double t : event_times(s, "transition_demand")) ADD_FAILURE() << "transition demand at " << t << " s";
  const auto stopped = event_times(s, "planner_stopped");
  ASSERT_EQ(stopped.size(), 1u) << s["events"].dump();
  EXPECT_GE(stopped[0], 300.0);  // after the journey, when the launcher stopped the stages
}

// Requirement (issue 15): a planner stopped on command mid-journey, with execute still
// running and no planner back, is lost after the stop grace (the safe default), while the
// stop itself is recorded as a stop.
TEST(CleanStop, PlannerStoppedMidJourneyIsLostAfterTheStopGrace) {
  Loop loop(65, kScale);
  loop.start("execute");
  loop.start("plan", {"--config", plan_config()});
  loop.start("analyse", {"--analyser", "oracle"});
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A", "--journey", "60", "--seed", "5"});
  loop.wait_until_journey(15);
  const double t_stop = loop.clock().now_s();
  ASSERT_EQ(loop.stage("plan").stop(3000), 0) << loop.log_of("plan");
  const double grace = effective_silence_s(kStopGraceS, kScale);
  loop.wait_until_journey(t_stop + grace + 3 * kSlack);
  for (const char* st : {"monitor", "analyse", "execute"}) loop.stage(st).stop();

  const auto ex = read_json(loop.stats_path("execute"));
  const auto stopped = event_times(ex, "planner_stopped");
  const auto lost = event_times(ex, "planner_lost");
  ASSERT_EQ(stopped.size(), 1u) << loop.log_of("execute");
  ASSERT_EQ(lost.size(), 1u) << loop.log_of("execute");
  EXPECT_GE(stopped[0], t_stop - 0.5);
  EXPECT_LE(stopped[0], t_stop + kSlack);
  EXPECT_NEAR(lost[0], stopped[0] + grace, kSlack);
  EXPECT_NE(loop.log_of("plan").find("stop notice sent"), std::string::npos) << loop.log_of("plan");
  const Received* safe = nullptr;
  for (const auto& c : loop.commands())
    if (c.t_s >= t_stop && c.cmd.transition_demand) {
      safe = &c;
      break;
    }
  ASSERT_NE(safe, nullptr) << loop.log_of("execute");
  EXPECT_NEAR(safe->t_s, lost[0], kSlack);
}

// Requirement (issue 15, a clean stop): the stages end with their launcher even when it is
// killed outright. safescad-up names itself in SAFESCAD_PARENT_PID and each stage asks the
// kernel for SIGTERM, its clean stop, when that parent dies; before, the four stages ran on
// to the journey's end (here 36 s) in a domain nobody watched.
TEST(CleanStop, StagesEndWhenTheLauncherIsKilled) {
  const std::string dir = std::filesystem::temp_directory_path() / ("safescad-orphans-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  launcher::ChildProcess up(
      "up",
      {std::string(SAFESCAD_BIN_DIR) + "/safescad-up", "--journey", "3600", "--time-scale", "100", "--analyser",
       "rules", "--log-dir", dir + "/logs", "--domain", std::to_string(safescad::testing::private_domain(65))},
      dir + "/up.log");
  std::vector<pid_t> stages;
  for (int i = 0; i < 200 && stages.size() < 4; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    stages = live_children(up.pid());
  }
  ASSERT_EQ(stages.size(), 4u) << "safescad-up did not start its four stages";
  std::this_thread::sleep_for(std::chrono::seconds(2));  // the journey runs
  for (pid_t p : stages) EXPECT_TRUE(alive(p)) << "stage " << p << " ended before the launcher was killed";
  up.kill_now(SIGKILL);
  EXPECT_EQ(up.stop(5000), 128 + SIGKILL);
  std::vector<pid_t> left = stages;
  for (int i = 0; i < 100 && !left.empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::erase_if(left, [](pid_t p) { return !alive(p); });
  }
  for (pid_t p : left) {
    ADD_FAILURE() << "stage " << p << " still runs 5 s after its launcher was killed";
    ::kill(p, SIGKILL);  // leave nothing behind
  }
  std::filesystem::remove_all(dir);
}
