// How a stage runs: one step (take what arrived, decide, write, and say how long it may sleep
// until its next timer) that runs under one lock from two threads. Samples of the readers on
// the hot path are handled on the middleware's receive thread, as they arrive, through a
// data-available listener: no switch to a sleeping stage thread on each hop (docs/performance.md).
// The stage's own thread runs the same step for timers, statuses (liveliness, deadlines) and
// everything else that wakes its waitset, so the stage logic stays single-threaded.
#pragma once
#include <atomic>
#include <chrono>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/dds.hpp"

namespace safescad {

class ShutdownSignal;

class StageLoop {
 public:
  /// Returns the real-time ns the stage may sleep before it must step again (>= 0).
  using Step = std::function<int64_t()>;

  /// listen: whether listen() installs listeners (CommonOptions::dispatch "listener") or only
  /// attaches the reader to the stage thread's waitset ("waitset").
  StageLoop(const dds::Participant& pp, ShutdownSignal& shutdown, bool listen = true);
  ~StageLoop();
  StageLoop(const StageLoop&) = delete;
  StageLoop& operator=(const StageLoop&) = delete;

  /// A reader on the hot path: its samples are handled on the receive thread as they arrive;
  /// its other statuses wake this thread.
  void listen(const dds::Entity& reader);
  /// Anything else whose status (or data) wakes the step on the stage's thread.
  void attach(const dds::Entity& e);

  /// Steps once at once, then on every wake-up, until shutdown is requested; then removes the
  /// listeners, so no step runs after run() returns. An exception that a step throws on the
  /// receive thread ends the loop and is rethrown here, as one thrown on this thread is.
  void run(Step step);

  /// Whether the calling step runs on the stage's own thread (the one in run()), not on
  /// arrival. Creating DDS entities belongs there: never inside a listener.
  bool on_stage_thread() const noexcept { return std::this_thread::get_id() == stage_thread_.load(); }

  /// Hands over an entity (a reader, a writer) that the steps no longer use; a step calls it,
  /// from either thread, instead of deleting the entity itself. The stage's thread deletes it
  /// after the step, outside the lock: Cyclone's dds_delete waits for the listener callbacks
  /// in progress, and one of them may be waiting for the lock the step holds (a deadlock, seen
  /// in the planner). The steps must not touch the entity after handing it over.
  void retire(dds::Entity&& e);

  /// Asks the stage's thread to sleep for `d` after this step, outside the lock and without
  /// waiting on its waitset, then to step again (a step on arrival cannot pause the thread; the
  /// call is ignored there). For a stage that must look again later while samples it leaves
  /// unread keep its waitset triggered: sleeping inside the step would hold the lock, and every
  /// sample arriving meanwhile would wait on Cyclone's receive thread for it. Keep it short:
  /// the stage's thread sees a shutdown request only after the pause.
  void pause_for(std::chrono::nanoseconds d);

  /// Steps run so far on the receive thread (samples that arrived) and on the stage's thread.
  uint64_t listener_steps() const noexcept { return listener_steps_.load(); }
  uint64_t thread_steps() const noexcept { return thread_steps_.load(); }
  /// Both, for a stage's stats file: {"on_arrival": N, "on_thread": M}.
  nlohmann::json steps_json() const { return {{"on_arrival", listener_steps()}, {"on_thread", thread_steps()}}; }

 private:
  void on_data() noexcept;
  void stop_listening() noexcept;
  void delete_retired() noexcept;  // on the stage's thread, without mu_

  ShutdownSignal& shutdown_;
  const bool listen_;
  dds::WaitSet ws_;
  dds::GuardCondition rearm_;  // a listener's step moved the next timer earlier
  std::mutex mu_;              // one step at a time
  Step step_;
  bool stopped_ = false;
  std::exception_ptr failure_;
  std::atomic<std::thread::id> stage_thread_{};
  std::atomic<int64_t> wake_at_ns_{0};  // steady-clock ns the stage thread sleeps until
  std::atomic<uint64_t> listener_steps_{0}, thread_steps_{0};
  std::vector<std::unique_ptr<dds::DataListener>> listeners_;
  std::vector<dds::Entity> retired_;  // under mu_; deleted by delete_retired()
  int64_t pause_ns_ = 0;              // under mu_; set by pause_for() in a stage-thread step
};

}  // namespace safescad
