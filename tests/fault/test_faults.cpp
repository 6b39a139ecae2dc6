// Fault-injection tests (issue 5): a killed or hung stage is detected within the
// configured bound and the loop enters its documented fail-safe state and recovers when
// the stage restarts; under injected transmit loss the reliable topics lose nothing and
// the loop still reaches the right alerts and the MRM. Bounds are stated in real time
// (liveliness lease 1 s) or journey time (stale_after 2 s, tau 15 s) as configured.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include <nlohmann/json.hpp>

#include "fault_support.hpp"
#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"

using namespace safescad;
using safescad::testing::acoustic_then_both;
using safescad::testing::Loop;
using safescad::testing::read_json;
using safescad::testing::Received;
using safescad::testing::start_downstream;

namespace {
constexpr double kLeaseS = 1.0;        // liveliness lease of every writer (qos.hpp default)
constexpr double kDetectSlackS = 0.6;  // real seconds on top of the lease

std::vector<double> event_times(const nlohmann::json& stats, const std::string& name) {
  std::vector<double> t;
  for (const auto& e : stats.value("events", nlohmann::json::array()))
    if (e.value("event", "") == name) t.push_back(e.value("t_s", 0.0));
  return t;
}

void wait_exit(Loop& loop, const std::string& stage, double real_s) {
  for (int i = 0; i < static_cast<int>(real_s * 20) && !loop.stage(stage).poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
}
}  // namespace

TEST(Fault, KilledPlannerIsDetectedSafeDefaultThenRejoins) {
  constexpr double scale = 10.0;
  Loop loop(11, scale);
  start_downstream(loop, acoustic_then_both(), {}, {"--state-dir", loop.dir()});
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A,5:S", "--journey", "60", "--seed", "3"});
  loop.wait_until_journey(15);
  const double t_kill = loop.clock().now_s();
  loop.stage("plan").kill_now(SIGKILL);
  loop.wait_until_journey(30);
  loop.restart("plan");
  wait_exit(loop, "monitor", 6.0);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  loop.stage("execute").stop();  // first: stopping the planner is itself a planner loss
  loop.stage("analyse").stop();
  loop.stage("plan").stop();

  const auto ex = read_json(loop.stats_path("execute"));
  const auto lost = event_times(ex, "planner_lost");
  ASSERT_EQ(lost.size(), 1u) << loop.log_of("execute");
  const double detect_real_s = (lost[0] - t_kill) / scale;
  EXPECT_GT(detect_real_s, 0.0);
  EXPECT_LE(detect_real_s, kLeaseS + kDetectSlackS) << "detection took " << detect_real_s << " s";
  std::printf("planner kill detected after %.3f s (lease %.1f s)\n", detect_real_s, kLeaseS);
  // The safe default: all alerts, reduced speed, transition demand, no MRM yet.
  const auto cmds = loop.commands();
  const Received* safe = nullptr;
  for (const auto& c : cmds)
    if (c.t_s >= t_kill && c.cmd.transition_demand && !c.cmd.mrm) {
      safe = &c;
      break;
    }
  ASSERT_NE(safe, nullptr);
  EXPECT_TRUE(safe->cmd.acoustic && safe->cmd.haptic);
  EXPECT_EQ(safe->cmd.speed_level, 1);
  // Recovered before tau ran out: no MRM, the planner is back and resumed where it was.
  EXPECT_EQ(event_times(ex, "planner_back").size(), 1u);
  EXPECT_EQ(ex["mrms"], 0) << loop.log_of("execute");
  const std::string plan_log = loop.log_of("plan");
  EXPECT_NE(plan_log.find("resuming from the effectors' state: combination 7"), std::string::npos) << plan_log;
  const Received* back = nullptr;
  for (const auto& c : cmds)
    if (c.t_s > 30 && !c.cmd.transition_demand) {
      back = &c;
      break;
    }
  ASSERT_NE(back, nullptr) << "no normal command after the planner restarted";
  EXPECT_TRUE(back->cmd.acoustic);  // table[S][7] = 4: acoustic at nominal speed
  EXPECT_FALSE(back->cmd.haptic);
  // No duplicate commands: consecutive commands always differ in what they drive.
  for (size_t i = 1; i < cmds.size(); ++i) {
    const auto& a = cmds[i - 1].cmd;
    const auto& b = cmds[i].cmd;
    EXPECT_FALSE(a.alerts == b.alerts && a.speed_level == b.speed_level && a.optical == b.optical &&
                 a.transition_demand == b.transition_demand && a.mrm == b.mrm)
        << "commands " << a.stamp.seq << " and " << b.stamp.seq << " are duplicates";
  }
}

TEST(Fault, HungPlannerThreadIsDetected) {
  constexpr double scale = 10.0;
  Loop loop(12, scale);
  loop.start("execute");
  loop.start("plan", {"--inject-hang-at", "15"});
  loop.start("analyse", {"--analyser", "oracle"});
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A,5:S", "--journey", "50", "--seed", "3"});
  wait_exit(loop, "monitor", 8.0);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0);
  // The planner process is still alive: only its loop hangs.
  EXPECT_FALSE(loop.stage("plan").poll().has_value());
  loop.stage("analyse").stop();
  loop.stage("execute").stop();
  const auto ex = read_json(loop.stats_path("execute"));
  const auto lost = event_times(ex, "planner_lost");
  ASSERT_EQ(lost.size(), 1u) << loop.log_of("execute");
  const double detect_real_s = (lost[0] - 15.0) / scale;
  EXPECT_GT(detect_real_s, 0.0);
  EXPECT_LE(detect_real_s, kLeaseS + kDetectSlackS);
  std::printf("hung planner loop detected after %.3f s (lease %.1f s)\n", detect_real_s, kLeaseS);
  // Still lost after tau: the minimum-risk manoeuvre follows.
  const auto mrm = event_times(ex, "mrm_started");
  ASSERT_EQ(mrm.size(), 1u);
  EXPECT_NEAR(mrm[0], lost[0] + 15.0, 1.0);
}

TEST(Fault, KilledAnalyserMakesThePlannerEscalateAndRecover) {
  constexpr double scale = 4.0;
  const double stale = effective_silence_s(2.0, scale);  // 4 journey s: the 1 s real floor
  Loop loop(13, scale);
  start_downstream(loop, acoustic_then_both());
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A", "--journey", "30", "--seed", "3"});
  loop.wait_until_journey(8);
  const double t_kill = loop.clock().now_s();
  loop.stage("analyse").kill_now(SIGKILL);
  loop.wait_until_journey(20);
  loop.restart("analyse");
  wait_exit(loop, "monitor", 6.0);
  const auto plans = loop.plans();
  // S after `stale` of silence, I after twice that; A again once the restarted analyser
  // publishes.
  const Received *semi = nullptr, *inatt = nullptr, *again = nullptr;
  for (const auto& p : plans) {
    const double t = ns_to_seconds(p.plan.stamp.sim_ns);
    if (t < t_kill) continue;
    if (!semi && p.plan.level == safescad_msg_LEVEL_SEMI) semi = &p;
    if (!inatt && p.plan.level == safescad_msg_LEVEL_INATTENTIVE) inatt = &p;
    if (inatt && !again && p.plan.level == safescad_msg_LEVEL_ATTENTIVE) again = &p;
  }
  ASSERT_NE(semi, nullptr) << loop.log_of("plan");
  ASSERT_NE(inatt, nullptr);
  ASSERT_NE(again, nullptr);
  const double t_semi = ns_to_seconds(semi->plan.stamp.sim_ns), t_inatt = ns_to_seconds(inatt->plan.stamp.sim_ns);
  EXPECT_GE(t_semi - t_kill, stale - 0.5);
  EXPECT_LE(t_semi - t_kill, stale + 1.5);
  EXPECT_NEAR(t_inatt - t_semi, stale, 0.5);
  EXPECT_GE(ns_to_seconds(again->plan.stamp.sim_ns), 20.0);
  EXPECT_EQ(semi->plan.combination, 4);  // the table's S entry: the escalation is a normal wake-up
}

TEST(Fault, KilledExecuteRejoinsAndDrivesTheEffectorsAgain) {
  constexpr double scale = 10.0;
  Loop loop(14, scale);
  start_downstream(loop, acoustic_then_both());
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A,5:S,30:I", "--journey", "50", "--seed", "3"});
  loop.wait_until_journey(15);
  loop.stage("execute").kill_now(SIGKILL);
  loop.wait_until_journey(22);
  const double t_restart = loop.clock().now_s();
  loop.restart("execute");
  wait_exit(loop, "monitor", 6.0);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0);
  loop.stage("analyse").stop();
  loop.stage("plan").stop();
  loop.stage("execute").stop();
  // The restarted execute commands the current plan at the planner's next wake-up (timer
  // within 5 s), and then the I level at 30 s as usual.
  const auto cmds = loop.commands();
  const Received *first = nullptr, *both = nullptr;
  for (const auto& c : cmds) {
    if (!first && c.t_s > t_restart) first = &c;
    if (!both && c.t_s > t_restart && c.cmd.acoustic && c.cmd.haptic && !c.cmd.mrm) both = &c;
  }
  ASSERT_NE(first, nullptr) << loop.log_of("execute");
  EXPECT_LE(first->t_s - t_restart, 5.0 + 1.5);
  EXPECT_TRUE(first->cmd.acoustic);
  ASSERT_NE(both, nullptr);
  EXPECT_NEAR(both->t_s, 30.75, 0.75);
  // The simulator followed both execute processes' commands, none lost.
  const auto mon = read_json(loop.stats_path("monitor"));
  EXPECT_EQ(mon["topics"]["safescad_ActuatorCommand"]["lost"], 0);
  EXPECT_GE(mon["topics"]["safescad_ActuatorCommand"]["received"].get<int>(), 3);
}

TEST(Fault, KilledMonitorGivesUnknownTakeoverWindowThenRejoins) {
  // The sensor stream stops (monitor killed): analyse reports UNKNOWN after its staleness
  // limit, the planner plans for the least attentive level, execute runs the take-over
  // window out (transition demand and MRM tau later); a restarted monitor rejoins the
  // running loop, the driver is attentive again and the MRM ends. Nothing else restarts.
  constexpr double scale = 10.0;
  const double stale = effective_staleness_s(0.5, scale);  // analyse staleness_s, journey s
  constexpr double kRate = 10.0;                           // monitor sample rate, journey Hz
  Loop loop(15, scale);
  start_downstream(loop, acoustic_then_both());
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A", "--journey", "40", "--seed", "3"});
  const pid_t pids[] = {loop.stage("execute").pid(), loop.stage("plan").pid(), loop.stage("analyse").pid()};
  loop.wait_until_journey(6);
  const double t_kill = loop.clock().now_s();
  loop.stage("monitor").kill_now(SIGKILL);
  loop.wait_until_journey(25);  // dead for 19 s: longer than tau (15 s)
  const double t_restart = loop.clock().now_s();
  loop.restart("monitor");
  wait_exit(loop, "monitor", 6.0);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  // The other stages ran through: same processes, still alive.
  EXPECT_EQ(loop.stage("execute").pid(), pids[0]);
  EXPECT_EQ(loop.stage("plan").pid(), pids[1]);
  EXPECT_EQ(loop.stage("analyse").pid(), pids[2]);
  for (const char* st : {"execute", "plan", "analyse"}) EXPECT_FALSE(loop.stage(st).poll().has_value()) << st;
  loop.stage("execute").stop();
  loop.stage("analyse").stop();
  loop.stage("plan").stop();

  // Detection: the first plan made for an unknown/inattentive driver after the kill.
  const auto plans = loop.plans();
  const Received* unknown = nullptr;
  const Received* attentive_again = nullptr;
  for (const auto& p : plans) {
    const double t = ns_to_seconds(p.plan.stamp.sim_ns);
    if (!unknown && t > t_kill && p.plan.level >= safescad_msg_LEVEL_INATTENTIVE) unknown = &p;
    if (unknown && !attentive_again && t > t_restart && p.plan.level == safescad_msg_LEVEL_ATTENTIVE)
      attentive_again = &p;
  }
  ASSERT_NE(unknown, nullptr) << loop.log_of("plan");
  const double t_detect = ns_to_seconds(unknown->plan.stamp.sim_ns);
  const double detect_real_s = (t_detect - t_kill) / scale;
  // Bound: the staleness limit after the last sample (one sample period before the kill
  // at most) plus 0.3 s real for scheduling and two reliable hops.
  const double bound_real_s = (stale + 1.0 / kRate) / scale + 0.3;
  EXPECT_LE(detect_real_s, bound_real_s) << "detection took " << detect_real_s << " s";
  std::printf("monitor kill: plan for UNKNOWN after %.3f s real (%.2f journey s; bound %.2f s real)\n", detect_real_s,
              t_detect - t_kill, bound_real_s);
  EXPECT_EQ(unknown->plan.combination, 7);  // table[I][0] = 7: both alerts, reduced speed

  // The take-over window ran out tau after the driver became unknown.
  const auto ex = read_json(loop.stats_path("execute"));
  const auto td = event_times(ex, "transition_demand");
  const auto mrm = event_times(ex, "mrm_started");
  const auto mrm_end = event_times(ex, "mrm_ended");
  ASSERT_GE(td.size(), 1u) << loop.log_of("execute");
  ASSERT_EQ(mrm.size(), 1u) << loop.log_of("execute");
  EXPECT_NEAR(mrm[0], t_detect + 15.0, 1.0);
  // Recovery: the restarted monitor's samples make the driver attentive again.
  ASSERT_NE(attentive_again, nullptr) << loop.log_of("analyse");
  const double recover_real_s = (ns_to_seconds(attentive_again->plan.stamp.sim_ns) - t_restart) / scale;
  ASSERT_EQ(mrm_end.size(), 1u) << loop.log_of("execute");
  EXPECT_GE(mrm_end[0], t_restart);
  EXPECT_LE(recover_real_s, 3.0) << "recovery took " << recover_real_s << " s real";
  std::printf("monitor restart: attentive plan %.3f s real after the restart (includes process start and discovery)\n",
              recover_real_s);

  // Analyse counted the silence once as an episode, with the raw misses behind it.
  const auto an = read_json(loop.stats_path("analyse"));
  const auto& sc = an["topics"]["safescad_SensorSample"];
  EXPECT_GE(sc["deadline_episodes"].get<int>(), 1) << sc.dump();
  EXPECT_LE(sc["deadline_episodes"].get<int>(), 3) << sc.dump();  // kill, end of journey (+1 at start-up)
  EXPECT_GT(sc["deadline_missed"].get<int>(), sc["deadline_episodes"].get<int>()) << sc.dump();
  // The restarted monitor got the effectors' state (transient-local) and lost no command.
  const auto mon = read_json(loop.stats_path("monitor"));
  EXPECT_EQ(mon["topics"]["safescad_ActuatorCommand"]["lost"], 0);
  EXPECT_GE(mon["topics"]["safescad_ActuatorCommand"]["received"].get<int>(), 1);
}

class Loss : public ::testing::TestWithParam<int> {};

TEST_P(Loss, ReliableTopicsLoseNothingAndTheLoopStillActs) {
  const int permille = GetParam();
  constexpr double scale = 5.0;
  // Reliable delivery after a loss waits for heartbeats and retransmissions, three hops
  // in a row: allowed delay 1 s real up to 30 % loss (measured up to 0.66 s), 2 s real at
  // 50 % (measured ~1.1 s).
  const double slack = (permille >= 500 ? 2.0 : 1.0) * scale;
  // Loss applies to discovery too: at 50 % matching took up to 10 s here, so the stages get
  // 15 s before the journey starts (and once it took more than 20 s, hence the driver's
  // quiet first 30 s below).
  Loop loop(20 + permille / 100, scale, permille >= 500 ? 15.0 : 5.0);
  const std::vector<std::string> env = {safescad::testing::lossy_dds_env(permille)};
  start_downstream(loop, acoustic_then_both(), env);
  loop.observe();
  // The driver becomes S at 30 s and I at 60 s journey time: 6 s real of the journey, after
  // the start-up's wait, for lossy discovery to match the loop before anything happens.
  constexpr double s_at = 30.0, i_at = 60.0, tau = 15.0;
  loop.start("monitor", {"--driver-script", "0:A,30:S,60:I", "--journey", "90", "--seed", "3", "--rate", "20"}, env);
  wait_exit(loop, "monitor", 40.0);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  loop.stage("analyse").stop();
  loop.stage("plan").stop();
  loop.stage("execute").stop();

  // Loss applies to discovery as well, and at 50 % the monitor -> analyse -> plan path has
  // been seen to match seconds after the journey started (once 5 s real late, with the S
  // phase already under way). The alert times are held against when the loop could first
  // know: the nominal time, or the first plan that a real classification caused (level A:
  // the fail-safe never plans A), whichever is later. The match itself must come before
  // the driver becomes S, with the same slack, or the journey tests nothing.
  const auto plans = loop.plans();
  const auto first_a = std::find_if(plans.begin(), plans.end(),
                                    [](const Received& p) { return p.plan.level == safescad_msg_LEVEL_ATTENTIVE; });
  ASSERT_NE(first_a, plans.end()) << loop.log_of("plan");
  const double connected_s = ns_to_seconds(first_a->plan.stamp.sim_ns);
  ASSERT_LT(connected_s, s_at + slack) << "the loop connected only at journey time " << connected_s << " s";
  const auto cmds = loop.commands();
  const Received *acoustic = nullptr, *mrm = nullptr;
  for (const auto& c : cmds) {
    if (!acoustic && c.cmd.acoustic && !c.cmd.haptic) acoustic = &c;
    if (!mrm && c.cmd.mrm) mrm = &c;
  }
  ASSERT_NE(acoustic, nullptr);
  const double acoustic_due = std::max(s_at, connected_s);
  EXPECT_NEAR(ns_to_seconds(acoustic->cmd.stamp.sim_ns), acoustic_due + slack / 2, slack / 2);
  ASSERT_NE(mrm, nullptr);
  EXPECT_NEAR(ns_to_seconds(mrm->cmd.stamp.sim_ns), i_at + tau + slack / 2, slack / 2);

  const auto mon = read_json(loop.stats_path("monitor"));
  const auto an = read_json(loop.stats_path("analyse"));
  const auto pl = read_json(loop.stats_path("plan"));
  const auto ex = read_json(loop.stats_path("execute"));
  EXPECT_EQ(pl["topics"]["safescad_Attentiveness"]["lost"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Attentiveness"]["lost"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["lost"], 0);
  EXPECT_EQ(mon["topics"]["safescad_ActuatorCommand"]["lost"], 0);
  // Every plan the planner sent reached execute (the planner is stopped after the journey,
  // so nothing is in flight when it goes).
  EXPECT_EQ(pl["topics"]["safescad_Plan"]["sent"], ex["topics"]["safescad_Plan"]["received"]);
  // The best-effort sensor stream degrades by about the injected loss (each sample is one
  // packet here): measured loss within +-8 points of it. Counted from the sequence gaps the
  // analyser saw, so samples sent before the match (discovery is lossy too) do not count.
  const auto& an_sensor = an["topics"]["safescad_SensorSample"];
  const double got = an_sensor["received"].get<double>();
  const double gaps = an_sensor["lost"].get<double>();
  const double sent = mon["topics"]["safescad_SensorSample"]["sent"].get<double>();
  const double measured = gaps / (got + gaps);
  std::printf(
      "injected %.1f%% loss: loop connected at journey %.2f s, sensor stream lost %.1f%% after that (%g of %g; %g of "
      "%g sent in all), reliable topics lost 0; acoustic %.2f s and MRM %.2f s real after their due times\n",
      permille / 10.0, connected_s, 100 * measured, gaps, got + gaps, sent - got, sent,
      (ns_to_seconds(acoustic->cmd.stamp.sim_ns) - acoustic_due) / scale,
      (ns_to_seconds(mrm->cmd.stamp.sim_ns) - i_at - tau) / scale);
  EXPECT_NEAR(measured, permille / 1000.0, 0.08);
}

INSTANTIATE_TEST_SUITE_P(Permille, Loss, ::testing::Values(100, 300, 500));

TEST(Fault, HotSwapUnderLossNeverAppliesARejectedTableNorLeavesThePlannerWithout) {
  // 30 % transmit loss on every process, the table publisher (this test) included; the
  // driver keeps changing level so the planner plans all the time. Every 3 journey s a
  // table arrives: valid newer ones alternate with each kind of bad one (wrong
  // dimensions, option out of range, digest mismatch, older version). Every table
  // arrives (reliable), every bad one is rejected, every plan names a table that was
  // accepted and that had arrived by then, and plans never stop.
  constexpr double scale = 5.0;
  constexpr int kPermille = 300;
  Loop loop(27, scale, 6.0);
  const std::vector<std::string> env = {safescad::testing::lossy_dds_env(kPermille)};
  start_downstream(loop, acoustic_then_both(), env);  // table version 1
  setenv("CYCLONEDDS_URI", safescad::testing::lossy_dds_env(kPermille).substr(std::strlen("CYCLONEDDS_URI=")).c_str(),
         1);
  loop.observe();  // this process's participant (observer and table writer) loses 30 % too
  loop.start("monitor",
             {"--driver-script", "0:A,4:S,8:I,12:S,16:A,20:S,24:I,28:S,32:A,36:S,40:I,44:S,48:A,52:S", "--journey",
              "60", "--seed", "5", "--rate", "20"},
             env);

  auto good = [](uint32_t version) {
    ControllerTable t = acoustic_then_both();
    t.id = "good-v" + std::to_string(version);
    t.version = version;
    for (size_t i = 0; i < t.options.size(); ++i) t.options[i] = static_cast<uint16_t>((i + version) % 8);
    seal(t);
    return t;
  };
  struct Published {
    double at_s;
    ControllerTable t;
    bool valid;
  };
  std::vector<Published> published;
  uint32_t next_version = 2;
  for (int i = 0; i < 14; ++i) {
    const double at = 6.0 + 3.0 * i;
    loop.wait_until_journey(at);
    ControllerTable t;
    bool valid = i % 2 == 0;
    if (valid) {
      t = good(next_version++);
    } else {
      t = good(next_version + 10);  // newer than anything, so only its defect can reject it
      switch ((i / 2) % 4) {
        case 0:
          t.dims = {2, 2, 2};
          t.options.resize(8);
          seal(t);
          t.id = "bad-dims";
          break;
        case 1:
          t.options[3] = 99;
          t.id = "bad-option";
          seal(t);
          break;
        case 2:
          t.options[3] = static_cast<uint16_t>((t.options[3] + 1) % 8);
          t.id = "bad-digest";
          break;
        case 3:
          t = good(1);
          t.id = "bad-older";
          seal(t);
          break;
      }
    }
    loop.publish_table(t);
    published.push_back({loop.clock().now_s(), t, valid});
  }
  wait_exit(loop, "monitor", 25.0);
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  // Upstream first, execute last: every plan the planner sent is then delivered before
  // execute stops (it keeps planning after the journey, for the now unknown driver).
  loop.stage("analyse").stop();
  loop.stage("plan").stop();
  loop.stage("execute").stop();
  safescad::testing::use_loopback_dds();

  const auto pl = read_json(loop.stats_path("plan"));
  const auto ex = read_json(loop.stats_path("execute"));
  const int n_good =
      static_cast<int>(std::count_if(published.begin(), published.end(), [](auto& p) { return p.valid; }));
  const int n_bad = static_cast<int>(published.size()) - n_good;
  EXPECT_EQ(pl["topics"]["safescad_ControllerTable"]["received"], published.size()) << pl.dump();
  EXPECT_EQ(pl["topics"]["safescad_ControllerTable"]["lost"], 0);
  EXPECT_EQ(pl["table_swaps"], n_good);
  EXPECT_EQ(pl["tables_rejected"], n_bad);
  EXPECT_EQ(pl["active_table"]["version"], next_version - 1);
  const std::string log = loop.log_of("plan");
  for (const char* reason : {"'bad-dims'", "'bad-option'", "'bad-digest'", "'bad-older'"})
    EXPECT_NE(log.find(reason), std::string::npos) << reason << " not rejected in the log:\n" << log;

  // Every plan names the initial or an accepted table, one already published at its time;
  // versions never go back.
  const auto plans = loop.plans();
  ASSERT_GE(plans.size(), 12u);  // 14 scripted level changes
  uint32_t last_version = 0;
  double last_plan_s = 0, longest_gap_s = 0;
  for (const auto& p : plans) {
    const double t = ns_to_seconds(p.plan.stamp.sim_ns);
    const uint32_t v = p.plan.table_version;
    EXPECT_GE(v, last_version) << "plan seq " << p.plan.stamp.seq << " went back to table v" << v;
    last_version = v;
    if (v != 1) {
      const auto it =
          std::find_if(published.begin(), published.end(), [&](auto& q) { return q.valid && q.t.version == v; });
      ASSERT_NE(it, published.end()) << "plan seq " << p.plan.stamp.seq << " applied table v" << v
                                     << " that was rejected";
      EXPECT_GE(t, it->at_s - 0.5) << "plan seq " << p.plan.stamp.seq << " used v" << v << " before it was published";
      EXPECT_EQ(std::string(p.plan.table_id), it->t.id);
    }
    if (t > 1.0 && t < 58.0) longest_gap_s = std::max(longest_gap_s, t - last_plan_s);
    last_plan_s = t;
  }
  // The driver changes level every 4 s and the timer wakes the planner every 5 s while the
  // driver is not attentive: no gap between plans longer than that (+ delivery slack).
  EXPECT_LE(longest_gap_s, 5.0 + 2.0) << "plans stopped for " << longest_gap_s << " journey s";
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["lost"], 0);
  EXPECT_EQ(pl["topics"]["safescad_Plan"]["sent"], ex["topics"]["safescad_Plan"]["received"]);
  std::printf(
      "hot swap under %d%% loss: %zu tables (%d valid, %d bad) all received, %d swaps, %d rejected, %zu plans, "
      "longest gap between plans %.2f journey s\n",
      kPermille / 10, published.size(), n_good, n_bad, pl["table_swaps"].get<int>(), pl["tables_rejected"].get<int>(),
      plans.size(), longest_gap_s);
}
