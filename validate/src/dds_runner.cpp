#include "safescad/validate/dds_runner.hpp"

#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "safescad/clock.hpp"
#include "safescad/dds.hpp"
#include "safescad/launcher/loop.hpp"
#include "safescad/thread_pool.hpp"

#include <toml++/toml.h>

namespace fs = std::filesystem;

namespace safescad::validation {

namespace {
nlohmann::json read_json(const std::string& path, const std::string& stage) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("stage " + stage + " wrote no stats file " + path);
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw std::runtime_error("stats file " + path + " of stage " + stage + " is not JSON: " + e.what());
  }
}

template <class T>
T get_or(const nlohmann::json& j, const char* key, T fallback) {
  return j.is_object() && j.contains(key) && !j[key].is_null() ? j[key].get<T>() : fallback;
}
}  // namespace

void DdsOptions::validate() const {
  if (!(journey_s > 0 && journey_s <= 1e7))
    throw std::invalid_argument("journey length " + std::to_string(journey_s) + " s must be in (0, 1e7]");
  if (!(time_scale >= 0.01 && time_scale <= 10000))
    throw std::invalid_argument("time scale " + std::to_string(time_scale) + " must be in [0.01, 10000]");
  if (!(startup_s >= 0 && startup_s <= 60))
    throw std::invalid_argument("startup " + std::to_string(startup_s) + " s must be in [0, 60]");
  if (rerun_stalled < 0 || rerun_stalled > 10)
    throw std::invalid_argument("reruns of stalled journeys " + std::to_string(rerun_stalled) + " must be in 0..10");
  if (parallel < 1 || parallel > 16)
    throw std::invalid_argument("parallel loops " + std::to_string(parallel) + " must be in 1..16");
  if (first_domain < -1 || first_domain + parallel > 231)
    throw std::invalid_argument("domain " + std::to_string(first_domain) + " .. +" + std::to_string(parallel) +
                                " must stay within 0..230");
  for (const char* st : {"monitor", "analyse", "plan", "execute"}) {
    const std::string p = bin_dir + "/safescad-" + st;
    if (access(p.c_str(), X_OK) != 0)
      throw std::invalid_argument("stage executable " + p + " not found or not executable (use --bin-dir)");
  }
  if (!config_dir.empty() && !fs::is_directory(config_dir))
    throw std::invalid_argument("config directory " + config_dir + " does not exist");
  if (takeover_window_s != 0 && !(takeover_window_s >= 0.1 && takeover_window_s <= 600))
    throw std::invalid_argument("take-over window " + std::to_string(takeover_window_s) +
                                " s must be in [0.1, 600] (the execute stage's range)");
  if (!controller_file.empty() && !fs::exists(controller_file))
    throw std::invalid_argument("controller file " + controller_file + " does not exist");
}

JourneyResult journey_from_stats(uint64_t seed, const nlohmann::json& mon, const nlohmann::json& plan,
                                 const nlohmann::json& exec, int speeds, const nlohmann::json& analyse) {
  if (!mon.contains("journey")) throw std::runtime_error("monitor stats have no 'journey' account");
  const std::string end = get_or<std::string>(mon, "end", "");
  if (end != "journey end")
    throw std::runtime_error("the monitor stopped before the journey end ('" + end + "'): the journey is incomplete");
  const nlohmann::json& j = mon["journey"];
  JourneyResult r;
  r.seed = seed;
  r.sim_seconds = j.at("sim_seconds").get<double>();
  r.nuisance = j.at("nuisance").get<double>();
  r.progress_km = j.at("progress_km").get<double>();
  r.risk = j.at("risk").get<double>();
  r.level_changes = j.at("level_changes").get<uint64_t>();
  const auto& tl = j.at("time_in_level_s");
  r.time_in_level_s = {tl.at("A").get<double>(), tl.at("S").get<double>(), tl.at("I").get<double>()};
  if (mon.contains("sim")) r.samples = get_or<uint64_t>(mon["sim"], "samples", 0);
  if (plan.contains("plans")) {
    r.level_wakes = get_or<uint64_t>(plan["plans"], "level_change", 0);
    r.timer_wakes = get_or<uint64_t>(plan["plans"], "timer", 0);
    r.stale_wakes = get_or<uint64_t>(plan["plans"], "stale", 0);
    r.plans = r.level_wakes + r.timer_wakes + r.stale_wakes;
  }
  r.table_swaps = get_or<uint64_t>(plan, "table_swaps", 0);
  r.mrms = get_or<uint64_t>(exec, "mrms", 0);
  r.alerts_raised = get_or<uint64_t>(exec, "alerts_raised", 0);
  r.transition_demands = get_or<uint64_t>(exec, "transition_demands", 0);
  if (exec.contains("topics"))
    for (const auto& [name, c] : exec["topics"].items())
      if (name.find("ActuatorCommand") != std::string::npos) r.commands = get_or<uint64_t>(c, "sent", 0);
  r.confusion = Confusion(speeds);
  // The analyser's input goes stale once more after the journey's end (the monitor stops):
  // only an episode that began before it is a stall.
  r.host_stalls = r.stale_wakes;
  if (analyse.is_object() && analyse.contains("stale_episode_starts_s"))
    for (const auto& t : analyse["stale_episode_starts_s"])
      if (t.is_number() && t.get<double>() < r.sim_seconds) ++r.host_stalls;
  return r;
}

namespace {
JourneyResult run_one(const DdsOptions& o, const std::string& dir, int domain, uint64_t seed) {
  fs::create_directories(dir);
  std::vector<std::string> env;
  // Loopback only, whatever the caller's environment says: a validation run never talks
  // to another machine's loop.
  env.push_back(std::string("CYCLONEDDS_URI=") + dds::kLoopbackConfig);
  if (o.takeover_window_s > 0) {
    // The configured execute stage with only tau replaced.
    toml::table t;
    const std::string src = o.config_dir.empty() ? std::string() : o.config_dir + "/execute.toml";
    if (!src.empty() && fs::exists(src)) {
      try {
        t = toml::parse_file(src);
      } catch (const toml::parse_error& e) {
        throw std::runtime_error(src + ": " + std::string(e.description()));
      }
    }
    t.insert_or_assign("takeover_window_s", o.takeover_window_s);
    std::ofstream out(dir + "/execute.toml", std::ios::trunc);
    out << t << "\n";
    if (!out) throw std::runtime_error("cannot write " + dir + "/execute.toml");
  }
  launcher::LoopOptions lo;
  lo.bin_dir = o.bin_dir;
  lo.dir = dir;
  lo.domain = static_cast<uint32_t>(domain);
  lo.time_scale = o.time_scale;
  lo.epoch_ns = wall_now_ns() + seconds_to_ns(o.startup_s);
  lo.log_level = "warn";
  lo.config_dir = o.config_dir;
  lo.env = env;
  std::vector<std::string> a_exec = {"--journey", launcher::exact_arg(o.journey_s)};
  if (o.takeover_window_s > 0) a_exec.insert(a_exec.end(), {"--config", dir + "/execute.toml"});
  std::vector<std::string> a_plan;
  if (!o.controller_file.empty()) a_plan = {"--table", o.controller_file};

  // Downstream first, so nothing the monitor publishes at journey time 0 is missed.
  launcher::LoopLauncher loop(lo);
  loop.start("execute", a_exec);
  loop.start("plan", a_plan);
  loop.start("analyse", {"--analyser", o.analyser});
  loop.start("monitor", {"--journey", launcher::exact_arg(o.journey_s), "--seed", std::to_string(seed)});
  // The monitor ends the journey by itself; a stage that dies first fails the journey.
  // Generous real-time limit: the journey plus startup, three times over, plus 30 s.
  const auto limit = std::chrono::steady_clock::now() +
                     std::chrono::duration<double>(3 * (o.journey_s / o.time_scale + o.startup_s) + 30);
  std::string failure;
  while (true) {
    if (auto end = loop.check("monitor")) {
      failure = *end;
      break;
    }
    if (std::chrono::steady_clock::now() > limit) {
      failure = "journey (seed " + std::to_string(seed) + ") did not end within the real-time limit";
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // Upstream first, so every stage's counters see what its upstream sent.
  loop.stop_all(5000);
  if (!failure.empty())
    throw std::runtime_error("DDS journey seed " + std::to_string(seed) + " on domain " + std::to_string(domain) +
                             ": " + failure + "\n" + loop.failure_logs(10, true));
  return journey_from_stats(
      seed, read_json(dir + "/monitor.stats.json", "monitor"), read_json(dir + "/plan.stats.json", "plan"),
      read_json(dir + "/execute.stats.json", "execute"), o.speeds, read_json(dir + "/analyse.stats.json", "analyse"));
}
}  // namespace

std::vector<JourneyResult> run_dds_journeys(const DdsOptions& o, int journeys, uint64_t first_seed,
                                            const std::function<void(int, int)>& progress) {
  if (journeys < 1) throw std::invalid_argument("journeys must be >= 1");
  o.validate();
  std::string work = o.work_dir;
  const bool own_dir = work.empty();
  if (own_dir) {
    char tmpl[] = "/tmp/safescad-validate-XXXXXX";
    if (!mkdtemp(tmpl)) throw std::runtime_error("cannot create a work directory in /tmp");
    work = tmpl;
  }
  fs::create_directories(work);
  // Private domains: distinct across concurrently running validations (pid) and across
  // the loops of this one (one domain per worker, reused for its successive journeys).
  const int base = o.first_domain >= 0 ? o.first_domain : 1 + static_cast<int>(getpid() * 13 % 190);
  std::vector<JourneyResult> out(static_cast<size_t>(journeys));
  const int workers = std::min(o.parallel, journeys);
  std::atomic<int> done{0};
  std::mutex mu;
  // One worker per concurrent loop; worker w always uses domain base + w. An exception
  // leaves the work directory for the logs.
  ThreadPool(workers).run(journeys, [&](int w, int i) {
    const uint64_t seed = first_seed + static_cast<uint64_t>(i);
    const std::string dir = work + "/journey-" + std::to_string(seed);
    JourneyResult r = run_one(o, dir, base + w, seed);
    while (r.host_stalls > 0 && r.runs <= o.rerun_stalled) {
      const int runs = r.runs + 1;
      r = run_one(o, dir + "-run" + std::to_string(runs), base + w, seed);
      r.runs = runs;
    }
    out[static_cast<size_t>(i)] = r;
    const int d = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lk(mu);
      progress(d, journeys);
    }
  });
  if (own_dir && !o.keep_logs) fs::remove_all(work);
  return out;
}

}  // namespace safescad::validation
