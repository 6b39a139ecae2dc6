#include "safescad/stage.hpp"

#include <malloc.h>
#include <signal.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cerrno>
#include <cstring>
#include <fstream>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "safescad/result.hpp"

namespace safescad {

void add_common_options(CLI::App& app, CommonOptions& o) {
  app.add_option("-c,--config", o.config_path, "TOML configuration file (default: built-in defaults)");
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 230));
  app.add_option("--vehicle", o.vehicle, "vehicle id (the key of every sample, at most 16 characters)");
  app.add_option("--time-scale", o.time_scale, "journey time runs this many times faster than real time")
      ->check(CLI::Range(0.001, 10000.0));
  app.add_option("--epoch-ns", o.epoch_ns, "wall-clock ns (CLOCK_REALTIME) of journey time 0; default: now");
  app.add_option("--log-level", o.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_option("--stats", o.stats_path, "write counters as JSON to this file at exit");
  app.add_option("--dispatch", o.dispatch,
                 "listener: handle arriving samples on the middleware's receive thread (default); waitset: wake the "
                 "stage's own thread for them")
      ->check(CLI::IsMember({"listener", "waitset"}));
}

void validate_common_options(const CommonOptions& o) {
  if (o.vehicle.empty() || o.vehicle.size() > 16)
    throw StartupError("--vehicle must be 1..16 characters, got '" + o.vehicle + "'");
  if (o.epoch_ns < 0) throw StartupError("--epoch-ns must be >= 0");
}

ScaledClock make_clock(const CommonOptions& o) {
  return ScaledClock(o.epoch_ns > 0 ? o.epoch_ns : wall_now_ns(), o.time_scale);
}

void init_logging(const std::string& stage, const std::string& level) {
  auto logger = spdlog::stderr_color_mt(stage);
  logger->set_pattern("%H:%M:%S.%e %n %^%l%$: %v");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);
}

ShutdownSignal::ShutdownSignal() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  waiter_ = std::thread([this, set] {
    int sig = 0;
    while (sigwait(&set, &sig) == 0) {
      if (exiting_) return;  // the destructor's own wake-up
      request();
    }
  });
}

ShutdownSignal::~ShutdownSignal() {
  guard_ptr_ = nullptr;
  exiting_ = true;
  pthread_kill(waiter_.native_handle(), SIGTERM);  // blocked everywhere, so only sigwait sees it
  waiter_.join();
}

void ShutdownSignal::attach(const dds::Participant& pp, dds::WaitSet& ws, intptr_t tag) {
  guard_ = std::make_unique<dds::GuardCondition>(pp);
  ws.attach(*guard_, tag);
  guard_ptr_ = guard_.get();
  if (flag_) guard_->trigger();
}

void ShutdownSignal::request() noexcept {
  flag_ = true;
  if (auto* g = guard_ptr_.load()) g->trigger();
}

void tune_allocator() {
  // A deployment may tune glibc's malloc itself (GLIBC_TUNABLES); then its word stands.
  if (const char* t = std::getenv("GLIBC_TUNABLES"); t && std::strstr(t, "glibc.malloc.")) return;
  // Blocks of 64 KiB and more (such as Cyclone's receive buffers, about 512 KiB each in the
  // planner) are mapped and unmapped on their own, and the threshold stays fixed: by
  // default glibc raises it to the largest block freed so far, and such buffers then come
  // from the heaps, where freed ones stay resident between smaller live blocks.
  mallopt(M_MMAP_THRESHOLD, 64 * 1024);
  // Two arenas instead of one per thread (eight per core): Cyclone's receive, event and
  // delivery threads and the stage's own would each keep a heap of their own.
  mallopt(M_ARENA_MAX, 2);
}

namespace {
std::atomic<const HeapTrimmer*> g_trimmer{nullptr};  // run_stage's, for the stats file
}  // namespace

HeapTrimmer::HeapTrimmer(std::chrono::milliseconds every) {
  if (every.count() <= 0) return;
  thread_ = std::thread([this, every] {
    std::unique_lock lock(mu_);
    while (!cv_.wait_for(lock, every, [this] { return stop_; })) {
      const auto t0 = std::chrono::steady_clock::now();
      malloc_trim(0);
      const auto us =
          std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0).count();
      ++trims_;
      max_us_ = std::max<int64_t>(max_us_, us);
    }
  });
}

HeapTrimmer::~HeapTrimmer() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

namespace {
// A launcher that wants its stages to end with it (safescad-up, bench-loop) names itself in
// SAFESCAD_PARENT_PID. The kernel then sends SIGTERM, the clean stop, when the parent dies,
// even by SIGKILL (strictly: when the thread that spawned this process ends). Called after
// ShutdownSignal, which takes SIGTERM; refused when the parent is already gone.
void follow_parent() {
  const char* v = std::getenv("SAFESCAD_PARENT_PID");
  if (!v || !*v) return;
  char* end = nullptr;
  errno = 0;
  const long pid = std::strtol(v, &end, 10);
  if (errno || *end || pid <= 1) throw StartupError("SAFESCAD_PARENT_PID='" + std::string(v) + "' is not a process id");
  if (prctl(PR_SET_PDEATHSIG, SIGTERM) != 0)
    throw StartupError(std::string("prctl(PR_SET_PDEATHSIG): ") + std::strerror(errno));
  // The parent may have died before prctl: then this process was handed to init (or a
  // subreaper) and the launcher named in the variable is no more.
  if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)
    throw StartupError("the launcher (SAFESCAD_PARENT_PID " + std::to_string(pid) + ") is gone");
}
}  // namespace

int run_stage(const std::string& stage, const std::string& description, int argc, char** argv,
              const std::function<void(CLI::App&)>& add_options, const NodeFn& node) {
  tune_allocator();         // before any thread or allocation that lasts
  ShutdownSignal shutdown;  // first: every later thread inherits the blocked signals
  HeapTrimmer trimmer(std::chrono::seconds(60));
  g_trimmer = &trimmer;
  struct Forget {
    ~Forget() { g_trimmer = nullptr; }
  } forget;
  CLI::App app{description};
  CommonOptions common;
  add_common_options(app, common);
  if (add_options) add_options(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    validate_common_options(common);
    init_logging(stage, common.log_level);
    follow_parent();
    return node(common, shutdown);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-%s: %s\n", stage.c_str(), e.what());
    return 2;
  }
}

void write_stats_file(const std::string& path, const std::string& stage, const StageCounters& counters,
                      const nlohmann::json& extra) {
  if (path.empty()) return;
  nlohmann::json j = extra.is_object() ? extra : nlohmann::json::object();
  j["stage"] = stage;
  j["topics"] = nlohmann::json::object();
  for (const auto& [name, c] : counters) j["topics"][name] = c;
  if (const HeapTrimmer* t = g_trimmer.load()) j["heap_trim"] = {{"trims", t->trims()}, {"longest_us", t->max_us()}};
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << j.dump(2) << "\n";
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) spdlog::error("cannot write stats file {}", path);
}

}  // namespace safescad
