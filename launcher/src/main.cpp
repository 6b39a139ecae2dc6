// safescad-up: starts the four stages on this machine (loopback DDS), runs one simulated
// journey and prints and writes the summary. Ctrl-C stops every stage cleanly.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <thread>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/clock.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/dashboard/report.hpp"
#include "safescad/dds.hpp"
#include "safescad/execute/config.hpp"
#include "safescad/launcher/loop.hpp"
#include "safescad/launcher/summary.hpp"

namespace fs = std::filesystem;
using namespace safescad;
using namespace safescad::launcher;

namespace {
volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
  double journey_s = 14400;
  double time_scale = 100;
  std::string controller;
  std::string analyser = "dnn";  // the analyse stage's (analyse.toml's shipped choice)
  uint64_t seed = 1;
  std::string summary_path;
  int domain = 0;
  double rate_hz = 10;
  std::string bin_dir;
  std::string config_dir;
  std::string log_dir;
  std::string driver_script;
  std::string replay;
  std::string source;  // "camera": passed to the monitor with the three below
  std::string video, features_out;
  int device = -1;
  std::string log_level = "info";
  double startup_s = 2.0;
  bool quiet = false;
  bool adapt = false;       // also start safescad-adapt (docs/adaptation.md)
  int dashboard_port = -1;  // >= 0: also start safescad-dashboard on 127.0.0.1:port (docs/dashboard.md)
  std::string report_path;  // a journey report (HTML) from the dashboard's record of the journey
};

std::string self_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

int run(const Options& o) {
  // Validate what the stages would only discover later.
  std::string table_desc = default_table().id + " v" + std::to_string(default_table().version) + " (built-in)";
  if (!o.controller.empty()) {
    auto t = load_table_file(o.controller);
    if (!t) {
      std::fprintf(stderr, "safescad-up: %s\n", t.error().message.c_str());
      return 2;
    }
    table_desc = t->id + " v" + std::to_string(t->version);
  }
  // A report is recorded by safescad-dashboard (an observer, off the loop's processes) and
  // written here at the end: refuse a path it could not be written to before the journey.
  const std::string bin_dir = o.bin_dir.empty() ? self_dir() : o.bin_dir;
  if (!o.report_path.empty()) {
    if (auto ok = dashboard::check_report_path(o.report_path); !ok) {
      std::fprintf(stderr, "safescad-up: --report: %s\n", ok.error().message.c_str());
      return 2;
    }
    if (access((bin_dir + "/safescad-dashboard").c_str(), X_OK) != 0) {
      std::fprintf(stderr, "safescad-up: --report needs safescad-dashboard, which is not in %s (build it)\n",
                   bin_dir.c_str());
      return 2;
    }
  }
  // The dashboard's take-over countdown uses execute's tau: the one execute.toml in
  // --config-dir sets (a bad file is named here, before anything starts), else the default.
  double takeover_window_s = execute::ExecuteConfig{}.takeover_window_s;
  if ((o.dashboard_port >= 0 || !o.report_path.empty()) && !o.config_dir.empty() &&
      fs::exists(o.config_dir + "/execute.toml")) {
    try {
      takeover_window_s = execute::load_execute_config(o.config_dir + "/execute.toml").takeover_window_s;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "safescad-up: --config-dir: %s\n", e.what());
      return 2;
    }
  }
  std::string logs = o.log_dir;
  if (logs.empty()) {
    char tmpl[] = "/tmp/safescad-up-XXXXXX";
    if (!mkdtemp(tmpl)) {
      std::perror("safescad-up: mkdtemp");
      return 1;
    }
    logs = tmpl;
  }
  LoopOptions lo;
  lo.bin_dir = bin_dir;
  lo.dir = logs;
  lo.domain = static_cast<uint32_t>(o.domain);
  lo.time_scale = o.time_scale;
  lo.epoch_ns = wall_now_ns() + seconds_to_ns(o.startup_s);
  lo.log_level = o.log_level;
  lo.config_dir = o.config_dir;
  if (!std::getenv("CYCLONEDDS_URI")) lo.env.push_back(std::string("CYCLONEDDS_URI=") + dds::kLoopbackConfig);
  // The stages end with this launcher, even when it is killed (SIGKILL, a crash): each asks
  // the kernel for SIGTERM when its parent dies. The stages are spawned from this thread.
  lo.env.push_back("SAFESCAD_PARENT_PID=" + std::to_string(getpid()));

  std::vector<std::string> a_exec = {"--journey", exact_arg(o.journey_s)};
  std::vector<std::string> a_plan, a_adapt;
  if (!o.controller.empty()) a_plan = a_adapt = {"--table", o.controller};
  const std::vector<std::string> a_an = {"--analyser", o.analyser};
  std::vector<std::string> a_mon = {"--journey", exact_arg(o.journey_s), "--seed", std::to_string(o.seed),
                                    "--rate",    exact_arg(o.rate_hz)};
  if (!o.driver_script.empty()) a_mon.insert(a_mon.end(), {"--driver-script", o.driver_script});
  if (o.source == "camera") {
    a_mon.insert(a_mon.end(), {"--source", "camera"});
    if (!o.replay.empty()) a_mon.insert(a_mon.end(), {"--replay", o.replay});  // the non-camera fields
  } else if (!o.replay.empty()) {
    a_mon.insert(a_mon.end(), {"--source", "replay", "--replay", o.replay});
  }
  if (!o.video.empty()) a_mon.insert(a_mon.end(), {"--video", o.video});
  if (o.device >= 0) a_mon.insert(a_mon.end(), {"--device", std::to_string(o.device)});
  if (!o.features_out.empty()) a_mon.insert(a_mon.end(), {"--features-out", o.features_out});

  if (!o.quiet)
    std::printf(
        "safescad-up: %g s journey at %gx (about %.0f s), analyser %s, controller %s, domain %d\n"
        "             logs and stats in %s%s\n",
        o.journey_s, o.time_scale, o.journey_s / o.time_scale + o.startup_s, o.analyser.c_str(), table_desc.c_str(),
        o.domain, logs.c_str(), o.adapt ? "\n             with safescad-adapt" : "");
  std::fflush(stdout);

  std::optional<LoopLauncher> loop;
  // Downstream first, so nothing the monitor publishes at journey time 0 is missed; the
  // read-only dashboard before all (and so stopped last: it sees the whole journey).
  try {
    loop.emplace(lo);
    if (o.dashboard_port >= 0 || !o.report_path.empty()) {
      std::vector<std::string> a_dash = {"--journey", exact_arg(o.journey_s), "--takeover-window",
                                         exact_arg(takeover_window_s)};
      if (o.dashboard_port >= 0)
        a_dash.insert(a_dash.end(), {"--port", std::to_string(o.dashboard_port)});
      else
        a_dash.push_back("--no-http");  // recording for the report only
      loop->start_observer("dashboard", a_dash);
      if (!o.quiet && o.dashboard_port >= 0)
        std::printf("             dashboard on http://127.0.0.1:%d/\n", o.dashboard_port);
    }
    loop->start("execute", a_exec);
    loop->start("plan", a_plan);
    if (o.adapt) loop->start("adapt", a_adapt);
    loop->start("analyse", a_an);
    loop->start("monitor", a_mon);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-up: %s\n", e.what());
    return 1;
  }

  const ScaledClock clock(lo.epoch_ns, o.time_scale);
  std::string failure;
  auto last_progress = std::chrono::steady_clock::now();
  const bool tty = isatty(STDOUT_FILENO);
  while (!g_stop) {
    loop->sample_resources();
    if (auto end = loop->check("monitor")) {
      failure = *end;
      break;
    }
    const auto now = std::chrono::steady_clock::now();
    if (!o.quiet && now - last_progress > std::chrono::seconds(tty ? 1 : 15)) {
      last_progress = now;
      const double t = std::max(0.0, clock.now_s());
      std::printf(tty ? "\r  journey %7.0f / %.0f s (%3.0f%%)" : "  journey %.0f / %.0f s (%.0f%%)\n", t, o.journey_s,
                  100.0 * std::min(1.0, t / o.journey_s));
      std::fflush(stdout);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (!o.quiet && tty) std::printf("\n");
  const bool interrupted = g_stop != 0;
  const bool failed = !failure.empty();

  // Upstream first (monitor, analyse, plan, execute), so every stage's counters see all
  // that its upstream sent, and no stage reacts to its upstream's shutdown.
  const auto rcs = loop->stop_all(5000);
  std::map<std::string, StageResources> res;
  for (ChildProcess* k : loop->stages())
    res[k->name()] = StageResources{k->peak_rss_kib(), k->cpu_s(), rcs.at(k->name())};
  std::vector<std::string> unreadable;
  const auto stats = loop->read_stats(&unreadable);
  for (const auto& why : unreadable) std::fprintf(stderr, "safescad-up: %s\n", why.c_str());
  nlohmann::json info = {{"journey_s", o.journey_s}, {"time_scale", o.time_scale}, {"analyser", o.analyser},
                         {"seed", o.seed},           {"domain", o.domain},         {"controller_file", o.controller},
                         {"log_dir", logs},          {"interrupted", interrupted}, {"failed", failed}};
  if (failed) info["failure"] = failure;
  const nlohmann::json summary = compose_summary(stats, res, info);
  if (!o.quiet) std::printf("%s", format_summary(summary).c_str());
  if (!o.summary_path.empty()) {
    std::ofstream out(o.summary_path);
    out << summary.dump(2) << "\n";
    if (!out) {
      std::fprintf(stderr, "safescad-up: cannot write %s\n", o.summary_path.c_str());
      return 1;
    }
    if (!o.quiet) std::printf("summary written to %s\n", o.summary_path.c_str());
  }
  int report_rc = 0;
  if (!o.report_path.empty()) {
    // The dashboard stopped last and wrote its whole record (Observer::snapshot) as its stats.
    const auto t0 = std::chrono::steady_clock::now();
    const auto d = stats.find("dashboard");
    if (d == stats.end() || !d->second.contains("state")) {
      std::fprintf(stderr, "safescad-up: --report: safescad-dashboard left no record (%s); no report written\n%s",
                   loop->stats_path("dashboard").c_str(), loop->failure_logs(15, true).c_str());
      report_rc = 1;
    } else {
      nlohmann::json rinfo = info;
      rinfo["dashboard_exit_code"] = rcs.count("dashboard") ? rcs.at("dashboard") : -1;
      const std::string html = dashboard::journey_report_html(d->second["state"], summary, rinfo);
      if (auto w = dashboard::write_report(o.report_path, html); !w) {
        std::fprintf(stderr, "safescad-up: --report: %s\n", w.error().message.c_str());
        report_rc = 1;
      } else if (!o.quiet) {
        std::printf("report written to %s (%.0f kB in %.0f ms)\n", o.report_path.c_str(),
                    static_cast<double>(html.size()) / 1024.0,
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
    }
  }
  if (failed) {
    std::fprintf(stderr, "safescad-up: %s\n%s", failure.c_str(), loop->failure_logs().c_str());
    return 1;
  }
  return interrupted ? 130 : report_rc;
}
}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "safescad-up: runs the Safe-SCAD MAPE loop (monitor, analyse, plan, execute) as four processes on "
      "loopback DDS for one simulated journey and prints a summary (nuisance, progress, risk, events, "
      "messages per topic, resources per stage)."};
  // A later option wins over an earlier one, so wrappers (scripts/run.sh) can set
  // defaults that the user's own arguments override.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_option("--journey", o.journey_s, "simulated journey length, seconds")->check(CLI::Range(1.0, 1e7));
  app.add_option("--time-scale", o.time_scale, "journey time runs this many times faster than real time")
      ->check(CLI::Range(0.01, 10000.0));
  app.add_option("--controller", o.controller, "controller table file (default: the built-in default table)");
  app.add_option("--analyser", o.analyser,
                 "analyser of the analyse stage: dnn (default), rules or oracle (ground truth, for tests)");
  app.add_option("--seed", o.seed, "seed of the simulated driver");
  app.add_option("--summary", o.summary_path, "write the summary as JSON to this file");
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 230));
  app.add_option("--rate", o.rate_hz, "sensor sample rate, journey-time Hz")->check(CLI::Range(0.1, 10000.0));
  app.add_option("--bin-dir", o.bin_dir, "where the stage executables are (default: next to safescad-up)");
  app.add_option("--config-dir", o.config_dir, "directory with monitor.toml, analyse.toml, plan.toml, execute.toml");
  app.add_option("--log-dir", o.log_dir, "directory for the stages' logs and stats (default: a new one in /tmp)");
  app.add_option("--driver-script", o.driver_script, "force the simulated driver's level, e.g. \"0:A,20:S,60:I\"");
  app.add_option("--replay", o.replay, "replay a recorded CSV drive instead of simulating");
  // Camera options are the monitor's own (docs/monitor.md), passed through unchanged.
  app.add_option("--source", o.source, "monitor source: camera (with --video or --device); default: sim or --replay")
      ->check(CLI::IsMember({"camera"}));
  app.add_option("--video", o.video, "camera: a video file, at its own frame rate");
  app.add_option("--device", o.device, "camera: V4L2 device index (needs --time-scale 1)")->check(CLI::Range(0, 255));
  app.add_option("--features-out", o.features_out, "camera: the monitor writes its derived samples to this CSV file");
  app.add_option("--log-level", o.log_level, "log level of the stages")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_option("--startup", o.startup_s, "real seconds allowed for the stages to discover each other")
      ->check(CLI::Range(0.0, 60.0));
  app.add_flag("--quiet", o.quiet, "print nothing but errors");
  app.add_flag("--adapt", o.adapt,
               "also start safescad-adapt (run-time adaptation, docs/adaptation.md; adapt.toml from --config-dir)");
  app.add_option("--dashboard", o.dashboard_port,
                 "also start safescad-dashboard (read-only live view) on 127.0.0.1:PORT for the journey")
      ->check(CLI::Range(1, 65535));
  app.add_option("--report", o.report_path,
                 "at the journey's end, write a self-contained HTML report (the dashboard's timelines of the "
                 "whole journey) to FILE; safescad-dashboard records it");
  CLI11_PARSE(app, argc, argv);
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    return run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-up: %s\n", e.what());
    return 1;
  }
}
