// Test rig for the deployment suites (multihost, security): stages as real processes,
// optionally each inside its own Linux network namespace (veth pairs to a bridge that
// lives in a namespace of its own; addresses only inside those namespaces), and an
// observer participant that records plans, commands and the plan writer's liveliness.
#pragma once
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/clock.hpp"
#include "safescad/launcher/loop.hpp"
#include "safescad/topics.hpp"

namespace safescad::deploytest {

/// Runs a shell command; returns its exit status and fills out with stdout+stderr.
int sh(const std::string& cmd, std::string* out = nullptr);
/// Why the netns suite cannot run here (empty: it can).
std::string netns_unavailable_reason();
double wall_s();  // CLOCK_REALTIME seconds
struct Seen;
/// Median and maximum (ms) of reception wall time minus the originating sensor sample's
/// wall time, over plans woken by a level change (timer plans have no sensor origin).
std::pair<double, double> plan_latency_ms(const std::vector<Seen>& plans);
nlohmann::json read_json(const std::string& path);
std::string read_text(const std::string& path);

/// Namespaces <prefix>-br (bridge br0) and <prefix>-<name> per host, host i at 10.77.0.<i+1>/24
/// on its eth0. Removed in the destructor (and stale ones of dead test processes at start).
class NetnsLab {
 public:
  NetnsLab(const std::vector<std::string>& hosts);
  ~NetnsLab();
  NetnsLab(const NetnsLab&) = delete;
  NetnsLab& operator=(const NetnsLab&) = delete;
  std::string ns(const std::string& host) const { return prefix_ + "-" + host; }
  std::string address(const std::string& host) const;
  /// Cuts / restores the host's link at the bridge (like unplugging its cable at the switch).
  void link_down(const std::string& host);
  void link_up(const std::string& host);
  /// Moves the calling thread into the host's namespace (sockets it opens then live there).
  void enter(const std::string& host) const;

 private:
  std::string prefix_;
  std::vector<std::string> hosts_;
};

struct Seen {
  double wall_s;  // reception, wall clock
  double t_s;     // reception, journey time
  msg::Plan plan{};
  msg::ActuatorCommand cmd{};
};
struct LivelinessChange {
  double wall_s;
  int alive;  // plan writers alive after the change
};

/// Stage processes sharing one journey clock, domain and environment.
class Rig {
 public:
  Rig(const std::string& tag, uint32_t domain, double time_scale, double startup_s);
  ~Rig();
  /// Starts safescad-<stage> (in namespace `netns` unless empty) with the common options,
  /// `extra` arguments and extra environment entries.
  void start(const std::string& stage, const std::vector<std::string>& extra, const std::vector<std::string>& env,
             const std::string& netns = "");
  launcher::ChildProcess& stage(const std::string& s) { return loop_->stage(s); }
  std::string log_of(const std::string& stage) const { return read_text(dir_ + "/" + stage + ".log"); }
  std::string stats_path(const std::string& stage) const { return loop_->stats_path(stage); }
  /// Stops the stages upstream first (monitor, analyse, plan, execute) so stats are complete.
  void stop_all();
  /// Observer participant on a thread of its own, inside lab's `host` namespace when given.
  /// `uri` is the observer's CYCLONEDDS_URI (the process environment is changed).
  void observe(const std::string& uri, const NetnsLab* lab = nullptr, const std::string& host = "");
  std::vector<Seen> plans();
  std::vector<Seen> commands();
  std::vector<LivelinessChange> plan_liveliness();
  void wait_until_journey(double t_s) const;
  const ScaledClock& clock() const { return clock_; }
  const std::string& dir() const { return dir_; }
  uint32_t domain() const { return domain_; }
  std::string bin(const std::string& exe) const;

 private:
  uint32_t domain_;
  int64_t epoch_;
  ScaledClock clock_;
  std::string dir_;
  std::unique_ptr<launcher::LoopLauncher> loop_;
  std::thread observer_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> ready_{false};
  std::mutex mu_;
  std::vector<Seen> plans_, cmds_;
  std::vector<LivelinessChange> live_;
  std::string observer_error_;
};

}  // namespace safescad::deploytest
