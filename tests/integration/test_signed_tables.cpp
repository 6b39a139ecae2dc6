// Signed controller tables (issue 6): a planner configured with table_public_key loads
// and hot-swaps only tables signed by that key, whether or not DDS Security is on. The
// operator path is the real one: safescad-sign keygen/sign, safescad-table publish.
// Unsigned tables, tables signed by another key and tables whose signature does not
// verify are refused with a logged reason and the running table stays; a properly
// signed newer table is swapped in and persisted with its signature, so a restarted
// planner comes back with it. A planner started with an unsigned table file, or with an
// unreadable key, refuses to start and says why.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/table_signature.hpp"

using namespace safescad;
using safescad::testing::Loop;

namespace {
constexpr double kScale = 10.0;

ControllerTable table(uint32_t version, uint16_t s_choice, const std::string& id) {
  ControllerTable t;
  t.id = id;
  t.version = version;
  t.dims = {3, 2, 2};
  t.options.assign(8, s_choice);
  t.options.insert(t.options.end(), 8, 7);
  seal(t);
  return t;
}

std::string bin(const std::string& tool) { return std::string(SAFESCAD_BIN_DIR) + "/" + tool; }

int run(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }

// Writes the table file and, with a key, its detached signature via safescad-sign.
std::string write_table(const Loop& loop, const ControllerTable& t, const std::string& name, const std::string& key) {
  const std::string p = loop.dir() + "/" + name;
  save_table_file(t, p).value_or_throw();
  if (!key.empty()) {
    EXPECT_EQ(run(bin("safescad-sign") + " sign " + p + " --key " + key), 0);
  }
  return p;
}

std::string write_config(const Loop& loop, const std::string& key) {
  const std::string p = loop.dir() + "/plan.toml";
  std::ofstream(p) << "table_public_key = \"" << key << "\"\n";
  return p;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

void keygen(const Loop& loop, const std::string& name) {
  ASSERT_EQ(run(bin("safescad-sign") + " keygen --private " + loop.dir() + "/" + name + ".key --public " + loop.dir() +
                "/" + name + ".pub"),
            0);
}
}  // namespace

TEST(SignedTables, OnlyTablesSignedByTheTrustedKeyAreSwappedIn) {
  Loop loop(31, kScale);
  keygen(loop, "synth");
  keygen(loop, "intruder");
  const std::string key = loop.dir() + "/synth.key", pub = loop.dir() + "/synth.pub";
  const std::string config = write_config(loop, pub), state = loop.dir() + "/state";
  std::filesystem::create_directories(state);
  const std::string first = write_table(loop, table(1, 4, "first"), "first.json", key);

  loop.start("execute");
  loop.start("plan", {"--config", config, "--table", first, "--state-dir", state});
  loop.start("analyse", {"--analyser", "oracle"});
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A,3:S", "--journey", "40", "--seed", "7"});
  const auto publish = [&](const std::string& file, const std::string& extra) {
    return run(bin("safescad-table") + " publish " + file + " --domain " + std::to_string(loop.domain()) +
               " --linger 0.3 " + extra);
  };

  loop.wait_until_journey(6);
  // Unsigned: the same path an attacker without the key would use.
  EXPECT_EQ(publish(write_table(loop, table(2, 1, "unsigned"), "unsigned.json", ""), ""), 0);
  loop.wait_until_journey(12);
  // Signed, but by a key the planner does not trust.
  EXPECT_EQ(publish(write_table(loop, table(3, 1, "intruder"), "intruder.json", loop.dir() + "/intruder.key"), ""), 0);
  loop.wait_until_journey(18);
  // A genuine signature moved onto another table (claiming the trusted key id).
  const ControllerTable genuine = table(4, 2, "genuine");
  auto sig = signing::sign(genuine, key);
  ASSERT_TRUE(sig) << sig.error().message;
  ControllerTable forged = table(4, 1, "genuine");
  loop.publish_table(forged, sig->signature, sig->key_id);
  loop.wait_until_journey(24);
  const double swap_at = loop.clock().now_s();
  EXPECT_EQ(publish(write_table(loop, genuine, "genuine.json", key), ""), 0);
  loop.wait_until_journey(34);

  const auto plans = loop.plans();
  ASSERT_FALSE(plans.empty()) << loop.log_of("plan");
  bool seen_v4 = false;
  for (const auto& p : plans) {
    const double t = ns_to_seconds(p.plan.stamp.sim_ns);
    EXPECT_TRUE(p.plan.table_version == 1 || p.plan.table_version == 4) << "a refused table was applied";
    if (t < swap_at) {
      EXPECT_EQ(p.plan.table_version, 1u);
    }
    if (p.plan.table_version == 4) {
      seen_v4 = true;
      EXPECT_EQ(p.plan.combination, 2);
    }
  }
  EXPECT_TRUE(seen_v4) << loop.log_of("plan");

  loop.stage("monitor").stop();
  loop.stage("analyse").stop();
  loop.stage("plan").stop();
  const std::string log = loop.log_of("plan");
  EXPECT_NE(log.find("'unsigned' v2 rejected: table 'unsigned' v2 is unsigned"), std::string::npos) << log;
  EXPECT_NE(log.find("'intruder' v3 rejected: table 'intruder' v3 is signed by key-id"), std::string::npos) << log;
  EXPECT_NE(log.find("'genuine' v4 rejected"), std::string::npos) << log;
  EXPECT_NE(log.find("signature verified"), std::string::npos) << log;
  const auto pl = read_json(loop.stats_path("plan"));
  EXPECT_EQ(pl["table_swaps"], 1);
  EXPECT_EQ(pl["tables_rejected"], 3);
  EXPECT_EQ(pl["active_table"]["id"], "genuine");

  // Persisted with its signature: a restarted planner resumes with the swapped-in table,
  // and refuses the persisted one once its signature file is damaged.
  ASSERT_TRUE(std::filesystem::exists(state + "/active-table.json.sig"));
  EXPECT_EQ(run(bin("safescad-sign") + " verify " + state + "/active-table.json --public " + pub), 0);
  loop.restart("plan");
  loop.wait_until_journey(37);
  loop.stage("plan").stop();
  EXPECT_NE(loop.log_of("plan").find("from " + state + "/active-table.json"), std::string::npos) << loop.log_of("plan");

  std::ofstream(state + "/active-table.json.sig", std::ios::trunc) << "{\"damaged\": true}\n";
  loop.restart("plan");
  loop.wait_until_journey(39);
  loop.stage("plan").stop();
  const std::string log2 = loop.log_of("plan");
  EXPECT_NE(log2.find("ignoring persisted table"), std::string::npos) << log2;
  EXPECT_NE(log2.find("from " + first), std::string::npos) << log2;
}

TEST(SignedTables, PlannerRefusesToStartWithAnUnsignedTableOrABadKey) {
  Loop loop(32, kScale);
  keygen(loop, "synth");
  const std::string pub = loop.dir() + "/synth.pub";
  const std::string unsigned_file = write_table(loop, table(1, 4, "unsigned"), "unsigned.json", "");
  const std::string plan = bin("safescad-plan") + " --domain " + std::to_string(loop.domain()) + " --config ";
  const std::string out = loop.dir() + "/out.txt";

  EXPECT_NE(std::system((plan + write_config(loop, pub) + " --table " + unsigned_file + " >" + out + " 2>&1").c_str()),
            0);
  std::ifstream in1(out);
  const std::string msg1((std::istreambuf_iterator<char>(in1)), std::istreambuf_iterator<char>());
  EXPECT_NE(msg1.find("unsigned.json.sig"), std::string::npos) << msg1;

  EXPECT_NE(std::system((plan + write_config(loop, loop.dir() + "/missing.pub") + " >" + out + " 2>&1").c_str()), 0);
  std::ifstream in2(out);
  const std::string msg2((std::istreambuf_iterator<char>(in2)), std::istreambuf_iterator<char>());
  EXPECT_NE(msg2.find("table_public_key"), std::string::npos) << msg2;
  EXPECT_NE(msg2.find("missing.pub"), std::string::npos) << msg2;
}
