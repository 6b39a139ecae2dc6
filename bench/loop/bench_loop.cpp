// safescad-bench-loop: measures the end-to-end latency from a sensor sample's wall
// timestamp to the actuator command it caused, across the three DDS hops (monitor ->
// analyse -> plan -> execute) and the observer's receipt, in real time (time scale 1).
// The simulated driver toggles A/S so that every toggle causes one plan and one command.
// Prints median/p99/max per sensor rate beside ddsperf's ping/pong round trip measured
// in the same run (and the ratio of the two medians: the loop is four hops, about two round
// trips), reliable-topic loss, and CPU / peak RSS per stage. Where the time goes: per level
// change, the segment between each stage's publication and the next one's, from the wall
// stamps the messages carry (monitor -> analyse's Attentiveness -> plan's Plan -> execute's
// ActuatorCommand -> this observer's receipt). Each segment is one DDS hop, the wake-up of
// the receiving stage and its work; the last is a hop and a wake-up only (no work).
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/clock.hpp"
#include "safescad/dds.hpp"
#include "safescad/launcher/loop.hpp"
#include "safescad/topics.hpp"

using namespace safescad;
using launcher::ChildProcess;

namespace {

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

struct Floor {
  double median_us = 0, p99_us = 0;
  bool ok = false;
};

// ddsperf ping/pong on the same domain: prints "... 50% Xus 90% Yus 99% Zus ..." each second.
Floor ddsperf_floor(uint32_t domain, const std::string& dir, double seconds) {
  Floor f;
  const std::string ddsperf = "/usr/bin/ddsperf";
  if (access(ddsperf.c_str(), X_OK) != 0) return f;
  const std::string d = std::to_string(static_cast<int>(seconds) + 1);
  ChildProcess pong("pong", {ddsperf, "-i", std::to_string(domain), "-D", d, "pong"}, dir + "/pong.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ChildProcess ping(
      "ping", {ddsperf, "-i", std::to_string(domain), "-D", std::to_string(static_cast<int>(seconds)), "ping", "100Hz"},
      dir + "/ping.log");
  while (!ping.poll()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  pong.stop(2000);
  std::ifstream in(dir + "/ping.log");
  const std::regex re(R"(50% ([0-9.]+)us .* 99% ([0-9.]+)us)");
  std::vector<double> med, p99;
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, re)) {
      med.push_back(std::stod(m[1]));
      p99.push_back(std::stod(m[2]));
    }
  }
  if (med.size() > 1) {  // the first second includes discovery
    med.erase(med.begin());
    p99.erase(p99.begin());
  }
  if (!med.empty()) {
    f.median_us = pct(med, 0.5);
    f.p99_us = pct(p99, 0.5);
    f.ok = true;
  }
  return f;
}

struct RunResult {
  double rate = 0;
  std::vector<double> e2e_us;      // sample wall stamp -> observer receipt of the command
  std::vector<double> publish_us;  // sample wall stamp -> execute's publication of the command
  std::vector<double> plan_us;     // sample wall stamp -> planner's publication of the plan
  // per level change: the four segments monitor -> analyse -> plan -> execute -> observer
  std::array<std::vector<double>, 4> segment_us;
  // per level change: the five wall stamps (ns) the segments come from, for --events-out
  std::vector<std::array<int64_t, 5>> stamps;
  uint64_t reliable_lost = 0, sensor_lost = 0, sensor_sent = 0, plans_seen = 0;
  std::map<std::string, std::pair<long, double>> resources;  // stage -> (peak RSS KiB, CPU s)
  // stage -> (steps on the receive thread as samples arrived, steps on the stage's thread)
  std::map<std::string, std::pair<uint64_t, uint64_t>> steps;
  double duration_s = 0;
};

RunResult run_once(const std::string& bin, uint32_t domain, double rate, double duration, double toggle_s,
                   const std::string& dir, bool listener_observer, const std::string& dispatch, bool segments) {
  RunResult r;
  r.rate = rate;
  r.duration_s = duration;
  std::string script = "0:A";
  bool semi = true;
  for (double t = 1.0; t < duration - 0.5; t += toggle_s, semi = !semi) {
    char b[48];
    std::snprintf(b, sizeof b, ",%.3f:%s", t, semi ? "S" : "A");
    script += b;
  }
  launcher::LoopOptions lo;
  lo.bin_dir = bin;
  lo.dir = dir;
  lo.domain = domain;
  lo.time_scale = 1;
  lo.epoch_ns = wall_now_ns() + 2'000'000'000;
  lo.log_level = "warn";
  lo.env.push_back("SAFESCAD_PARENT_PID=" + std::to_string(getpid()));  // the stages end with the bench, even killed
  launcher::LoopLauncher loop(lo);
  loop.start("execute", {"--dispatch", dispatch});
  loop.start("plan", {"--dispatch", dispatch});
  loop.start("analyse", {"--analyser", "oracle", "--dispatch", dispatch});

  dds::Participant pp(domain);
  dds::Topic<msg::Attentiveness> t_att(pp);
  dds::Topic<msg::Plan> t_plan(pp);
  dds::Topic<msg::ActuatorCommand> t_cmd(pp);
  const dds::Qos rel(dds::QosProfile::Reliable, event_qos_settings());
  // The segments need the Attentiveness and the plans too: two more readers, each woken
  // on the critical path (--no-segments measures the loop without them).
  std::optional<dds::Reader<msg::Attentiveness>> r_att;
  std::optional<dds::Reader<msg::Plan>> r_plan;
  if (segments) {
    r_att.emplace(pp, t_att, rel);
    r_plan.emplace(pp, t_plan, rel);
  }
  dds::Reader<msg::ActuatorCommand> r_cmd(pp, t_cmd, rel);
  // The observer stands in for the effectors. With listeners it takes each sample on the
  // receive thread as it arrives (as ddsperf's pong answers); otherwise on this thread's
  // waitset, reading the readers' statuses too (a status left set keeps a waitset triggered:
  // the observer would spin on a core and slow the loop it measures).
  std::mutex obs_mu;
  std::map<uint64_t, bool> level_change;            // plan seq -> woken by a level change
  std::map<uint64_t, int64_t> att_wall, plan_wall;  // Attentiveness / plan seq -> its publication
  std::map<uint64_t, uint64_t> plan_cause;          // level-change plan seq -> its Attentiveness seq
  std::vector<msg::ActuatorCommand> cmds;
  std::vector<int64_t> receipt;
  auto take_att = [&] {
    std::lock_guard lock(obs_mu);
    if (r_att)
      (void)r_att->take_each(
          [&](const msg::Attentiveness& a, const dds_sample_info_t&) { att_wall[a.stamp.seq] = a.stamp.wall_ns; });
  };
  auto take_plans = [&] {
    std::lock_guard lock(obs_mu);
    if (r_plan)
      (void)r_plan->take_each([&](const msg::Plan& p, const dds_sample_info_t&) {
        level_change[p.stamp.seq] = p.wake == safescad_msg_WAKE_LEVEL_CHANGE;
        plan_wall[p.stamp.seq] = p.stamp.wall_ns;
        if (p.wake == safescad_msg_WAKE_LEVEL_CHANGE && p.cause_seq != 0) plan_cause[p.stamp.seq] = p.cause_seq;
        if (p.wake == safescad_msg_WAKE_LEVEL_CHANGE && p.cause_seq != 0)
          r.plan_us.push_back(static_cast<double>(p.stamp.wall_ns - p.stamp.origin_wall_ns) / 1e3);
        ++r.plans_seen;
      });
  };
  auto take_cmds = [&] {
    const int64_t now = wall_now_ns();
    std::lock_guard lock(obs_mu);
    (void)r_cmd.take_each([&](const msg::ActuatorCommand& c, const dds_sample_info_t&) {
      cmds.push_back(c);
      receipt.push_back(now);
    });
  };
  dds::WaitSet ws(pp);
  std::optional<dds::DataListener> l_att, l_plan, l_cmd;
  if (listener_observer) {
    if (segments) {
      l_att.emplace(*r_att, take_att);
      l_plan.emplace(*r_plan, take_plans);
    }
    l_cmd.emplace(r_cmd, take_cmds);
  } else {
    if (segments) {
      ws.attach(*r_att, 3);
      ws.attach(*r_plan, 1);
    }
    ws.attach(r_cmd, 2);
  }
  ChildProcess& mon = loop.start(
      "monitor", {"--rate", std::to_string(rate), "--journey", std::to_string(duration), "--driver-script", script});

  auto last_sample = std::chrono::steady_clock::now();
  while (!mon.poll()) {
    if (listener_observer) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    } else {
      ws.wait(20'000'000);
      // (Attentiveness first: a plan's cause is taken before the plan in the same wake-up)
      take_att();
      take_plans();
      take_cmds();
      if (segments) {
        (void)r_att->take_events();
        (void)r_plan->take_events();
      }
      (void)r_cmd.take_events();
    }
    if (std::chrono::steady_clock::now() - last_sample > std::chrono::milliseconds(500)) {
      loop.sample_resources();
      last_sample = std::chrono::steady_clock::now();
    }
  }
  l_att.reset();
  l_plan.reset();
  l_cmd.reset();
  take_att();
  take_plans();
  take_cmds();
  loop.sample_resources();
  for (ChildProcess* k : loop.stages()) r.resources[k->name()] = {k->peak_rss_kib(), k->cpu_s()};
  loop.stop_all(3000);
  for (size_t i = 0; i < cmds.size(); ++i) {
    const auto& c = cmds[i];
    // Commands that a level change caused: their plan says so; without the plans, they are
    // the ones with an origin (a timer's plan has none).
    auto it = level_change.find(c.plan_seq);
    if (c.plan_seq == 0 || c.stamp.origin_wall_ns == 0 || (segments && (it == level_change.end() || !it->second)))
      continue;
    r.e2e_us.push_back(static_cast<double>(receipt[i] - c.stamp.origin_wall_ns) / 1e3);
    r.publish_us.push_back(static_cast<double>(c.stamp.wall_ns - c.stamp.origin_wall_ns) / 1e3);
    const auto cause = plan_cause.find(c.plan_seq);
    const auto pw = plan_wall.find(c.plan_seq);
    if (cause == plan_cause.end() || pw == plan_wall.end()) continue;
    const auto aw = att_wall.find(cause->second);
    if (aw == att_wall.end()) continue;
    const int64_t t[5] = {c.stamp.origin_wall_ns, aw->second, pw->second, c.stamp.wall_ns, receipt[i]};
    for (size_t k = 0; k < 4; ++k) r.segment_us[k].push_back(static_cast<double>(t[k + 1] - t[k]) / 1e3);
    r.stamps.push_back({t[0], t[1], t[2], t[3], t[4]});
  }
  auto read = [&](const std::string& stage) {
    std::ifstream in(dir + "/" + stage + ".stats.json");
    return in ? nlohmann::json::parse(in) : nlohmann::json::object();
  };
  const auto an = read("analyse"), pl = read("plan"), ex = read("execute"), mo = read("monitor");
  auto lost = [](const nlohmann::json& j, const char* topic) {
    return j.contains("topics") && j["topics"].contains(topic) ? j["topics"][topic].value("lost", uint64_t{0}) : 0;
  };
  for (const auto& [stage, j] : {std::pair{"analyse", an}, {"plan", pl}, {"execute", ex}})
    if (j.contains("steps"))
      r.steps[stage] = {j["steps"].value("on_arrival", 0ull), j["steps"].value("on_thread", 0ull)};
  r.sensor_lost = lost(an, "safescad_SensorSample");
  r.sensor_sent = mo.contains("topics") ? mo["topics"]["safescad_SensorSample"].value("sent", uint64_t{0}) : 0;
  r.reliable_lost = lost(pl, "safescad_Attentiveness") + lost(ex, "safescad_Attentiveness") +
                    lost(ex, "safescad_Plan") + lost(mo, "safescad_ActuatorCommand");
  return r;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"safescad-bench-loop: end-to-end latency, loss, CPU and memory of the four-process loop"};
  std::vector<double> rates{100, 1000};
  double duration = 30, toggle = 0.1, floor_s = 5;
  uint32_t domain = 0;
  std::string bin, json_out, events_out, observer = "listener", dispatch = "listener";
  int runs = 1;
  bool segments = true;
  app.add_option("--rates", rates, "sensor rates to measure, Hz")->delimiter(',');
  app.add_option("--duration", duration, "real seconds per rate")->check(CLI::Range(3.0, 3600.0));
  app.add_option("--toggle", toggle, "seconds between forced A/S level changes")->check(CLI::Range(0.01, 10.0));
  app.add_option("--floor", floor_s, "seconds of ddsperf ping/pong per rate")->check(CLI::Range(2.0, 60.0));
  app.add_option("--domain", domain, "DDS domain id (default: derived from the pid)")->check(CLI::Range(0, 230));
  app.add_option("--bin-dir", bin, "directory of the stage executables (default: next to this one)");
  app.add_option("--json", json_out, "also write the results as JSON");
  app.add_option("--events-out", events_out,
                 "write every level change's wall stamps (ns, CLOCK_REALTIME) as CSV: sample, Attentiveness, plan, "
                 "command, observer receipt (to line up with a scheduler trace: docs/performance.md)");
  app.add_option("--runs", runs, "runs of every rate, back to back (each with its own ddsperf floor)")
      ->check(CLI::Range(1, 100));
  app.add_option("--observer", observer,
                 "how the observer takes its samples: listener (on the receive thread, as ddsperf does) or waitset")
      ->check(CLI::IsMember({"listener", "waitset"}));
  app.add_flag("!--no-segments", segments,
               "do not read the Attentiveness and plans (no segments; two fewer readers on the critical path)");
  app.add_option("--dispatch", dispatch, "the stages' --dispatch: listener or waitset")
      ->check(CLI::IsMember({"listener", "waitset"}));
  CLI11_PARSE(app, argc, argv);
  if (bin.empty()) bin = std::filesystem::read_symlink("/proc/self/exe").parent_path().string();
  if (domain == 0) domain = static_cast<uint32_t>(100 + getpid() % 100);
  if (!getenv("CYCLONEDDS_URI")) setenv("CYCLONEDDS_URI", dds::kLoopbackConfig, 1);
  char tmpl[] = "/tmp/safescad-bench-XXXXXX";
  const std::string dir = mkdtemp(tmpl);

  nlohmann::json out = nlohmann::json::array();
  std::ofstream events;
  if (!events_out.empty()) {
    events.open(events_out);
    if (!events) {
      std::fprintf(stderr, "safescad-bench-loop: --events-out '%s': cannot write: %s\n", events_out.c_str(),
                   std::strerror(errno));
      return 2;
    }
    events << "run,rate_hz,sample_wall_ns,attentiveness_wall_ns,plan_wall_ns,command_wall_ns,receipt_wall_ns\n";
  }
  std::printf("%-8s %7s %10s %10s %10s %13s %13s %14s %9s %10s\n", "rate_Hz", "n", "median_us", "p99_us", "max_us",
              "plan_med/p99", "cmd_med/p99", "ddsperf_rtt_us", "rel_lost", "sens_lost");
  std::map<double, std::vector<double>> p99s, ratios;
  for (int run = 0; run < runs; ++run)
    for (double rate : rates) {
      const Floor f = ddsperf_floor(domain, dir, floor_s);
      const RunResult r =
          run_once(bin, domain, rate, duration, toggle, dir, observer == "listener", dispatch, segments);
      char floor_txt[64];
      std::snprintf(floor_txt, sizeof floor_txt, f.ok ? "%.0f/%.0f" : "n/a", f.median_us, f.p99_us);
      const double mx = r.e2e_us.empty() ? 0 : *std::max_element(r.e2e_us.begin(), r.e2e_us.end());
      char plan_txt[48], cmd_txt[48];
      std::snprintf(plan_txt, sizeof plan_txt, "%.0f/%.0f", pct(r.plan_us, 0.5), pct(r.plan_us, 0.99));
      std::snprintf(cmd_txt, sizeof cmd_txt, "%.0f/%.0f", pct(r.publish_us, 0.5), pct(r.publish_us, 0.99));
      std::printf("%-8.0f %7zu %10.1f %10.1f %10.1f %13s %13s %14s %9llu %5llu/%llu\n", rate, r.e2e_us.size(),
                  pct(r.e2e_us, 0.5), pct(r.e2e_us, 0.99), mx, plan_txt, cmd_txt, floor_txt,
                  static_cast<unsigned long long>(r.reliable_lost), static_cast<unsigned long long>(r.sensor_lost),
                  static_cast<unsigned long long>(r.sensor_sent));
      static const char* kSegments[4] = {"monitor->analyse", "analyse->plan", "plan->execute", "execute->observer"};
      nlohmann::json seg = nlohmann::json::object();
      std::printf("         segments (median/p99 us, %zu level changes):", r.segment_us[0].size());
      for (size_t k = 0; k < 4; ++k) {
        std::printf(" %s %.0f/%.0f", kSegments[k], pct(r.segment_us[k], 0.5), pct(r.segment_us[k], 0.99));
        seg[kSegments[k]] = {{"median_us", pct(r.segment_us[k], 0.5)}, {"p99_us", pct(r.segment_us[k], 0.99)}};
      }
      const double ratio = f.ok && f.median_us > 0 ? pct(r.e2e_us, 0.5) / f.median_us : 0;
      if (f.ok) std::printf("\n         median / ddsperf median round trip: %.2f (goal <= 2.5)", ratio);
      std::printf("\n");
      nlohmann::json res = nlohmann::json::object();
      for (const auto& [stage, rc] : r.resources) {
        std::printf("         %-8s peak RSS %6.1f MiB  CPU %5.1f%% of one core\n", stage.c_str(),
                    static_cast<double>(rc.first) / 1024.0, 100.0 * rc.second / r.duration_s);
        res[stage] = {{"peak_rss_mib", static_cast<double>(rc.first) / 1024.0},
                      {"cpu_percent", 100.0 * rc.second / r.duration_s}};
      }
      nlohmann::json steps = nlohmann::json::object();
      for (const auto& [stage, st] : r.steps) {
        std::printf("         %-8s steps: %llu on arrival (receive thread), %llu on its own thread\n", stage.c_str(),
                    static_cast<unsigned long long>(st.first), static_cast<unsigned long long>(st.second));
        steps[stage] = {{"on_arrival", st.first}, {"on_thread", st.second}};
      }
      if (events)
        for (const auto& t : r.stamps)
          events << run + 1 << ',' << rate << ',' << t[0] << ',' << t[1] << ',' << t[2] << ',' << t[3] << ',' << t[4]
                 << '\n';
      p99s[rate].push_back(pct(r.e2e_us, 0.99));
      ratios[rate].push_back(ratio);
      std::fflush(stdout);
      out.push_back({{"rate_hz", rate},
                     {"run", run + 1},
                     {"observer", observer},
                     {"dispatch", dispatch},
                     {"segments_read", segments},
                     {"samples", r.e2e_us.size()},
                     {"e2e_median_us", pct(r.e2e_us, 0.5)},
                     {"e2e_p99_us", pct(r.e2e_us, 0.99)},
                     {"e2e_max_us", mx},
                     {"plan_publish_median_us", pct(r.plan_us, 0.5)},
                     {"plan_publish_p99_us", pct(r.plan_us, 0.99)},
                     {"command_publish_median_us", pct(r.publish_us, 0.5)},
                     {"command_publish_p99_us", pct(r.publish_us, 0.99)},
                     {"ddsperf_rtt_median_us", f.median_us},
                     {"ddsperf_rtt_p99_us", f.p99_us},
                     {"median_over_floor", ratio},
                     {"segments", seg},
                     {"reliable_lost", r.reliable_lost},
                     {"sensor_lost", r.sensor_lost},
                     {"sensor_sent", r.sensor_sent},
                     {"stages", res},
                     {"steps", steps}});
    }
  if (runs > 1)
    for (const auto& [rate, v] : p99s) {
      std::printf("%.0f Hz over %d runs: p99", rate, runs);
      for (double x : v) std::printf(" %.0f", x);
      std::printf(" us (%ld of %d at most 1 ms); median / floor",
                  std::count_if(v.begin(), v.end(), [](double x) { return x <= 1000; }), runs);
      for (double x : ratios[rate]) std::printf(" %.1f", x);
      std::printf("\n");
    }
  if (!json_out.empty()) std::ofstream(json_out) << out.dump(2) << "\n";
  std::printf("logs in %s\n", dir.c_str());
  return 0;
}
