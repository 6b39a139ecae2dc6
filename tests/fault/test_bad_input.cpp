// Bad-input fault tests beyond unit level (issue 5): real stage processes started with a
// corrupt configuration, a missing or corrupt model file and bad command-line values must
// refuse to start with an error naming what is wrong; malformed sensor values injected
// over DDS into a running loop are rejected, named in the log and counted, while the loop
// keeps running and loses nothing; IDL samples the C API would crash on are refused before
// dds_write. Also: writers that block on a full reliable history are bounded and counted,
// and the launcher summary carries every per-topic counter.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "fault_support.hpp"
#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/launcher/process.hpp"
#include "safescad/topic_health.hpp"

using namespace safescad;
using safescad::testing::acoustic_then_both;
using safescad::testing::Loop;
using safescad::testing::read_json;
using safescad::testing::start_downstream;

namespace {
std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string temp_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string d = ::testing::TempDir() + "safescad-bad-" + std::to_string(getpid()) + "-" + info->name();
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
}

struct Exit {
  int code;
  std::string output;
};

/// Runs safescad-<stage> with args to completion (it must exit by itself within 10 s).
Exit run_stage(const std::string& dir, const std::string& stage, std::vector<std::string> args,
               const std::vector<std::string>& env = {}) {
  static int n = 0;
  const std::string log = dir + "/" + stage + "-" + std::to_string(++n) + ".log";
  args.insert(args.begin(), std::string(SAFESCAD_BIN_DIR) + "/safescad-" + stage);
  launcher::ChildProcess p(stage, args, log, env);
  std::optional<int> rc;
  for (int i = 0; i < 200 && !(rc = p.poll()); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  if (!rc) rc = p.stop(1000) + 1000;  // did not exit by itself: a distinct failure code
  return {*rc, slurp(log)};
}

}  // namespace

TEST(BadInput, CorruptConfigurationStopsTheStageNamingFileKeyAndValue) {
  const std::string dir = temp_dir();
  struct Case {
    const char* stage;
    const char* toml;
    std::vector<std::string> expect;  // substrings of the error
  };
  const Case cases[] = {
      {"monitor", "rate_hz = -5.0\n", {"rate_hz", "-5"}},
      {"monitor", "source = \"sim\"\n[driver\n", {"monitor-2.toml:2:"}},  // TOML syntax error: file and line
      {"analyse", "staleness_s = \"soon\"\n", {"staleness_s", "soon"}},
      {"analyse", "analyser = \"oracle\"\nno_such_key = 1\n", {"no_such_key"}},
      {"plan", "[controller]\ntimer_period_s = 0.0\n", {"timer_period_s", "0"}},
      {"plan", "[dimensions]\nlevels = 99\n", {"levels", "99"}},
      {"execute", "takeover_window_s = 1e9\n", {"takeover_window_s"}},
      {"execute", "speeds_kmh = [60.0, \"fast\"]\n", {"speeds_kmh"}},
  };
  std::map<std::string, int> per_stage;
  for (const auto& c : cases) {
    const std::string path = dir + "/" + c.stage + "-" + std::to_string(++per_stage[c.stage]) + ".toml";
    write_file(path, c.toml);
    const Exit e = run_stage(dir, c.stage, {"--config", path, "--domain", "0"});
    EXPECT_EQ(e.code, 2) << c.stage << " with " << c.toml << e.output;
    EXPECT_NE(e.output.find(path.substr(path.find_last_of('/') + 1)), std::string::npos)
        << c.stage << ": the error does not name the file: " << e.output;
    for (const auto& s : c.expect)
      EXPECT_NE(e.output.find(s), std::string::npos) << c.stage << ": '" << s << "' not in: " << e.output;
  }
  // A configuration file that does not exist is named as well.
  const Exit missing = run_stage(dir, "plan", {"--config", dir + "/nonexistent.toml"});
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.output.find("nonexistent.toml"), std::string::npos) << missing.output;
}

TEST(BadInput, MissingOrCorruptModelFileStopsTheDnnAnalyser) {
  const std::string dir = temp_dir();
  const std::string deploy = std::string(SAFESCAD_SOURCE_DIR) + "/deploy";
  const std::string regions = deploy + "/models/takeover-v3.regions.json";
  auto config_with_model = [&](const std::string& name, const std::string& model) {
    const std::string p = dir + "/" + name + ".toml";
    write_file(p, "analyser = \"dnn\"\n[dnn]\nmodel = \"" + model + "\"\nregions = \"" + regions + "\"\n");
    return p;
  };
  const Exit missing =
      run_stage(dir, "analyse", {"--config", config_with_model("missing", dir + "/no-such-model.json")});
  EXPECT_EQ(missing.code, 2) << missing.output;
  EXPECT_NE(missing.output.find("no-such-model.json"), std::string::npos) << missing.output;

  const std::string shipped = slurp(deploy + "/models/takeover-v3.model.json");
  ASSERT_GT(shipped.size(), 1000u);
  write_file(dir + "/truncated.json", shipped.substr(0, shipped.size() / 2));
  const Exit truncated =
      run_stage(dir, "analyse", {"--config", config_with_model("truncated", dir + "/truncated.json")});
  EXPECT_EQ(truncated.code, 2) << truncated.output;
  EXPECT_NE(truncated.output.find("truncated.json"), std::string::npos) << truncated.output;

  // Valid JSON, wrong content: a layer's weights replaced by a string.
  auto j = nlohmann::json::parse(shipped);
  j["layers"][0]["weights"] = "not a matrix";
  write_file(dir + "/wrong.json", j.dump());
  const Exit wrong = run_stage(dir, "analyse", {"--config", config_with_model("wrong", dir + "/wrong.json")});
  EXPECT_EQ(wrong.code, 2) << wrong.output;
  EXPECT_NE(wrong.output.find("wrong.json"), std::string::npos) << wrong.output;
  EXPECT_NE(wrong.output.find("layers"), std::string::npos) << wrong.output;
}

TEST(BadInput, BadCommandLineValuesAreRefusedNamingTheOption) {
  const std::string dir = temp_dir();
  struct Case {
    const char* stage;
    std::vector<std::string> args;
    const char* expect;
  };
  const Case cases[] = {
      {"monitor", {"--time-scale", "0"}, "--time-scale"},
      {"analyse", {"--domain", "999"}, "--domain"},
      {"plan", {"--vehicle", "a-vehicle-id-longer-than-16"}, "--vehicle"},
      {"execute", {"--journey", "-1"}, "--journey"},
      {"monitor", {"--rate", "abc"}, "--rate"},
      {"monitor", {"--driver-script", "0:A,5:Q"}, "Q"},
      {"analyse", {"--analyser", "crystal-ball"}, "crystal-ball"},
      {"plan", {"--inject-hang-at", "-3"}, "--inject-hang-at"},
      {"execute", {"--log-level", "loud"}, "--log-level"},
      {"plan", {"--epoch-ns", "-5"}, "--epoch-ns"},
  };
  for (const auto& c : cases) {
    const Exit e = run_stage(dir, c.stage, c.args);
    EXPECT_NE(e.code, 0) << c.stage << " " << c.args[0] << ": " << e.output;
    EXPECT_LT(e.code, 128) << c.stage << " crashed: " << e.output;
    EXPECT_NE(e.output.find(c.expect), std::string::npos) << c.stage << " " << c.args[0] << ": " << e.output;
  }
}

// SAFESCAD_PARENT_PID, which safescad-up and bench-loop give their stages (docs/failsafe.md,
// "The stages end with their launcher"): a value that is not a process id, or a launcher that
// is already gone (4194304 is above Linux's largest pid), stops the start naming it, before
// any DDS traffic. A launcher that is there is accepted: CleanStop.StagesEndWhenTheLauncherIsKilled.
TEST(BadInput, ABadOrGoneLauncherPidStopsTheStartNamingIt) {
  const std::string dir = temp_dir();
  for (const char* bad : {"abc", "12x", "1", "-7"}) {
    const Exit e = run_stage(dir, "execute", {"--journey", "1"}, {std::string("SAFESCAD_PARENT_PID=") + bad});
    EXPECT_EQ(e.code, 2) << bad << ": " << e.output;
    EXPECT_NE(e.output.find("SAFESCAD_PARENT_PID='" + std::string(bad) + "' is not a process id"), std::string::npos)
        << e.output;
  }
  const Exit gone = run_stage(dir, "execute", {"--journey", "1"}, {"SAFESCAD_PARENT_PID=4194304"});
  EXPECT_EQ(gone.code, 2) << gone.output;
  EXPECT_NE(gone.output.find("the launcher (SAFESCAD_PARENT_PID 4194304) is gone"), std::string::npos) << gone.output;
}

TEST(BadInput, MalformedSensorValuesOverDdsAreRejectedAndTheLoopRunsOn) {
  constexpr double scale = 10.0;
  Loop loop(31, scale);
  start_downstream(loop, acoustic_then_both("bad-input-test"));
  loop.observe();
  loop.start("monitor", {"--driver-script", "0:A", "--journey", "25", "--seed", "3"});

  // A second sensor writer in the test process, on the loop's own topic and instance.
  dds::Participant pp(loop.domain());
  dds::Topic<msg::SensorSample> topic(pp);
  dds::Writer<msg::SensorSample> w(pp, topic,
                                   dds::Qos(dds::TopicTraits<msg::SensorSample>::profile, stream_qos_settings(scale)));
  Stamper stamper;
  auto sample = [&] {
    msg::SensorSample s{};
    copy_bounded(s.vehicle_id, "vehicle-1");
    s.stamp = stamper.next(loop.clock().now_ns());
    s.gaze_x_deg = 1.0f;
    s.fixation_ms = 250.0f;
    s.pupil_mm = 3.5f;
    s.eye_closure = 0.1f;
    s.heart_rate_bpm = 70.0f;
    s.rr_ms = 850.0f;
    s.skin_conductance_us = 4.0f;
    s.speed_kmh = 60.0f;
    s.valid_mask = (1u << 13) - 1;
    s.truth_valid = true;  // the oracle keeps following the scripted driver (A)
    s.true_level = safescad_msg_LEVEL_ATTENTIVE;
    return s;
  };
  loop.wait_until_journey(5);
  const float kNaN = std::numeric_limits<float>::quiet_NaN(), kInf = std::numeric_limits<float>::infinity();
  int injected = 0;
  for (int round = 0; round < 5; ++round) {
    msg::SensorSample s = sample();
    s.heart_rate_bpm = kNaN;
    w.write(s).value_or_throw();
    s = sample();
    s.gaze_x_deg = kInf;
    w.write(s).value_or_throw();
    s = sample();
    s.heart_rate_bpm = -60.0f;
    w.write(s).value_or_throw();
    s = sample();
    s.speed_kmh = 900.0f;
    w.write(s).value_or_throw();
    injected += 4;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  // An out-of-range enum never reaches the wire: refused by the topic's pre-write check.
  msg::SensorSample bad_enum = sample();
  bad_enum.true_level = static_cast<safescad_msg_Level>(9);
  const auto refused = w.write(bad_enum);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("true_level out of range"), std::string::npos) << refused.error().message;

  // A controller table whose sequence claims entries it has no buffer for (dds_write would
  // crash on it), and one longer than its IDL bound: both refused before dds_write.
  dds::Topic<msg::ControllerTable> ttab(pp);
  dds::Writer<msg::ControllerTable> wtab(
      pp, ttab, dds::Qos(dds::TopicTraits<msg::ControllerTable>::profile, event_qos_settings()));
  msg::ControllerTable mt{};
  copy_bounded(mt.vehicle_id, "vehicle-1");
  copy_bounded(mt.table_id, "no-buffer");
  mt.version = 99;
  mt.options._length = 16;
  mt.options._maximum = 16;
  mt.options._buffer = nullptr;
  const auto no_buffer = wtab.write(mt);
  ASSERT_FALSE(no_buffer);
  EXPECT_NE(no_buffer.error().message.find("length but no buffer"), std::string::npos) << no_buffer.error().message;
  std::vector<uint16_t> big(5000, 0);
  mt.options._length = mt.options._maximum = static_cast<uint32_t>(big.size());
  mt.options._buffer = big.data();
  const auto too_long = wtab.write(mt);
  ASSERT_FALSE(too_long);
  EXPECT_NE(too_long.error().message.find("longer than its bound"), std::string::npos) << too_long.error().message;

  for (int i = 0; i < 200 && !loop.stage("monitor").poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");
  for (const char* st : {"execute", "plan", "analyse"})
    EXPECT_FALSE(loop.stage(st).poll().has_value()) << st << " died";
  // Downstream first: execute must not see its planner go away (that is a fault of its own).
  loop.stage("execute").stop();
  loop.stage("plan").stop();
  loop.stage("analyse").stop();

  // Each bad field was named in the log (its first bad value; later ones of the same field
  // are only counted, so a 10 Hz stream of bad values cannot flood the log) and counted.
  const std::string an_log = loop.log_of("analyse");
  EXPECT_NE(an_log.find("heart_rate_bpm = nan is outside"), std::string::npos) << an_log;
  EXPECT_NE(an_log.find("gaze_x_deg = inf is outside"), std::string::npos);
  EXPECT_NE(an_log.find("speed_kmh = 900 is outside"), std::string::npos);
  const auto an = read_json(loop.stats_path("analyse"));
  EXPECT_EQ(an["rejected_fields"]["heart_rate_bpm"], 10) << an.dump();
  EXPECT_EQ(an["rejected_fields"]["gaze_x_deg"], 5);
  EXPECT_EQ(an["rejected_fields"]["speed_kmh"], 5);
  EXPECT_EQ(an["topics"]["safescad_SensorSample"]["rejected"], injected);
  // The loop ran on unchanged: the driver stayed attentive, no alert, nothing lost.
  const auto ex = read_json(loop.stats_path("execute"));
  EXPECT_EQ(ex["transition_demands"], 0) << loop.log_of("execute");
  EXPECT_EQ(ex["mrms"], 0);
  EXPECT_EQ(ex["topics"]["safescad_Attentiveness"]["lost"], 0);
  const auto pl = read_json(loop.stats_path("plan"));
  EXPECT_EQ(pl["topics"]["safescad_Attentiveness"]["lost"], 0);
  EXPECT_EQ(pl["active_table"]["id"], "bad-input-test");  // no table arrived from the refused writes
  EXPECT_EQ(pl["topics"]["safescad_ControllerTable"]["received"], 0);
  // Within the journey (after its end the sensor stream stops and the level becomes unknown).
  for (const auto& p : loop.plans())
    if (ns_to_seconds(p.plan.stamp.sim_ns) < 25.0) {
      EXPECT_EQ(p.plan.level, safescad_msg_LEVEL_ATTENTIVE) << "plan seq " << p.plan.stamp.seq;
    }
}

TEST(BadInput, BlockingWritesAreBoundedAndCounted) {
  // A keep-all reliable writer whose only reader stops acknowledging (its process is
  // SIGSTOPped): the history fills, dds_write blocks, and returns TIMEOUT after the
  // profile's max-blocking-time; each such write is counted, none blocks longer.
  constexpr double scale = 1.0;
  Loop loop(32, scale);
  loop.start("execute");
  dds::Participant pp(loop.domain());
  dds::Topic<msg::Plan> topic(pp);
  dds::QosSettings q = event_qos_settings();
  q.keep_all = true;
  q.max_blocking_ns = 50'000'000;
  dds::Writer<msg::Plan> w(pp, topic, dds::Qos(dds::TopicTraits<msg::Plan>::profile, q));
  for (int i = 0; i < 100 && w.matched_readers() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_GT(w.matched_readers(), 0u) << loop.log_of("execute");

  TopicCounters c;
  WriteAccount account("safescad_Plan (test writer)", c);
  Stamper stamper;
  auto plan = [&] {
    msg::Plan p{};
    copy_bounded(p.vehicle_id, "other-vehicle");
    p.stamp = stamper.next(loop.clock().now_ns());
    p.level = safescad_msg_LEVEL_ATTENTIVE;
    copy_bounded(p.table_id, "blocking-test");
    return p;
  };
  ASSERT_TRUE(write_counted(w, plan(), account));
  loop.stage("execute").kill_now(SIGSTOP);
  int64_t longest_ns = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 100000 && c.write_timeouts < 3; ++i) {
    const auto a = std::chrono::steady_clock::now();
    write_counted(w, plan(), account);
    longest_ns = std::max<int64_t>(longest_ns, (std::chrono::steady_clock::now() - a).count());
    if (std::chrono::steady_clock::now() - t0 > std::chrono::seconds(20)) break;
  }
  loop.stage("execute").kill_now(SIGCONT);
  std::printf(
      "blocking writes: %llu sent before the history filled, %llu blocked, %llu timed out, longest write %.1f ms "
      "(max-blocking-time 50 ms)\n",
      static_cast<unsigned long long>(c.sent), static_cast<unsigned long long>(c.blocked_writes),
      static_cast<unsigned long long>(c.write_timeouts), longest_ns / 1e6);
  EXPECT_GE(c.write_timeouts, 3u) << "the history never filled (" << c.sent << " sent)";
  EXPECT_GE(c.blocked_writes, c.write_timeouts);
  EXPECT_EQ(c.send_failures, c.write_timeouts);
  EXPECT_LE(longest_ns, 50'000'000 + 100'000'000) << "a write blocked longer than max-blocking-time + 100 ms";
  // Once the reader acknowledges again, writes go through.
  bool through = false;
  for (int i = 0; i < 50 && !through; ++i) {
    through = write_counted(w, plan(), account);
    if (!through) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(through);
  EXPECT_EQ(loop.stage("execute").stop(), 0);
}

TEST(BadInput, LauncherSummaryCarriesEveryTopicCounter) {
  const std::string dir = temp_dir();
  const std::string summary = dir + "/summary.json";
  const Exit e = [&] {
    const std::string log = dir + "/up.log";
    launcher::ChildProcess p("up",
                             {std::string(SAFESCAD_BIN_DIR) + "/safescad-up", "--journey", "60", "--time-scale", "30",
                              "--analyser", "oracle", "--driver-script", "0:A,20:S", "--summary", summary, "--log-dir",
                              dir + "/logs", "--domain", std::to_string(safescad::testing::private_domain(33))},
                             log);
    std::optional<int> rc;
    for (int i = 0; i < 600 && !(rc = p.poll()); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (!rc) rc = p.stop(1000) + 1000;
    return Exit{*rc, slurp(log)};
  }();
  ASSERT_EQ(e.code, 0) << e.output;
  const auto s = read_json(summary);
  ASSERT_TRUE(s.contains("topics")) << s.dump();
  for (const char* topic :
       {"safescad_SensorSample", "safescad_Attentiveness", "safescad_Plan", "safescad_ActuatorCommand"}) {
    ASSERT_TRUE(s["topics"].contains(topic)) << topic;
    const auto& t = s["topics"][topic];
    for (const char* k : {"sent", "received", "lost", "send_failures", "blocked_writes", "write_timeouts",
                          "deadline_missed", "deadline_episodes", "liveliness_changes", "rejected"})
      EXPECT_TRUE(t.contains(k) && t[k].is_number_unsigned()) << topic << " has no " << k << ": " << t.dump();
    EXPECT_GT(t["sent"].get<uint64_t>(), 0u) << topic;
    EXPECT_EQ(t["write_timeouts"], 0) << topic;  // keep-last writers never time out
    EXPECT_EQ(t["lost"], 0) << topic;
  }
  // The printed table has the columns, and every stage logged its counters at stop.
  EXPECT_NE(e.output.find("blocked"), std::string::npos) << e.output;
  EXPECT_NE(e.output.find("episodes"), std::string::npos) << e.output;
  for (const char* st : {"monitor", "analyse", "plan", "execute"}) {
    std::string logs;
    for (const auto& f : std::filesystem::directory_iterator(dir + "/logs"))
      if (f.path().filename().string().find(st) != std::string::npos && f.path().extension() == ".log")
        logs += slurp(f.path());
    EXPECT_NE(logs.find("deadline misses"), std::string::npos) << st << " did not log its counters: " << logs;
  }
}
