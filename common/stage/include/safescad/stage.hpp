// What every stage executable shares: the common command-line options, logging, the
// journey clock, orderly shutdown on SIGINT/SIGTERM and the stats file written at exit.
#pragma once
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/clock.hpp"
#include "safescad/dds.hpp"
#include "safescad/stats.hpp"

namespace safescad {

struct CommonOptions {
  std::string config_path;  // TOML configuration file; empty: built-in defaults
  uint32_t domain = 0;      // DDS domain id
  std::string vehicle = "vehicle-1";
  double time_scale = 1.0;  // journey time runs this many times faster than real time
  int64_t epoch_ns = 0;     // wall-clock ns of journey time 0; 0: now
  std::string log_level = "info";
  std::string stats_path;  // JSON counters written at exit
  // Where samples of the hot-path readers are handled: "listener" (on the middleware's
  // receive thread as they arrive) or "waitset" (on the stage's own thread, woken for them;
  // kept to measure the difference, docs/performance.md).
  std::string dispatch = "listener";
};

void add_common_options(CLI::App& app, CommonOptions& o);
/// Validates the common options (throws StartupError naming the option).
void validate_common_options(const CommonOptions& o);
ScaledClock make_clock(const CommonOptions& o);
void init_logging(const std::string& stage, const std::string& level);

/// Blocks SIGINT/SIGTERM in the calling thread (construct it first in main, before any
/// other thread exists, so every thread inherits the mask) and turns them into a flag
/// plus a guard-condition trigger that wakes the stage's waitset.
class ShutdownSignal {
 public:
  ShutdownSignal();
  ~ShutdownSignal();
  ShutdownSignal(const ShutdownSignal&) = delete;
  ShutdownSignal& operator=(const ShutdownSignal&) = delete;
  bool requested() const noexcept { return flag_.load(); }
  /// Creates the guard condition in pp and attaches it to ws with `tag`.
  void attach(const dds::Participant& pp, dds::WaitSet& ws, intptr_t tag);
  void request() noexcept;

 private:
  std::atomic<bool> flag_{false};
  std::atomic<bool> exiting_{false};
  std::unique_ptr<dds::GuardCondition> guard_;
  std::atomic<dds::GuardCondition*> guard_ptr_{nullptr};
  std::thread waiter_;
};

/// Sets glibc's malloc up for a process that runs for days (run_stage calls it first): a
/// fixed mmap threshold of 64 KiB and at most two arenas, so that RSS follows the live
/// heap instead of keeping every freed large buffer (docs/failsafe.md "The day"). Does
/// nothing when GLIBC_TUNABLES already sets a glibc.malloc tunable.
void tune_allocator();

/// Gives the heap's free pages back to the system every `every` (malloc_trim(0)) on a
/// thread of its own: glibc only trims the top of a heap, and a stage that runs for days
/// otherwise keeps the pages of every hole its temporary allocations leave resident.
/// run_stage keeps one for the process's life (every 60 s wall). `every` <= 0: does nothing.
class HeapTrimmer {
 public:
  explicit HeapTrimmer(std::chrono::milliseconds every);
  ~HeapTrimmer();
  HeapTrimmer(const HeapTrimmer&) = delete;
  HeapTrimmer& operator=(const HeapTrimmer&) = delete;
  /// Trims done so far, and the longest one (us).
  uint64_t trims() const {
    std::lock_guard lock(mu_);
    return trims_;
  }
  int64_t max_us() const {
    std::lock_guard lock(mu_);
    return max_us_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  uint64_t trims_ = 0;
  int64_t max_us_ = 0;
  std::thread thread_;
};

/// The stage runtime that every stage executable's main is: the allocator's settings
/// (tune_allocator), the shutdown signal (before any other thread, so every thread inherits
/// the blocked signals), a HeapTrimmer for the process's life, the command line (the common options plus
/// the stage's own, which add_options adds), their validation, logging, then the node.
/// `--help` exits 0; a command-line error, a StartupError or any other exception from the
/// node is printed as "safescad-<stage>: ..." and exits 2.
using NodeFn = std::function<int(const CommonOptions&, ShutdownSignal&)>;
int run_stage(const std::string& stage, const std::string& description, int argc, char** argv,
              const std::function<void(CLI::App&)>& add_options, const NodeFn& node);

/// {"stage": name, "topics": {...counters...}, ...extra}; atomically replaced. In a
/// process that run_stage runs, also "heap_trim": {"trims", "longest_us"}.
void write_stats_file(const std::string& path, const std::string& stage, const StageCounters& counters,
                      const nlohmann::json& extra);

}  // namespace safescad
