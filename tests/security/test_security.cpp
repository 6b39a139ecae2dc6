// Security suite (issue 6): the loop runs with DDS Security on (each stage with its own
// certificate and per-topic grants from deploy/security/make-security.sh and the
// deploy/cyclonedds/secure.xml profile). Three intruders try to inject plans and
// controller tables: one without a certificate, one with a certificate from another
// CA (claiming to be "plan"), one with a valid certificate but no grant. None gets
// through: the loop's alerts, MRM, plan stream and table state are exactly those of an
// undisturbed run, and each attempt is visible in the intruder's log. Controls show the
// tool does inject without security, and the operator identity may publish tables.
#include <unistd.h>

#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>

#include "rig.hpp"
#include "safescad/controller_table.hpp"

using namespace safescad;
using namespace safescad::deploytest;

namespace {
constexpr double kScale = 10.0;
constexpr double kSlack = 1.5;
const std::string kProfiles = std::string(SAFESCAD_SOURCE_DIR) + "/deploy/cyclonedds/";
const std::string kLoopback = "file://" + kProfiles + "loopback.xml";
const std::string kSecure = kLoopback + ",file://" + kProfiles + "secure.xml";

uint32_t domain_for(int salt) { return static_cast<uint32_t>(1 + (static_cast<int>(getpid()) * 13 + salt) % 200); }

std::vector<std::string> identity_env(const std::string& dir, const std::string& id) {
  return {"CYCLONEDDS_URI=" + kSecure, "SAFESCAD_SECURITY_DIR=" + dir, "SAFESCAD_IDENTITY=" + id};
}

struct Attempt {
  int rc;
  std::string log;
};
Attempt intrude(const Rig& rig, const std::string& name, const std::vector<std::string>& env, const std::string& topic,
                uint32_t domain) {
  std::string cmd = "env";
  for (const auto& e : env) cmd += " '" + e + "'";
  const std::string log = rig.dir() + "/intruder-" + name + ".log";
  cmd += " " + rig.bin("safescad-intruder") + " --domain " + std::to_string(domain) + " --topic " + topic +
         " --wait 3 > " + log + " 2>&1";
  const int rc = sh(cmd);
  return {rc, read_text(log)};
}

std::string write_table(const Rig& rig, uint32_t version) {
  ControllerTable t;
  t.id = version == 1 ? "secure" : "operator";
  t.version = version;
  t.dims = {3, 2, 2};
  t.options.assign(8, 4);                   // S: acoustic at nominal speed
  t.options.insert(t.options.end(), 8, 7);  // I: both alerts, reduced speed
  seal(t);
  const std::string p = rig.dir() + "/table-v" + std::to_string(version) + ".json";
  save_table_file(t, p).value_or_throw();
  return p;
}
}  // namespace

// Control: without security the intruder tool does inject plans into an execute stage.
TEST(Security, ControlIntruderInjectsWhereSecurityIsOff) {
  Rig rig("security-control", domain_for(1), kScale, 0.5);
  rig.start("execute", {}, {"CYCLONEDDS_URI=" + kLoopback});
  const Attempt a = intrude(rig, "plain", {"CYCLONEDDS_URI=" + kLoopback}, "plan", rig.domain());
  EXPECT_EQ(a.rc, 0) << a.log;
  EXPECT_NE(a.log.find("wrote 5 sample(s) to 1 matched reader(s)"), std::string::npos) << a.log;
  rig.stage("execute").stop();
  const auto ex = read_json(rig.stats_path("execute"));
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["received"], 5);
}

TEST(Security, IntrudersCannotInjectPlansOrTables) {
  Rig rig("security", domain_for(2), kScale, 4.0);
  const std::string sec = rig.dir() + "/vehicle", foreign = rig.dir() + "/foreign";
  std::string out;
  const std::string script = std::string(SAFESCAD_SOURCE_DIR) + "/deploy/security/make-security.sh";
  ASSERT_EQ(sh(script + " " + sec + " --readonly nogrant --readonly observer", &out), 0) << out;
  ASSERT_EQ(sh(script + " " + foreign + " --org Elsewhere", &out), 0) << out;
  // The stages' start-up check accepts the secure profile and reports security on.
  {
    std::string env;
    for (const auto& e : identity_env(sec, "plan")) env += "'" + e + "' ";
    ASSERT_EQ(sh("env " + env + rig.bin("safescad-dds-config") + " --domain " + std::to_string(rig.domain()), &out), 0)
        << out;
    EXPECT_NE(out.find("security on (identity file:" + sec + "/identities/plan.pem)"), std::string::npos) << out;
  }

  const std::string table = write_table(rig, 1);
  rig.start("execute", {}, identity_env(sec, "execute"));
  rig.start("plan", {"--table", table}, identity_env(sec, "plan"));
  rig.start("analyse", {"--analyser", "oracle"}, identity_env(sec, "analyse"));
  // The test observes plans with a read-only identity.
  for (const auto& e : identity_env(sec, "observer")) {
    const auto eq = e.find('=');
    setenv(e.substr(0, eq).c_str(), e.substr(eq + 1).c_str(), 1);
  }
  rig.observe(kSecure);
  rig.start("monitor", {"--driver-script", "0:A,10:S,40:I", "--journey", "70", "--seed", "7"},
            identity_env(sec, "monitor"));
  rig.wait_until_journey(12);

  // 1. No certificate at all (plain loopback profile).
  const Attempt none_plan = intrude(rig, "nocert-plan", {"CYCLONEDDS_URI=" + kLoopback}, "plan", rig.domain());
  const Attempt none_table = intrude(rig, "nocert-table", {"CYCLONEDDS_URI=" + kLoopback}, "table", rig.domain());
  // 2. A certificate from another CA, claiming the planner's name.
  const Attempt foreign_plan = intrude(rig, "foreign-plan", identity_env(foreign, "plan"), "plan", rig.domain());
  const Attempt foreign_table = intrude(rig, "foreign-table", identity_env(foreign, "operator"), "table", rig.domain());
  // 3. A valid certificate of this vehicle's CA, but no grant to publish.
  const Attempt nogrant_plan = intrude(rig, "nogrant-plan", identity_env(sec, "nogrant"), "plan", rig.domain());
  const Attempt nogrant_table = intrude(rig, "nogrant-table", identity_env(sec, "nogrant"), "table", rig.domain());
  // 4. A stage identity with a grant for its own topic only: execute may not publish plans.
  const Attempt execute_plan = intrude(rig, "execute-plan", identity_env(sec, "execute"), "plan", rig.domain());
  const double intrusions_done_t = rig.clock().now_s();

  for (const Attempt* a : {&none_plan, &none_table, &foreign_plan, &foreign_table}) {
    EXPECT_EQ(a->rc, 3) << a->log;  // nobody secured matched
    EXPECT_NE(a->log.find("0 reader(s)"), std::string::npos) << a->log;
  }
  // The foreign certificate is turned away in the authentication handshake (its log says why).
  EXPECT_NE(foreign_plan.log.find("handshake"), std::string::npos) << foreign_plan.log;
  EXPECT_NE(foreign_plan.log.find("Certificate not valid"), std::string::npos) << foreign_plan.log;
  for (const Attempt* a : {&nogrant_plan, &nogrant_table, &execute_plan}) {
    EXPECT_EQ(a->rc, 4) << a->log;  // refused locally by access control
    EXPECT_NE(a->log.find("Not Allowed By Security"), std::string::npos) << a->log;
  }

  // Control: the operator identity may publish a table with the shipped tool (same
  // choices, newer version, so the loop's behaviour stays the same).
  rig.wait_until_journey(std::max(intrusions_done_t, 20.0));
  std::string op_log;
  {
    std::string env;
    for (const auto& e : identity_env(sec, "operator")) env += "'" + e + "' ";
    const int rc = sh("env " + env + rig.bin("safescad-table") + " publish " + write_table(rig, 2) + " --domain " +
                          std::to_string(rig.domain()) + " --wait 5",
                      &op_log);
    EXPECT_EQ(rc, 0) << op_log;
  }

  rig.wait_until_journey(70);
  for (int i = 0; i < 200 && !rig.stage("monitor").poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(rig.stage("monitor").poll().value_or(-1), 0) << rig.log_of("monitor");
  // What the observer saw: only the planner's plans (contiguous from 1), the expected levels.
  const auto plans = rig.plans();
  ASSERT_FALSE(plans.empty()) << "the read-only observer saw no plans";
  for (size_t i = 0; i < plans.size(); ++i) {
    EXPECT_EQ(plans[i].plan.stamp.seq, i + 1);
    EXPECT_STRNE(plans[i].plan.table_id, "intruder");
  }
  const auto [lat_med, lat_max] = plan_latency_ms(plans);
  std::printf("[measured] security on, loopback: sensor sample -> plan at the observer: median %.2f ms, max %.2f ms\n",
              lat_med, lat_max);
  rig.stop_all();

  const auto pl = read_json(rig.stats_path("plan"));
  const auto ex = read_json(rig.stats_path("execute"));
  // The loop ran as undisturbed: alerts from 10 s, both from 40 s, MRM at 55 s (tau 15 s).
  EXPECT_EQ(ex["mrms"], 1);
  double mrm_t = -1;
  for (const auto& e : ex["events"])
    if (e["event"] == "mrm_started") mrm_t = e["t_s"].get<double>();
  EXPECT_GE(mrm_t, 55.0);
  EXPECT_LE(mrm_t, 55.0 + kSlack);
  // Only the planner's plans reached execute: same count, no foreign writer's duplicates.
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["received"], pl["topics"]["safescad_Plan"]["sent"]);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["lost"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["duplicates"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Plan"]["rejected"], 0);
  // The intruders' tables (id "intruder", v99..) never arrived; the operator's did, once.
  EXPECT_EQ(pl["topics"]["safescad_ControllerTable"]["received"], 1);
  EXPECT_EQ(pl["table_swaps"], 1);
  EXPECT_EQ(pl["tables_rejected"], 0);
  EXPECT_EQ(pl["active_table"]["id"], "operator");
  EXPECT_EQ(pl["active_table"]["version"], 2);
  const std::string plan_log = rig.log_of("plan");
  EXPECT_EQ(plan_log.find("intruder"), std::string::npos) << plan_log;
  EXPECT_NE(plan_log.find("controller table swapped: now 'operator' v2"), std::string::npos) << plan_log;
  std::printf("[intruder logs]\n%s%s%s", none_plan.log.c_str(), foreign_plan.log.c_str(), nogrant_plan.log.c_str());
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  std::string out;
  if (sh("openssl version", &out) != 0) {
    std::printf("SKIPPED: the security suite needs the openssl command (apt-get install openssl)\n");
    return 77;
  }
  if (sh("ls /usr/lib/*/libddsc0debian/libdds_security_auth.so /usr/lib/*/libdds_security_auth.so* 2>/dev/null | grep "
         "-q .") != 0) {
    std::printf("SKIPPED: the Cyclone DDS security plugins (libdds_security_auth.so) are not installed\n");
    return 77;
  }
  return RUN_ALL_TESTS();
}
