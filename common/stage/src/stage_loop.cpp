#include "safescad/stage_loop.hpp"

#include <algorithm>
#include <chrono>
#include <thread>
#include <utility>

#include "safescad/stage.hpp"

namespace safescad {
namespace {
enum Tag : intptr_t { kShutdown = 1, kRearm, kStatus };

int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

StageLoop::StageLoop(const dds::Participant& pp, ShutdownSignal& shutdown, bool listen)
    : shutdown_(shutdown), listen_(listen), ws_(pp), rearm_(pp) {
  shutdown_.attach(pp, ws_, kShutdown);
  ws_.attach(rearm_, kRearm);
}

StageLoop::~StageLoop() { stop_listening(); }

void StageLoop::listen(const dds::Entity& reader) {
  ws_.attach(reader, kStatus);
  if (listen_) listeners_.push_back(std::make_unique<dds::DataListener>(reader, [this] { on_data(); }));
}

void StageLoop::attach(const dds::Entity& e) { ws_.attach(e, kStatus); }

void StageLoop::retire(dds::Entity&& e) {
  // Called from a step, so mu_ is held. A step on arrival wakes the stage's thread to delete it.
  retired_.push_back(std::move(e));
  if (!on_stage_thread()) rearm_.trigger();
}

void StageLoop::pause_for(std::chrono::nanoseconds d) {
  // Called from a step, so mu_ is held.
  if (on_stage_thread()) pause_ns_ = std::max<int64_t>(pause_ns_, d.count());
}

void StageLoop::delete_retired() noexcept {
  std::vector<dds::Entity> doomed;
  {
    std::lock_guard lock(mu_);
    doomed.swap(retired_);
  }
  doomed.clear();  // dds_delete each, with mu_ free for the callbacks they wait for
}

void StageLoop::on_data() noexcept {
  std::lock_guard lock(mu_);
  // Before run() (samples wait for its first step), after it, or after a failure: nothing.
  if (!step_ || stopped_ || failure_) return;
  ++listener_steps_;
  try {
    const int64_t sleep_ns = std::max<int64_t>(step_(), 0);
    // The stage thread sleeps until wake_at_ns_; wake it when this step needs it sooner.
    if (steady_ns() + sleep_ns < wake_at_ns_.load()) rearm_.trigger();
  } catch (...) {
    failure_ = std::current_exception();
    rearm_.trigger();
  }
}

void StageLoop::run(Step step) {
  {
    std::lock_guard lock(mu_);
    step_ = std::move(step);
    stage_thread_ = std::this_thread::get_id();
  }
  while (!shutdown_.requested()) {
    int64_t sleep_ns = 0, pause_ns = 0;
    {
      std::lock_guard lock(mu_);
      if (failure_) break;
      ++thread_steps_;
      try {
        sleep_ns = std::max<int64_t>(step_(), 0);
      } catch (...) {
        failure_ = std::current_exception();
        break;
      }
      pause_ns = std::exchange(pause_ns_, 0);
      wake_at_ns_ = steady_ns() + (pause_ns > 0 ? pause_ns : sleep_ns);
    }
    delete_retired();
    if (shutdown_.requested()) break;
    if (pause_ns > 0) {
      std::this_thread::sleep_for(std::chrono::nanoseconds(pause_ns));
      continue;
    }
    ws_.wait(sleep_ns);
    rearm_.clear();
  }
  stop_listening();
  delete_retired();
  std::lock_guard lock(mu_);
  if (failure_) std::rethrow_exception(failure_);
}

void StageLoop::stop_listening() noexcept {
  {
    std::lock_guard lock(mu_);
    stopped_ = true;
  }
  // Outside the lock: removing a listener waits for its callback, which may wait for the lock.
  for (auto& l : listeners_) l->reset();
  listeners_.clear();
}

}  // namespace safescad
