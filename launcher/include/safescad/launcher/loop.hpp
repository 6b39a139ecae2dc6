// The one loop launcher: starts the stage executables (safescad-<stage>) as child processes
// that share a DDS domain, a scaled journey clock (epoch + time scale) and a directory for
// their logs and stats, supervises them while the journey runs and stops them upstream
// first. safescad-up, safescad-validate --mode dds, the integration/fault/multihost test
// harnesses and safescad-bench-loop all start their loops through it.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/launcher/process.hpp"

namespace safescad::launcher {

/// What every stage of one loop shares.
struct LoopOptions {
  std::string bin_dir;           ///< where the safescad-<stage> executables are
  std::string dir;               ///< logs (<stage>.log) and stats (<stage>.stats.json); created
  uint32_t domain = 0;           ///< DDS domain id of every stage
  double time_scale = 1.0;       ///< journey seconds per real second
  int64_t epoch_ns = 0;          ///< CLOCK_REALTIME of journey time 0
  std::string log_level;         ///< passed as --log-level when not empty
  std::string config_dir;        ///< <stage>.toml from here unless the stage's own arguments give --config
  std::vector<std::string> env;  ///< extra environment entries ("NAME=value") for every stage
};

/// Data-flow order of the stages; stop_all() stops them in this order (upstream first), so
/// every stage's counters see all that its upstream sent.
extern const std::vector<std::string> kStageOrder;

class LoopLauncher {
 public:
  explicit LoopLauncher(LoopOptions o);
  ~LoopLauncher();
  LoopLauncher(const LoopLauncher&) = delete;
  LoopLauncher& operator=(const LoopLauncher&) = delete;

  /// The command line of safescad-<stage>: the executable, the shared options (domain, time
  /// scale, epoch, log level, stats file, the config_dir file) and then `extra`.
  std::vector<std::string> argv(const std::string& stage, const std::vector<std::string>& extra) const;
  std::vector<std::string> observer_argv(const std::string& name, const std::vector<std::string>& extra) const;
  /// Starts safescad-<stage> with argv(stage, extra), the loop's environment plus `env`, and
  /// `prefix` in front of the command (e.g. {"/usr/sbin/ip", "netns", "exec", NS}). Removes a
  /// stats file left by an earlier run first. A stage of that name already running is an error.
  ChildProcess& start(const std::string& stage, const std::vector<std::string>& extra = {},
                      const std::vector<std::string>& env = {}, const std::vector<std::string>& prefix = {});
  /// Starts a read-only observer of the loop (safescad-dashboard): like start(), but with
  /// only the domain, time scale, log level and stats file (no journey clock, no config file).
  ChildProcess& start_observer(const std::string& name, const std::vector<std::string>& extra = {});
  /// Starts a stage again (after it exited or was killed) with the command it had first.
  ChildProcess& restart(const std::string& stage);

  bool has(const std::string& stage) const { return kids_.count(stage) != 0; }
  ChildProcess& stage(const std::string& stage) { return *kids_.at(stage); }
  /// Started stages, in start order.
  std::vector<ChildProcess*> stages();

  /// The journey ends when `ender` exits. Non-blocking check: nullopt while it runs; "" once
  /// it exited with 0; otherwise why the loop failed (the ender's non-zero exit, or another
  /// stage that exited first).
  std::optional<std::string> check(const std::string& ender = "monitor");
  /// Stops every stage (SIGTERM, then SIGKILL after grace_ms), in kStageOrder (stages of
  /// other names last, in reverse start order); returns the exit codes by stage.
  std::map<std::string, int> stop_all(int grace_ms = 5000);
  /// Samples every stage's resident set and CPU time (ChildProcess::sample_resources).
  void sample_resources();

  std::string log_path(const std::string& stage) const { return o_.dir + "/" + stage + ".log"; }
  std::string stats_path(const std::string& stage) const { return o_.dir + "/" + stage + ".stats.json"; }
  /// The stats files the started stages wrote. A missing file is left out; an unreadable one
  /// is left out with its error appended to `errors`, or throws when `errors` is null.
  std::map<std::string, nlohmann::json> read_stats(std::vector<std::string>* errors = nullptr) const;
  /// "last lines of <log>:" and the tail of every stage's log whose exit code is not 0 or
  /// SIGTERM's (all stages when all_stages), for error reports.
  std::string failure_logs(int lines = 15, bool all_stages = false) const;
  const LoopOptions& options() const noexcept { return o_; }

 private:
  struct Started {
    std::vector<std::string> argv, env;
  };
  ChildProcess& spawn(const std::string& name, std::vector<std::string> cmd, std::vector<std::string> env);
  LoopOptions o_;
  std::vector<std::string> order_;  // start order
  std::map<std::string, std::unique_ptr<ChildProcess>> kids_;
  std::map<std::string, Started> started_;
};

/// "%.17g": a double passed on a command line without loss.
std::string exact_arg(double v);

}  // namespace safescad::launcher
