// Multi-host suite (issue 6): the four stages on four "compute units" (Linux network
// namespaces joined by veth pairs to a bridge, 10.77.0.0/24, nothing routed outside),
// configured only by deploy/cyclonedds/multihost.xml (named interface, multicast off,
// unicast peers). A forced journey gives the same alerts and MRM as on loopback; a cut
// of the planner unit's link is detected (deadline misses, liveliness lost) and the
// loop recovers when the link comes back. Journey-time assertions scale with the
// configured periods (timer 5 s, tau 15 s); real-time bounds derive from the 1 s lease.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include <gtest/gtest.h>

#include "rig.hpp"
#include "safescad/controller_table.hpp"

using namespace safescad;
using namespace safescad::deploytest;

namespace {
constexpr double kScale = 10.0;              // journey seconds per real second
constexpr double kSlack = 1.5;               // journey seconds for three DDS hops across the bridge and scheduling
constexpr double kLeaseS = 1.0;              // liveliness lease of every writer (common/qos.hpp), real seconds
constexpr double kParticipantLeaseS = 10.0;  // Cyclone's default participant lease (multihost.xml keeps it)
const std::vector<std::string> kHosts = {"monitor", "analyse", "plan", "execute", "operator"};

uint32_t domain_for(int salt) { return static_cast<uint32_t>(1 + (static_cast<int>(getpid()) * 11 + salt) % 200); }

std::string profile_uri() { return std::string("file://") + SAFESCAD_SOURCE_DIR + "/deploy/cyclonedds/multihost.xml"; }

std::vector<std::string> unit_env(const NetnsLab& lab) {
  return {"CYCLONEDDS_URI=" + profile_uri(),
          "SAFESCAD_DDS_INTERFACE=eth0",
          "SAFESCAD_PEER_MONITOR=" + lab.address("monitor"),
          "SAFESCAD_PEER_ANALYSE=" + lab.address("analyse"),
          "SAFESCAD_PEER_PLAN=" + lab.address("plan"),
          "SAFESCAD_PEER_EXECUTE=" + lab.address("execute"),
          "SAFESCAD_PEER_OPERATOR=" + lab.address("operator")};
}
void export_env(const std::vector<std::string>& env) {
  for (const auto& e : env) {
    const auto eq = e.find('=');
    setenv(e.substr(0, eq).c_str(), e.substr(eq + 1).c_str(), 1);
  }
}

std::string write_table(const Rig& rig, uint16_t s_choice, uint16_t i_choice) {
  ControllerTable t;
  t.id = "multihost";
  t.version = 1;
  t.dims = {3, 2, 2};
  t.options.assign(8, s_choice);
  t.options.insert(t.options.end(), 8, i_choice);
  seal(t);
  const std::string p = rig.dir() + "/table.json";
  save_table_file(t, p).value_or_throw();
  return p;
}

void start_loop(Rig& rig, const NetnsLab& lab, const std::string& table, const std::string& script, double journey) {
  const auto env = unit_env(lab);
  rig.start("execute", {}, env, lab.ns("execute"));
  rig.start("plan", {"--table", table}, env, lab.ns("plan"));
  rig.start("analyse", {"--analyser", "oracle"}, env, lab.ns("analyse"));
  export_env(env);
  rig.observe(profile_uri(), &lab, "operator");
  rig.start("monitor", {"--driver-script", script, "--journey", std::to_string(journey), "--seed", "7"}, env,
            lab.ns("monitor"));
}

const Seen* first_after(const std::vector<Seen>& v, double t0, auto pred) {
  for (const auto& c : v)
    if (c.t_s >= t0 && pred(c)) return &c;
  return nullptr;
}
}  // namespace

// The profile itself, checked inside a unit as each stage's start-up check would.
TEST(Multihost, ProfileChecksInsideAUnit) {
  NetnsLab lab(kHosts);
  std::string out;
  std::string env;
  for (const auto& e : unit_env(lab)) env += "'" + e + "' ";
  const std::string tool = std::string(SAFESCAD_BIN_DIR) + "/safescad-dds-config";
  ASSERT_EQ(sh("ip netns exec " + lab.ns("plan") + " env " + env + tool, &out), 0) << out;
  EXPECT_NE(out.find("interfaces eth0; multicast false; peers 10.77.0.1,10.77.0.2,10.77.0.3,10.77.0.4,10.77.0.5"),
            std::string::npos)
      << out;
  // A unit whose interface is misnamed fails with the file, line and interface.
  ASSERT_EQ(sh("ip netns exec " + lab.ns("plan") + " env " + env + " SAFESCAD_DDS_INTERFACE=eth7 " + tool, &out), 1);
  EXPECT_NE(out.find("multihost.xml:"), std::string::npos) << out;
  EXPECT_NE(out.find("network interface 'eth7' does not exist"), std::string::npos) << out;
}

TEST(Multihost, ForcedJourneyAcrossFourUnits) {
  NetnsLab lab(kHosts);
  Rig rig("multihost-journey", domain_for(1), kScale, 2.5);
  start_loop(rig, lab, write_table(rig, 4, 7), "0:A,10:S,40:I", 70);
  rig.wait_until_journey(70);
  for (int i = 0; i < 200 && !rig.stage("monitor").poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(rig.stage("monitor").poll().value_or(-1), 0) << rig.log_of("monitor");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto cmds = rig.commands();
  ASSERT_FALSE(cmds.empty()) << rig.log_of("execute");

  const auto* acoustic = first_after(cmds, 0, [](const Seen& c) { return c.cmd.acoustic; });
  ASSERT_NE(acoustic, nullptr);
  EXPECT_GE(acoustic->t_s, 10.0);
  EXPECT_LE(acoustic->t_s, 10.0 + kSlack);
  EXPECT_FALSE(acoustic->cmd.haptic);
  EXPECT_FLOAT_EQ(acoustic->cmd.speed_setpoint_kmh, 60.0f);
  const auto* both = first_after(cmds, 0, [](const Seen& c) { return c.cmd.acoustic && c.cmd.haptic && !c.cmd.mrm; });
  ASSERT_NE(both, nullptr);
  EXPECT_GE(both->t_s, 40.0);
  EXPECT_LE(both->t_s, 40.0 + kSlack);
  EXPECT_FLOAT_EQ(both->cmd.speed_setpoint_kmh, 30.0f);
  const auto* mrm = first_after(cmds, 0, [](const Seen& c) { return c.cmd.mrm; });
  ASSERT_NE(mrm, nullptr) << rig.log_of("execute");
  EXPECT_GE(mrm->t_s, 55.0);
  EXPECT_LE(mrm->t_s, 55.0 + kSlack);
  EXPECT_TRUE(mrm->cmd.transition_demand);

  const auto [lat_med, lat_max] = plan_latency_ms(rig.plans());
  std::printf(
      "[measured] sensor sample -> plan at the operator unit (3 hops across the bridge): median %.2f ms, max %.2f ms\n",
      lat_med, lat_max);
  rig.stop_all();
  const auto ex = read_json(rig.stats_path("execute"));
  EXPECT_EQ(ex["mrms"], 1);
  const auto pl = read_json(rig.stats_path("plan"));
  EXPECT_EQ(pl["topics"]["safescad_Attentiveness"]["lost"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["lost"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["received"], pl["topics"]["safescad_Plan"]["sent"]);
  const auto mon = read_json(rig.stats_path("monitor"));
  EXPECT_EQ(mon["journey"]["level_changes"], 2);
}

// The planner unit's cable is pulled for 4 s real (longer than the 1 s liveliness lease,
// shorter than the 10 s participant lease and than the take-over window, which this
// test sets to 60 journey s = 6 s real so that the fail-safe MRM does not end the story)
// and plugged back in.
TEST(Multihost, LinkCutIsDetectedAndTheLoopRecovers) {
  NetnsLab lab(kHosts);
  Rig rig("multihost-cut", domain_for(2), kScale, 2.5);
  // SAFESCAD_MULTIHOST_CUT_S (default 4) lengthens the cut, e.g. beyond the participant lease.
  const char* cut_env = std::getenv("SAFESCAD_MULTIHOST_CUT_S");
  const double cut_s = cut_env ? std::atof(cut_env) : 4.0;
  ASSERT_GE(cut_s, 2.0 * kLeaseS) << "SAFESCAD_MULTIHOST_CUT_S must exceed two leases";
  const std::string exec_cfg = rig.dir() + "/execute.toml";
  std::ofstream(exec_cfg) << "takeover_window_s = " << std::max(60.0, (cut_s + 3.0) * kScale) << "\n";
  const auto env = unit_env(lab);
  rig.start("execute", {"--config", exec_cfg}, env, lab.ns("execute"));
  rig.start("plan", {"--table", write_table(rig, 4, 7)}, env, lab.ns("plan"));
  rig.start("analyse", {"--analyser", "oracle"}, env, lab.ns("analyse"));
  export_env(env);
  rig.observe(profile_uri(), &lab, "operator");
  // S from 10 s: the planner sends acoustic (combination 4), then timer plans every 5 s.
  rig.start("monitor",
            {"--driver-script", "0:A,10:S", "--journey", std::to_string(60 + cut_s * kScale + 60), "--seed", "7"}, env,
            lab.ns("monitor"));
  rig.wait_until_journey(60);
  const double cut_wall = wall_s();
  const double cut_t = rig.clock().now_s();
  lab.link_down("plan");
  std::this_thread::sleep_for(std::chrono::duration<double>(cut_s));
  const double restore_wall = wall_s();
  const double restore_t = rig.clock().now_s();
  lab.link_up("plan");
  rig.wait_until_journey(restore_t + 40);

  const auto plans = rig.plans();
  const auto cmds = rig.commands();
  const auto live = rig.plan_liveliness();
  ASSERT_FALSE(plans.empty()) << rig.log_of("plan");

  // Plans arrive before the cut, none while cut, and again after the restore.
  size_t before = 0, during = 0, after = 0;
  uint64_t last_seq_before = 0;
  const Seen* first_back = nullptr;
  for (const auto& p : plans) {
    if (p.wall_s < cut_wall) {
      ++before;
      last_seq_before = p.plan.stamp.seq;
    } else if (p.wall_s < restore_wall) {
      ++during;
    } else {
      ++after;
      if (!first_back) first_back = &p;
    }
  }
  EXPECT_GE(before, 8u);
  EXPECT_LE(during, 1u) << "plans crossed a cut link";  // one may have been in flight
  ASSERT_NE(first_back, nullptr) << "plans never resumed after the link came back";
  const double resume_s = first_back->wall_s - restore_wall;
  EXPECT_LT(resume_s, 3.0);
  // Within the participant lease the match survives and reliable delivery brings the plans
  // made while cut, late; beyond it the match is dropped and rediscovered, and the plans
  // made meanwhile are gone (volatile durability) but counted as lost downstream.
  const bool within_lease = cut_s < kParticipantLeaseS - 1.0;
  if (within_lease) {
    for (size_t i = 1; i < plans.size(); ++i) EXPECT_EQ(plans[i].plan.stamp.seq, plans[i - 1].plan.stamp.seq + 1);
  }

  // Detection, as any reader of plans sees it: liveliness lost about one lease after the cut.
  std::optional<double> lost_at, back_at;
  for (const auto& l : live) {
    if (l.alive == 0 && l.wall_s > cut_wall && !lost_at) lost_at = l.wall_s;
    if (l.alive > 0 && l.wall_s > restore_wall && !back_at) back_at = l.wall_s;
  }
  ASSERT_TRUE(lost_at.has_value()) << "the observer never saw the planner's liveliness lost";
  ASSERT_TRUE(back_at.has_value()) << "the planner's liveliness never came back";
  const double detect_s = *lost_at - cut_wall;
  EXPECT_GE(detect_s, 0.5 * kLeaseS);
  EXPECT_LE(detect_s, 2.0 * kLeaseS);
  const double alive_again_s = *back_at - restore_wall;
  EXPECT_LT(alive_again_s, 3.0);

  // Execute reacts: the safe default with a transition demand while the planner is gone ...
  const auto* safe = first_after(cmds, cut_t, [](const Seen& c) { return c.cmd.transition_demand; });
  ASSERT_NE(safe, nullptr) << rig.log_of("execute");
  EXPECT_LE(safe->wall_s - cut_wall, 2.0 * kLeaseS + 0.5);
  // ... and follows the planner again once it is back: a planner decision after the restore.
  const auto* fresh = first_after(cmds, restore_t, [&](const Seen& c) {
    return c.cmd.plan_seq > last_seq_before && !c.cmd.transition_demand && !c.cmd.mrm;
  });
  ASSERT_NE(fresh, nullptr) << rig.log_of("execute");
  const double control_back_s = fresh->wall_s - restore_wall;

  rig.stop_all();
  const auto pl = read_json(rig.stats_path("plan"));
  const auto ex = read_json(rig.stats_path("execute"));
  EXPECT_EQ(ex["mrms"], 0);
  std::vector<std::string> events;
  for (const auto& e : ex["events"]) events.push_back(e["event"].get<std::string>());
  EXPECT_NE(std::find(events.begin(), events.end(), "planner_lost"), events.end());
  EXPECT_NE(std::find(events.begin(), events.end(), "planner_back"), events.end());
  const std::string plan_log = rig.log_of("plan"), exec_log = rig.log_of("execute");
  EXPECT_NE(plan_log.find("no classification for"), std::string::npos) << plan_log;
  EXPECT_NE(plan_log.find("classifications flowing again"), std::string::npos) << plan_log;
  EXPECT_NE(exec_log.find("planner liveliness lost"), std::string::npos) << exec_log;
  EXPECT_NE(exec_log.find("planner alive again"), std::string::npos) << exec_log;
  const auto& pa = pl["topics"]["safescad_Attentiveness"];
  EXPECT_GE(pa["deadline_missed"].get<int>(), 1) << "the planner did not notice its upstream went silent";
  EXPECT_GE(pa["liveliness_changes"].get<int>(), 2);
  // Classifications (10 Hz) made while cut overflow the 256-deep reliable history: the loss
  // is counted, and confined to what was sent during the cut.
  const double cut_journey_s = (restore_wall - cut_wall) * kScale;
  EXPECT_LE(pa["lost"].get<double>(), cut_journey_s * 10.0 + 10.0);
  const auto& ep = ex["topics"]["safescad_Plan"];
  EXPECT_GE(ep["liveliness_changes"].get<int>(), 2) << "execute did not see the planner go and come back";
  const int sent = pl["topics"]["safescad_Plan"]["sent"].get<int>();
  if (within_lease) {
    EXPECT_EQ(ep["lost"], 0);
    EXPECT_EQ(ep["received"], sent);
  } else {
    EXPECT_EQ(ep["received"].get<int>() + ep["lost"].get<int>(), sent)
        << "plans missed across the rediscovery were not counted as lost (the sequence tracker keys writers by "
           "publication handle, which changes when the match is rediscovered)";
  }

  std::printf(
      "[measured] cut at journey %.1f s for %.1f s real: liveliness lost after %.3f s, safe default after "
      "%.3f s; after the restore plans resumed in %.3f s, liveliness in %.3f s, planner control in %.3f s; "
      "%zu plans before, %zu after; %d classifications lost at the planner (history 256), %d plans lost at execute\n",
      cut_t, restore_wall - cut_wall, detect_s, safe->wall_s - cut_wall, resume_s, alive_again_s, control_back_s,
      before, after, pa["lost"].get<int>(), ep["lost"].get<int>());
  RecordProperty("detect_s", std::to_string(detect_s));
  RecordProperty("resume_s", std::to_string(resume_s));
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  const std::string why = netns_unavailable_reason();
  if (!why.empty()) {
    std::printf("SKIPPED: the multihost suite %s\n", why.c_str());
    return 77;
  }
  return RUN_ALL_TESTS();
}
