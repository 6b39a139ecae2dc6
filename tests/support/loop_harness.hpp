// Integration-test harness: starts stages as real processes on a private DDS domain
// (loopback only) and observes the loop's topics from the test process.
#pragma once
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "safescad/clock.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/dds.hpp"
#include "safescad/launcher/loop.hpp"
#include "safescad/topics.hpp"

namespace safescad::testing {

/// A domain id for this test process and case: distinct across concurrently running
/// test processes (pid) and across cases in one process (salt).
uint32_t private_domain(int salt);
/// Sets CYCLONEDDS_URI for this process and its children: loopback, no multicast.
void use_loopback_dds();
/// The environment entry ("CYCLONEDDS_URI=...") for a process that drops this many per
/// mille of the packets it sends (Cyclone's Internal/Test/XmitLossiness), on loopback: the
/// shipped loopback profile plus the loss option, so loss tests check what users run.
std::string lossy_dds_env(int permille);

struct Received {
  double t_s;  // journey time at reception
  msg::Plan plan{};
  msg::ActuatorCommand cmd{};
};

class Loop {
 public:
  Loop(int salt, double time_scale, double startup_s = 1.5);
  ~Loop();
  /// Starts safescad-<stage> with the common options plus `extra`.
  void start(const std::string& stage, const std::vector<std::string>& extra = {},
             const std::vector<std::string>& env = {});
  /// Restarts a stage (after it was killed) with the arguments it had first.
  void restart(const std::string& stage);
  launcher::ChildProcess& stage(const std::string& name) { return loop_->stage(name); }
  std::string log_of(const std::string& stage) const;
  std::string stats_path(const std::string& stage) const { return loop_->stats_path(stage); }

  /// Creates the test's own participant and starts recording plans and commands.
  void observe();
  std::vector<Received> plans();
  std::vector<Received> commands();
  /// Publishes a table on the ControllerTable topic from the test process, optionally
  /// with a signature (raw bytes and the key id it claims).
  void publish_table(const ControllerTable& t, const std::vector<unsigned char>& signature = {},
                     const std::string& key_id = {});
  /// Waits until journey time t_s (real sleep).
  void wait_until_journey(double t_s) const;
  const ScaledClock& clock() const { return clock_; }
  uint32_t domain() const { return domain_; }
  const std::string& dir() const { return dir_; }

 private:
  void pump();
  uint32_t domain_;
  int64_t epoch_;
  ScaledClock clock_;
  std::string dir_;
  std::unique_ptr<launcher::LoopLauncher> loop_;
  std::unique_ptr<dds::Participant> pp_;
  std::unique_ptr<dds::Topic<msg::Plan>> t_plan_;
  std::unique_ptr<dds::Topic<msg::ActuatorCommand>> t_cmd_;
  std::unique_ptr<dds::Topic<msg::ControllerTable>> t_tab_;
  std::unique_ptr<dds::Reader<msg::Plan>> r_plan_;
  std::unique_ptr<dds::Reader<msg::ActuatorCommand>> r_cmd_;
  std::unique_ptr<dds::Writer<msg::ControllerTable>> w_tab_;
  std::mutex mu_;
  std::vector<Received> plans_, cmds_;
  std::thread pump_;
  std::atomic<bool> stop_{false};
  Stamper table_stamper_;
};

}  // namespace safescad::testing
