// StageLoop (common/stage): a hot reader's samples are handled as they arrive, not on the
// stage's thread, and on_stage_thread() tells the two apart; a step on arrival that needs the stage thread sooner wakes
// it; an exception from a step on either thread ends run() with that exception; no step runs after run() returns; and
// the waitset mode handles the same samples on the stage's own thread. Real Cyclone DDS in this process, on loopback,
// in a domain of this test process's own.
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <chrono>
#include <cstdlib>
#include <future>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "safescad/dds.hpp"
#include "safescad/qos.hpp"
#include "safescad/stage.hpp"
#include "safescad/stage_loop.hpp"
#include "safescad/topics.hpp"

namespace safescad {
namespace {
using namespace std::chrono_literals;
constexpr int64_t kLongSleep = 10'000'000'000;  // 10 s: longer than any wait below

struct Fixture {
  Fixture() : pp((setenv("CYCLONEDDS_URI", dds::kLoopbackConfig, 1), static_cast<uint32_t>(1 + getpid() % 200))) {}
  dds::Participant pp;
  dds::Topic<msg::Plan> topic{pp};
  const dds::Qos qos{dds::QosProfile::Reliable, event_qos_settings()};
  dds::Reader<msg::Plan> reader{pp, topic, qos};
  dds::Writer<msg::Plan> writer{pp, topic, qos};
  void write(uint64_t seq) {
    msg::Plan p{};
    copy_bounded(p.vehicle_id, "vehicle-1");
    p.stamp.seq = seq;
    ASSERT_TRUE(writer.write(p));
  }
};

// The reader's statuses (matched, liveliness) wake the stage thread until a step reads them,
// as every stage's step does (take_health).
void read_statuses(dds::Reader<msg::Plan>& r) { (void)r.take_events(); }

template <class Pred>
bool eventually(Pred pred, std::chrono::milliseconds within = 5s) {
  const auto until = std::chrono::steady_clock::now() + within;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

TEST(StageLoop, SamplesAreHandledOnArrivalNotOnTheStageThread) {
  Fixture f;
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown);
  loop.listen(f.reader);
  std::mutex mu;
  std::vector<uint64_t> seen;
  std::vector<std::thread::id> where;
  std::thread::id stage_thread;
  // What on_stage_thread() tells each step (entities may be created only where it is true).
  bool on_arrival_said_stage_thread = false, thread_said_stage_thread = true;
  std::thread t([&] {
    stage_thread = std::this_thread::get_id();
    loop.run([&] {
      (void)f.reader.take_each([&](const msg::Plan& p, const dds_sample_info_t&) {
        std::lock_guard lock(mu);
        seen.push_back(p.stamp.seq);
        where.push_back(std::this_thread::get_id());
        on_arrival_said_stage_thread |= loop.on_stage_thread();
      });
      read_statuses(f.reader);
      if (std::this_thread::get_id() == stage_thread) thread_said_stage_thread &= loop.on_stage_thread();
      return kLongSleep;
    });
  });
  ASSERT_TRUE(eventually([&] { return loop.thread_steps() >= 1; }));  // run() steps once at once
  std::this_thread::sleep_for(200ms);  // the thread's status wake-ups are over: it sleeps 10 s
  const uint64_t thread_steps = loop.thread_steps();
  for (uint64_t seq = 1; seq <= 20; ++seq) f.write(seq);
  EXPECT_TRUE(eventually([&] {
    std::lock_guard lock(mu);
    return seen.size() == 20;
  }));
  // The stage thread sleeps for 10 s: every sample was handled by a step on arrival.
  EXPECT_EQ(loop.thread_steps(), thread_steps);
  EXPECT_GE(loop.listener_steps(), 1u);
  {
    std::lock_guard lock(mu);
    for (size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], i + 1);
    for (const auto& id : where) EXPECT_NE(id, stage_thread);
    EXPECT_FALSE(on_arrival_said_stage_thread);
    EXPECT_TRUE(thread_said_stage_thread);
  }
  shutdown.request();
  t.join();
  // No step after run() returned: a sample now stays in the reader.
  const uint64_t steps = loop.listener_steps();
  f.write(21);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(loop.listener_steps(), steps);
  size_t left = 0;
  (void)f.reader.take_each([&](const msg::Plan&, const dds_sample_info_t&) { ++left; });
  EXPECT_EQ(left, 1u);
}

TEST(StageLoop, AStepOnArrivalThatNeedsTheStageThreadSoonerWakesIt) {
  Fixture f;
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown);
  loop.listen(f.reader);
  std::atomic<bool> timer_armed{false}, timer_fired{false};
  std::thread t([&] {
    loop.run([&] {
      size_t n = 0;
      (void)f.reader.take_each([&](const msg::Plan&, const dds_sample_info_t&) { ++n; });
      read_statuses(f.reader);
      if (n > 0)
        timer_armed = true;  // a sample starts a 20 ms timer
      else if (timer_armed && loop.thread_steps() > 1)
        timer_fired = true;
      return timer_armed && !timer_fired ? int64_t{20'000'000} : kLongSleep;
    });
  });
  ASSERT_TRUE(eventually([&] { return loop.thread_steps() >= 1; }));
  std::this_thread::sleep_for(200ms);
  f.write(1);
  // Without the wake-up the stage thread would sleep the whole 10 s it asked for first.
  EXPECT_TRUE(eventually([&] { return timer_fired.load(); }, 3s));
  shutdown.request();
  t.join();
}

TEST(StageLoop, AnExceptionOnArrivalEndsRunWithIt) {
  Fixture f;
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown);
  loop.listen(f.reader);
  auto done = std::async(std::launch::async, [&] {
    loop.run([&]() -> int64_t {
      size_t n = 0;
      (void)f.reader.take_each([&](const msg::Plan&, const dds_sample_info_t&) { ++n; });
      read_statuses(f.reader);
      if (n > 0) throw std::runtime_error("table lookup failed");
      return kLongSleep;
    });
  });
  ASSERT_TRUE(eventually([&] { return loop.thread_steps() >= 1; }));
  std::this_thread::sleep_for(200ms);
  f.write(1);
  ASSERT_EQ(done.wait_for(3s), std::future_status::ready);
  EXPECT_EQ(loop.listener_steps(), 1u);  // thrown on arrival
  try {
    done.get();
    ADD_FAILURE() << "run() returned normally";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "table lookup failed");
  }
}

TEST(StageLoop, AnExceptionOnTheStageThreadEndsRunWithIt) {
  Fixture f;
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown);
  loop.listen(f.reader);
  EXPECT_THROW(loop.run([]() -> int64_t { throw std::logic_error("bad state"); }), std::logic_error);
}

TEST(StageLoop, WaitsetModeHandlesTheSameSamplesOnTheStageThread) {
  Fixture f;
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown, /*listen=*/false);
  loop.listen(f.reader);
  std::atomic<size_t> seen{0};
  std::thread::id stage_thread, handled_on;
  std::thread t([&] {
    stage_thread = std::this_thread::get_id();
    loop.run([&] {
      (void)f.reader.take_each([&](const msg::Plan&, const dds_sample_info_t&) {
        handled_on = std::this_thread::get_id();
        ++seen;
      });
      read_statuses(f.reader);
      return kLongSleep;
    });
  });
  ASSERT_TRUE(eventually([&] { return loop.thread_steps() >= 1; }));
  std::this_thread::sleep_for(200ms);
  const uint64_t thread_steps = loop.thread_steps();
  for (uint64_t seq = 1; seq <= 5; ++seq) f.write(seq);
  EXPECT_TRUE(eventually([&] { return seen.load() == 5; }));
  shutdown.request();
  t.join();
  EXPECT_EQ(loop.listener_steps(), 0u);
  EXPECT_GT(loop.thread_steps(), thread_steps);  // woken by the data, not by the 10 s timeout
  EXPECT_EQ(handled_on, stage_thread);
}

// The planner's hang of 2026-12-25 (packaging test): a step on the stage's thread deleted a
// reader while a sample of another reader was being delivered. The delivery's callback waited
// for the loop's lock, which the step held, and Cyclone's dds_delete waited for that callback.
// A retired entity is deleted after the step, outside the lock.
TEST(StageLoop, AnEntityRetiredWhileASampleWaitsForTheLockIsDeletedWithoutADeadlock) {
  Fixture f;
  std::optional<dds::Reader<msg::Plan>> spare;
  spare.emplace(f.pp, f.topic, f.qos);
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown);
  loop.listen(f.reader);
  loop.attach(*spare);
  std::atomic<size_t> seen{0};
  std::atomic<bool> retired{false};
  std::thread delivery;
  std::thread t([&] {
    loop.run([&] {
      (void)f.reader.take_each([&](const msg::Plan&, const dds_sample_info_t&) { ++seen; });
      read_statuses(f.reader);
      if (spare) {
        read_statuses(*spare);
        if (loop.on_stage_thread()) {
          // A sample written now is delivered on the writing thread (same process), whose
          // listener then waits for this step's lock.
          delivery = std::thread([&] { f.write(1); });
          std::this_thread::sleep_for(300ms);
          loop.retire(std::move(*spare));
          spare.reset();
          retired = true;
        }
      }
      return kLongSleep;
    });
  });
  const bool done = eventually([&] { return retired.load() && seen.load() == 1; }, 10s);
  if (!done) {
    // A deadlock cannot be undone: report it and end the process rather than hang the suite.
    ADD_FAILURE() << "deadlock: the step's delete of a reader waits for a callback that waits for the step";
    std::fflush(nullptr);
    std::_Exit(1);
  }
  shutdown.request();
  t.join();
  delivery.join();
  EXPECT_FALSE(spare.has_value());
  EXPECT_EQ(loop.listener_steps(), 1u);
}

// A stage-thread step that must look again later pauses outside the lock (pause_for), so a
// sample arriving meanwhile is handled at once, not after the pause (the planner's resume
// window slept 10 ms at a time inside its step before).
TEST(StageLoop, APauseOfTheStageThreadDoesNotHoldUpSamplesOnArrival) {
  Fixture f;
  ShutdownSignal shutdown;
  StageLoop loop(f.pp, shutdown);
  loop.listen(f.reader);
  std::atomic<size_t> seen{0};
  std::atomic<int> paused_steps{0};
  std::thread t([&] {
    loop.run([&] {
      (void)f.reader.take_each([&](const msg::Plan&, const dds_sample_info_t&) { ++seen; });
      read_statuses(f.reader);
      if (loop.on_stage_thread() && paused_steps.load() == 0) {
        ++paused_steps;
        loop.pause_for(2s);
      }
      return kLongSleep;
    });
  });
  ASSERT_TRUE(eventually([&] { return paused_steps.load() == 1; }));
  const auto before = std::chrono::steady_clock::now();
  f.write(1);  // delivered on this thread: the step on arrival runs inside the write
  const auto took = std::chrono::steady_clock::now() - before;
  EXPECT_EQ(seen.load(), 1u);
  EXPECT_LT(took, 1s) << "the sample waited for the paused stage thread";
  EXPECT_EQ(loop.listener_steps(), 1u);
  // After the pause the stage thread steps again by itself (no sample, no timer due).
  const uint64_t thread_steps = loop.thread_steps();
  EXPECT_TRUE(eventually([&] { return loop.thread_steps() > thread_steps; }, 5s));
  shutdown.request();
  t.join();
}

}  // namespace
}  // namespace safescad
