// Child processes of the launcher (and of the integration tests): spawned with
// posix_spawn (never fork() after DDS is up), output to a log file, default signal
// mask, stopped with SIGTERM and, after a grace period, SIGKILL.
#pragma once
#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace safescad::launcher {

class ChildProcess {
 public:
  /// Starts argv[0] (a path) with argv; stdout and stderr go to log_path (appended).
  /// Extra environment entries ("NAME=value") are added to the current environment.
  ChildProcess(std::string name, const std::vector<std::string>& argv, const std::string& log_path,
               const std::vector<std::string>& extra_env = {});
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ChildProcess(ChildProcess&&) noexcept;

  const std::string& name() const noexcept { return name_; }
  pid_t pid() const noexcept { return pid_; }
  const std::string& log_path() const noexcept { return log_; }
  /// Non-blocking: the exit code once it has exited (128 + signal when killed).
  std::optional<int> poll();
  /// SIGTERM, wait up to grace_ms, then SIGKILL; returns the exit code.
  int stop(int grace_ms = 5000);
  void kill_now(int sig);
  /// Samples /proc: resident set (KiB) and CPU seconds; updates the peaks.
  void sample_resources();
  long peak_rss_kib() const noexcept { return peak_rss_kib_; }
  /// The resident set at the last sample (KiB); 0 before the first.
  long rss_kib() const noexcept { return rss_kib_; }
  double cpu_s() const noexcept { return cpu_s_; }
  std::optional<int> exit_code() const noexcept { return exit_; }
  /// The last `lines` lines of the log (for error reports).
  std::string log_tail(int lines = 15) const;

 private:
  std::string name_;
  std::string log_;
  pid_t pid_ = -1;
  std::optional<int> exit_;
  long peak_rss_kib_ = 0;
  long rss_kib_ = 0;
  double cpu_s_ = 0;
};

}  // namespace safescad::launcher
