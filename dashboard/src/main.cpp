// safescad-dashboard: a read-only observer of the loop. It creates DDS readers only (no
// writer exists in this process), keeps what it sees per vehicle (Observer) and serves it
// to browsers (Server): the live view at /, the front explorer at /front.
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <chrono>
#include <fstream>
#include <map>
#include <optional>

#include <CLI/CLI.hpp>

#include "safescad/dashboard/front.hpp"
#include "safescad/dashboard/observer.hpp"
#include "safescad/dashboard/report.hpp"
#include "safescad/dashboard/server.hpp"
#include "safescad/stage.hpp"
#include "safescad/topics.hpp"

namespace {
using namespace safescad;
using namespace safescad::dashboard;
enum Tag : intptr_t { kShutdown = 1, kData };

struct Options {
  uint32_t domain = 0;
  double time_scale = 1;
  std::string log_level = "info";
  std::string stats_path;
  std::string front_dir;
  std::string controllers_dir;
  std::vector<std::string> tables;
  std::string report_path;  // at exit: the journey report of what was observed
  bool no_http = false;     // record only (--stats, --report): no HTTP server
  int nice = 10;            // an observer yields the CPU to the loop it watches
  ServerOptions server;
  ObserverOptions observer;
};

std::string default_controllers_dir() {
  for (const std::string& d :
       {std::string(SAFESCAD_SOURCE_DIR) + "/deploy/controllers", std::string("/usr/share/safescad/controllers")})
    if (std::filesystem::exists(d + "/default.json")) return d;
  return {};
}

int run(Options& o, ShutdownSignal& shutdown) {
  // Lower this process's priority before any thread starts, so that Cyclone's receive
  // threads and the HTTP pool inherit it (docs/dashboard.md "Cost to the loop").
  errno = 0;
  if (o.nice > 0 && ::nice(o.nice) == -1 && errno != 0)
    spdlog::warn("--nice {}: {} (running at the normal priority)", o.nice, std::strerror(errno));
  if (!std::getenv("CYCLONEDDS_URI")) setenv("CYCLONEDDS_URI", dds::kLoopbackConfig, 1);  // as safescad-up
  if (!o.report_path.empty()) check_report_path(o.report_path).value_or_throw();
  o.observer.known_tables.push_back(default_table());
  const std::string ctl = o.controllers_dir.empty() ? default_controllers_dir() : o.controllers_dir;
  std::vector<Mark> marks;
  if (!ctl.empty()) {
    marks = shipped_marks(ctl);
    for (const auto& m : marks)
      if (auto t = load_table_file(m.path)) o.observer.known_tables.push_back(*t);
  }
  for (const auto& f : o.tables) {
    auto t = load_table_file(f);
    if (!t) throw StartupError("--table: " + t.error().message);
    o.observer.known_tables.push_back(std::move(*t));
  }
  nlohmann::json front = nullptr;
  if (!o.front_dir.empty()) {
    auto f = load_front(o.front_dir, marks, static_cast<int>(o.domain));
    if (!f) throw StartupError("--front: " + f.error().message);
    front = std::move(*f);
    spdlog::info("front explorer: {} members from {}", front["members"].size(), o.front_dir);
  }

  Observer obs(o.observer);
  dds::Participant pp(o.domain);
  dds::Topic<msg::SensorSample> t_smp(pp);
  dds::Topic<msg::Attentiveness> t_att(pp);
  dds::Topic<msg::Plan> t_plan(pp);
  dds::Topic<msg::ActuatorCommand> t_cmd(pp);
  dds::Topic<msg::ControllerTable> t_tab(pp);
  dds::Topic<msg::RateEstimate> t_est(pp);
  // The same profiles and settings the stages' readers use (deadlines in journey time via
  // the time scale), with deeper histories: this process must not lose samples while an
  // HTTP thread holds the observer.
  dds::QosSettings stream = stream_qos_settings(o.time_scale);
  stream.depth = 1024;
  dds::Reader<msg::SensorSample> r_smp(pp, t_smp, dds::Qos(dds::TopicTraits<msg::SensorSample>::profile, stream));
  dds::Reader<msg::Attentiveness> r_att(pp, t_att, dds::Qos(dds::TopicTraits<msg::Attentiveness>::profile, stream));
  dds::QosSettings event = event_qos_settings();
  event.depth = 1024;
  dds::Reader<msg::Plan> r_plan(pp, t_plan, dds::Qos(dds::TopicTraits<msg::Plan>::profile, event));
  dds::Reader<msg::ActuatorCommand> r_cmd(pp, t_cmd, dds::Qos(dds::TopicTraits<msg::ActuatorCommand>::profile, event));
  dds::Reader<msg::ControllerTable> r_tab(
      pp, t_tab, dds::Qos(dds::TopicTraits<msg::ControllerTable>::profile, event_qos_settings()));
  dds::Reader<msg::RateEstimate> r_est(pp, t_est,
                                       dds::Qos(dds::TopicTraits<msg::RateEstimate>::profile, event_qos_settings()));
  dds::WaitSet ws(pp);
  shutdown.attach(pp, ws, kShutdown);
  for (const dds::Entity* r :
       std::initializer_list<const dds::Entity*>{&r_smp, &r_att, &r_plan, &r_cmd, &r_tab, &r_est})
    ws.attach(*r, kData);

  std::optional<Server> server;
  if (o.no_http) {
    spdlog::info("read-only on DDS domain {}; recording only (--no-http)", o.domain);
  } else {
    server.emplace(obs, o.server, std::move(front));
    server->start();
    const std::string host = o.server.bind.find(':') != std::string::npos ? "[" + o.server.bind + "]" : o.server.bind;
    spdlog::info("read-only on DDS domain {}; open http://{}:{}/ (live) and http://{}:{}/front (front explorer)",
                 o.domain, host, server->port(), host, server->port());
    std::printf("safescad-dashboard: http://%s:%d/\n", host.c_str(), server->port());
    std::fflush(stdout);
  }

  // A failing take is logged (once per topic and minute at most) and the loop goes on:
  // an observer must not stop on what it cannot read.
  std::map<std::string, std::chrono::steady_clock::time_point> last_error;
  auto check = [&](const Result<size_t>& r, const char* topic) {
    if (r) return;
    const auto now = std::chrono::steady_clock::now();
    auto& t = last_error[topic];
    if (now - t > std::chrono::minutes(1)) spdlog::error("{}: {}", topic, r.error().message);
    t = now;
  };
  auto drain = [&] {
    check(r_smp.take_each(
              [&](const msg::SensorSample& s, const dds_sample_info_t& i) { obs.on_sample(s, r_smp.writer_id(i)); }),
          t_smp.name().c_str());
    check(r_att.take_each([&](const msg::Attentiveness& s, const dds_sample_info_t& i) {
      obs.on_attentiveness(s, r_att.writer_id(i));
    }),
          t_att.name().c_str());
    check(
        r_plan.take_each([&](const msg::Plan& s, const dds_sample_info_t& i) { obs.on_plan(s, r_plan.writer_id(i)); }),
        t_plan.name().c_str());
    check(r_cmd.take_each([&](const msg::ActuatorCommand& s, const dds_sample_info_t& i) {
      obs.on_command(s, r_cmd.writer_id(i));
    }),
          t_cmd.name().c_str());
    check(r_tab.take_each(
              [&](const msg::ControllerTable& s, const dds_sample_info_t& i) { obs.on_table(s, r_tab.writer_id(i)); }),
          t_tab.name().c_str());
    check(r_est.take_each(
              [&](const msg::RateEstimate& s, const dds_sample_info_t& i) { obs.on_estimate(s, r_est.writer_id(i)); }),
          t_est.name().c_str());
  };
  auto statuses = [&] {
    obs.on_events(Topic::Sensor, r_smp.take_events());
    obs.on_events(Topic::Attentiveness, r_att.take_events());
    obs.on_events(Topic::Plan, r_plan.take_events());
    obs.on_events(Topic::Command, r_cmd.take_events());
    obs.on_events(Topic::Table, r_tab.take_events());
    obs.on_events(Topic::Estimate, r_est.take_events());
  };
  while (!shutdown.requested()) {
    ws.wait(200'000'000);
    drain();
    statuses();
  }
  ServerStats st;
  if (server) {
    server->stop();
    st = server->stats();
  }
  spdlog::info("stopping: {} event streams opened, {} dropped as too slow, {} events sent", st.streams_opened,
               st.streams_dropped, st.events_sent);
  if (!o.stats_path.empty()) {
    nlohmann::json j = {
        {"stage", "dashboard"},          {"streams_opened", st.streams_opened}, {"streams_dropped", st.streams_dropped},
        {"events_sent", st.events_sent}, {"bytes_sent", st.bytes_sent},         {"state", obs.snapshot()}};
    std::ofstream out(o.stats_path + ".tmp");
    out << j.dump(2) << "\n";
    out.close();
    std::rename((o.stats_path + ".tmp").c_str(), o.stats_path.c_str());
  }
  if (!o.report_path.empty()) {
    const nlohmann::json info = {
        {"domain", o.domain}, {"time_scale", o.time_scale}, {"journey_s", o.observer.journey_s}};
    if (auto w = write_report(o.report_path, journey_report_html(obs.snapshot(), nullptr, info)); !w) {
      spdlog::error("--report: {}", w.error().message);
      return 1;
    }
    spdlog::info("report written to {}", o.report_path);
  }
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  ShutdownSignal shutdown;
  Options o;
  CLI::App app{
      "safescad-dashboard: a read-only observer of the Safe-SCAD loop that serves a live web view of its "
      "topics (any number of vehicles) and, with --front, an explorer of a synthesised Pareto front. It "
      "creates DDS readers only and never writes a topic."};
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 230));
  app.add_option("--time-scale", o.time_scale, "the loop's time scale (its stream deadlines are in journey time)")
      ->check(CLI::Range(0.001, 10000.0));
  app.add_option("--bind", o.server.bind, "address to listen on (default loopback only; 0.0.0.0 for every interface)");
  app.add_option("--port", o.server.port, "TCP port (0: any free port, printed at start)")->check(CLI::Range(0, 65535));
  app.add_option("--update-ms", o.server.update_ms, "how often open pages get the changes, ms")
      ->check(CLI::Range(10, 10000));
  app.add_option("--max-pages", o.server.max_streams, "open live pages at once; more get 503")
      ->check(CLI::Range(1, 1000));
  app.add_option("--front", o.front_dir, "a safescad-synth search --out directory to explore at /front");
  app.add_option("--controllers", o.controllers_dir,
                 "directory with default.json and front-*.json to mark in the explorer (default: the shipped ones)");
  app.add_option("--table", o.tables, "controller table files whose objectives to show when the loop runs them")
      ->check(CLI::ExistingFile);
  app.add_option("--takeover-window", o.observer.takeover_window_s, "execute's take-over window tau, s")
      ->check(CLI::Range(0.1, 3600.0));
  app.add_option("--horizon", o.observer.horizon_s, "journey length T the tables' objectives are for, s")
      ->check(CLI::Range(1.0, 1e9));
  app.add_option("--journey", o.observer.journey_s,
                 "journey length, s: alerts, demands, MRMs and objectives after it are not counted (0: no end)")
      ->check(CLI::Range(0.0, 1e9));
  app.add_option("--log-level", o.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_option("--stats", o.stats_path, "write the server counters and the final state as JSON here at exit");
  app.add_option("--report", o.report_path, "at exit: write a self-contained HTML report of what was observed here");
  app.add_option("--nice", o.nice,
                 "lower this process's CPU priority by N (0: unchanged) so that it never takes CPU from the loop")
      ->check(CLI::Range(0, 19));
  app.add_flag("--no-http", o.no_http, "serve no page: record only (for --stats and --report)");
  CLI11_PARSE(app, argc, argv);
  try {
    init_logging("dashboard", o.log_level);
    return run(o, shutdown);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-dashboard: %s\n", e.what());
    return 2;
  }
}
