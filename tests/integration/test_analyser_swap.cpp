// Issue 4: analysers are swapped by configuration alone, with no change to (and no restart
// of) the planner. A running loop (driver forced inattentive from 10 s) starts with the
// `oracle` analyser; at 25 journey-s the analyse stage is stopped and started again with
// `--analyser dnn` (the shipped model, found through the default configuration). The same
// planner process keeps planning, its plan sequence continues without a gap or restart,
// and it plans for the inattentive level the network reports.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "loop_harness.hpp"

using namespace safescad;
using safescad::testing::Loop;
using safescad::testing::Received;

namespace {
constexpr double kScale = 10.0;  // journey seconds per real second
constexpr double kSwapAt = 25.0;
constexpr double kEnd = 60.0;
constexpr double kTimer = 5.0;  // the planner's wake-up period while not attentive
}  // namespace

TEST(AnalyserSwap, OracleToDnnOnARunningLoopKeepsThePlanner) {
  Loop loop(41, kScale);
  loop.start("execute");
  loop.start("plan");
  loop.start("analyse", {"--analyser", "oracle"});
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A,10:I", "--journey", std::to_string(kEnd), "--seed", "3"});
  const pid_t planner = loop.stage("plan").pid();

  loop.wait_until_journey(kSwapAt);
  ASSERT_FALSE(loop.stage("analyse").poll().has_value()) << loop.log_of("analyse");
  EXPECT_EQ(loop.stage("analyse").stop(3000), 0) << loop.log_of("analyse");
  const double swapped_at = loop.clock().now_ns() * 1e-9;
  loop.start("analyse", {"--analyser", "dnn"});

  loop.wait_until_journey(kEnd);
  ASSERT_FALSE(loop.stage("plan").poll().has_value()) << "the planner stopped:\n" << loop.log_of("plan");
  EXPECT_EQ(loop.stage("plan").pid(), planner);
  ASSERT_FALSE(loop.stage("analyse").poll().has_value()) << loop.log_of("analyse");
  EXPECT_EQ(loop.stage("analyse").stop(3000), 0);

  const std::vector<Received> plans = loop.plans();
  ASSERT_FALSE(plans.empty()) << loop.log_of("plan");
  // One planner throughout: its per-writer sequence runs on without restarting at 1.
  for (size_t i = 1; i < plans.size(); ++i) EXPECT_EQ(plans[i].plan.stamp.seq, plans[i - 1].plan.stamp.seq + 1) << i;
  int before = 0, after_inattentive = 0;
  for (const auto& p : plans) {
    if (p.t_s < swapped_at && p.plan.level == safescad_msg_LEVEL_INATTENTIVE) ++before;
    // Allow a timer period for the new analyse process to start and fill its window.
    if (p.t_s > swapped_at + kTimer && p.plan.level == safescad_msg_LEVEL_INATTENTIVE) ++after_inattentive;
  }
  EXPECT_GE(before, 1) << "oracle phase: no plan for the inattentive driver";
  // With the timer at 5 s the planner plans at least every period for a non-attentive driver.
  EXPECT_GE(after_inattentive, static_cast<int>((kEnd - swapped_at - 2 * kTimer) / kTimer)) << loop.log_of("plan");

  // The replacement really ran the network: its stats name the analyser and model.
  std::ifstream in(loop.stats_path("analyse"));
  ASSERT_TRUE(in.good());
  const nlohmann::json st = nlohmann::json::parse(in);
  EXPECT_EQ(st.value("analyser", ""), "dnn");
  EXPECT_EQ(st.value("model_version", ""), "takeover-v3");
  EXPECT_GT(st["published"].value("I", 0), 0);
}
