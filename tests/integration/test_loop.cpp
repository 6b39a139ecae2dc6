// Integration tests of the whole loop: four real processes over real DDS (loopback,
// private domain). Requirements from issue 2: forced S then I gives the expected alerts
// and speed commands and an MRM after tau; a table published while the loop runs takes
// effect at the next wake-up with no lost or duplicated plans; a malformed table is
// rejected and logged. Time assertions are in journey seconds and scale with the
// configured periods (timer 5 s, tau 15 s).
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"

using namespace safescad;
using safescad::testing::Loop;
using safescad::testing::Received;

namespace {
constexpr double kScale = 10.0;  // 10 journey seconds per real second
constexpr double kSlack = 1.5;   // journey seconds allowed for three DDS hops and scheduling

ControllerTable table(uint32_t version, uint16_t s_choice, uint16_t i_choice, const std::string& id) {
  ControllerTable t;
  t.id = id;
  t.version = version;
  t.dims = {3, 2, 2};
  t.options.assign(8, s_choice);
  t.options.insert(t.options.end(), 8, i_choice);
  seal(t);
  return t;
}

std::string write_table(const Loop& loop, const ControllerTable& t, const std::string& name) {
  const std::string p = loop.dir() + "/" + name;
  save_table_file(t, p).value_or_throw();
  return p;
}

const Received* first_command_after(const std::vector<Received>& cmds, double t0, auto pred) {
  for (const auto& c : cmds)
    if (c.t_s >= t0 && pred(c.cmd)) return &c;
  return nullptr;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

void start_loop(Loop& loop, const std::string& table_file, const std::string& script, double journey) {
  loop.start("execute");
  loop.start("plan", {"--table", table_file});
  loop.start("analyse", {"--analyser", "oracle"});
  loop.observe();
  loop.start("monitor", {"--driver-script", script, "--journey", std::to_string(journey), "--seed", "7"});
}
}  // namespace

TEST(Loop, SemiThenInattentiveGivesAlertsSpeedAndMrm) {
  Loop loop(1, kScale);
  // S -> acoustic at nominal speed (4); I -> both alerts at reduced speed (7).
  const std::string tf = write_table(loop, table(1, 4, 7, "scenario"), "scenario.json");
  start_loop(loop, tf, "0:A,10:S,40:I", 70);
  loop.wait_until_journey(70);
  // Wait for the monitor to finish its journey.
  for (int i = 0; i < 200 && !loop.stage("monitor").poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  const auto cmds = loop.commands();
  ASSERT_FALSE(cmds.empty()) << loop.log_of("execute");

  const auto* acoustic = first_command_after(cmds, 0, [](const msg::ActuatorCommand& c) { return c.acoustic; });
  ASSERT_NE(acoustic, nullptr);
  EXPECT_GE(acoustic->t_s, 10.0);
  EXPECT_LE(acoustic->t_s, 10.0 + kSlack);
  EXPECT_FALSE(acoustic->cmd.haptic);
  EXPECT_FLOAT_EQ(acoustic->cmd.speed_setpoint_kmh, 60.0f);
  EXPECT_EQ(acoustic->cmd.optical, safescad_msg_OPTICAL_WARNING);

  const auto* both =
      first_command_after(cmds, 0, [](const msg::ActuatorCommand& c) { return c.acoustic && c.haptic && !c.mrm; });
  ASSERT_NE(both, nullptr);
  EXPECT_GE(both->t_s, 40.0);
  EXPECT_LE(both->t_s, 40.0 + kSlack);
  EXPECT_FLOAT_EQ(both->cmd.speed_setpoint_kmh, 30.0f);
  EXPECT_EQ(both->cmd.speed_level, 1);

  const auto* mrm = first_command_after(cmds, 0, [](const msg::ActuatorCommand& c) { return c.mrm; });
  ASSERT_NE(mrm, nullptr) << loop.log_of("execute");
  EXPECT_GE(mrm->t_s, 55.0);
  EXPECT_LE(mrm->t_s, 55.0 + kSlack);
  EXPECT_TRUE(mrm->cmd.transition_demand);
  EXPECT_FLOAT_EQ(mrm->cmd.speed_setpoint_kmh, 0.0f);
  // Nothing after the MRM started lifts it: the driver never recovers.
  for (const auto& c : cmds)
    if (c.t_s > mrm->t_s) {
      EXPECT_TRUE(c.cmd.mrm);
    }

  for (const char* st : {"execute", "plan", "analyse"}) loop.stage(st).stop();
  const auto ex = read_json(loop.stats_path("execute"));
  EXPECT_EQ(ex["mrms"], 1);
  const auto mon = read_json(loop.stats_path("monitor"));
  EXPECT_NEAR(mon["journey"]["sim_seconds"].get<double>(), 70.0, 1.0);
  EXPECT_EQ(mon["journey"]["level_changes"], 2);
  // No reliable message was lost on the way.
  const auto pl = read_json(loop.stats_path("plan"));
  EXPECT_EQ(pl["topics"]["safescad_Attentiveness"]["lost"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["lost"], 0);
}

TEST(Loop, HotSwapTakesEffectAtNextWakeUpAndBadTablesAreRejected) {
  Loop loop(2, kScale);
  const std::string tf = write_table(loop, table(1, 4, 7, "first"), "first.json");
  start_loop(loop, tf, "0:A,5:S", 60);
  // Driver is S from t = 5: timer wake-ups at 10, 15, 20, ...
  loop.wait_until_journey(17.5);
  const double swap_at = loop.clock().now_s();
  loop.publish_table(table(2, 2, 7, "second"));  // S -> haptic at nominal speed
  loop.wait_until_journey(30);
  const double bad_at = loop.clock().now_s();
  ControllerTable bad = table(3, 1, 7, "tampered");
  bad.options[0] = 3;  // digest no longer matches
  loop.publish_table(bad);
  loop.wait_until_journey(36);
  loop.publish_table(table(1, 5, 7, "older"));  // older version
  loop.wait_until_journey(50);

  const auto plans = loop.plans();
  ASSERT_GE(plans.size(), 8u) << loop.log_of("plan");
  // Sequence numbers: contiguous, no loss, no duplicates.
  for (size_t i = 1; i < plans.size(); ++i) EXPECT_EQ(plans[i].plan.stamp.seq, plans[i - 1].plan.stamp.seq + 1);
  EXPECT_EQ(plans.front().plan.stamp.seq, 1u);
  bool seen_v2 = false;
  for (const auto& p : plans) {
    const double t = ns_to_seconds(p.plan.stamp.sim_ns);
    if (t < swap_at) {
      EXPECT_EQ(p.plan.table_version, 1u);
      if (p.plan.level == safescad_msg_LEVEL_SEMI) {
        EXPECT_EQ(p.plan.combination, 4);
      }
    } else if (p.plan.table_version == 2) {
      if (!seen_v2) {
        // the first wake-up after the swap is the next timer tick (20 s)
        EXPECT_EQ(p.plan.wake, safescad_msg_WAKE_TIMER);
        EXPECT_NEAR(t, 20.0, kSlack);
      }
      seen_v2 = true;
      EXPECT_EQ(p.plan.combination, 2);
    }
    if (t > bad_at) {
      EXPECT_EQ(p.plan.table_version, 2u) << "a rejected table was applied";
    }
  }
  EXPECT_TRUE(seen_v2);
  const auto cmds = loop.commands();
  const auto* haptic = first_command_after(cmds, swap_at, [](const msg::ActuatorCommand& c) { return c.haptic; });
  ASSERT_NE(haptic, nullptr);
  EXPECT_FALSE(haptic->cmd.acoustic);

  loop.stage("monitor").stop();
  loop.stage("analyse").stop();
  loop.stage("plan").stop();
  const std::string log = loop.log_of("plan");
  EXPECT_NE(log.find("'tampered' v3 rejected: sha256 mismatch"), std::string::npos) << log;
  EXPECT_NE(log.find("'older' v1 rejected: version 1 is not newer"), std::string::npos) << log;
  const auto pl = read_json(loop.stats_path("plan"));
  EXPECT_EQ(pl["table_swaps"], 1);
  EXPECT_EQ(pl["tables_rejected"], 2);
  EXPECT_EQ(pl["active_table"]["id"], "second");
}
