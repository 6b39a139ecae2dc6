// Per-topic accounting that every stage does alike: each write (sent, failed, blocked on a
// full reliable history, timed out after the QoS max-blocking-time) and each reader's
// health from the middleware's statuses (deadline misses, debounced into silent
// episodes; liveliness changes). One helper instead of a copy per stage main, so the
// counters in the stats files and the launcher summary mean the same for every stage.
#pragma once
#include <chrono>
#include <cstdint>
#include <string>

#include "safescad/dds.hpp"
#include "safescad/stats.hpp"

namespace safescad {

/// An unblocked dds_write takes ~10 us on the target; one that took this long waited for
/// acknowledgements (a full reliable history or the writer's high watermark) or was
/// descheduled that long - either way the stage's loop stalled for a millisecond or more.
constexpr int64_t kBlockedWriteNs = 1'000'000;

/// Failures of one kind are logged the first ten each, then at most one line per 5 s with
/// the number left out, so a failing topic cannot flood the log from a 1 kHz loop.
class FailureLog {
 public:
  /// Logs `what` at error level unless limited (then it only counts it). Never throws.
  void error(const std::string& what) noexcept;

 private:
  uint64_t logged_ = 0;
  uint64_t suppressed_ = 0;
  std::chrono::steady_clock::time_point last_{};
};

/// Counts and logs the outcome of one topic's writes (failures through a FailureLog).
class WriteAccount {
 public:
  WriteAccount(std::string topic, TopicCounters& c) : topic_(std::move(topic)), c_(c) {}
  /// Records a write of the sample with sequence number `seq`: r its result, took_ns how
  /// long dds_write ran, timed_out whether it returned TIMEOUT. Returns r.ok().
  bool record(const Result<void>& r, uint64_t seq, int64_t took_ns, bool timed_out) noexcept;

 private:
  std::string topic_;
  TopicCounters& c_;
  FailureLog log_;
};

/// The one rule for reading in a stage's hot loop (conventions 17: reader callbacks never
/// throw): a sample whose handling throws is counted as rejected and logged, a take that
/// the middleware fails is logged, and the loop goes on; a stage never ends on a bad
/// sample, and what it could not act on is covered by the fail-safe (deadlines, staleness).
class ReadAccount {
 public:
  ReadAccount(std::string topic, TopicCounters& c) : topic_(std::move(topic)), c_(c) {}
  void callback_failed(const char* what) noexcept;
  void take_failed(const std::string& what) noexcept;

 private:
  std::string topic_;
  TopicCounters& c_;
  FailureLog log_;
};

/// Takes every available sample of r through fn(const T&, const dds_sample_info_t&) under
/// ReadAccount's rule. Returns the number of samples taken (those whose fn threw included).
template <class T, class Fn>
size_t take_counted(dds::Reader<T>& r, ReadAccount& account, Fn&& fn) noexcept {
  const Result<size_t> taken = r.take_each([&](const T& sample, const dds_sample_info_t& info) {
    try {
      fn(sample, info);
    } catch (const std::exception& e) {
      account.callback_failed(e.what());
    } catch (...) {
      account.callback_failed("unknown exception");
    }
  });
  if (!taken) {
    account.take_failed(taken.error().message);
    return 0;
  }
  return *taken;
}

/// Writes `sample` (an IDL type with a Stamp `stamp`) and accounts for it.
template <class T>
bool write_counted(dds::Writer<T>& w, const T& sample, WriteAccount& account) noexcept {
  const auto t0 = std::chrono::steady_clock::now();
  const Result<void> r = w.write(sample);
  const int64_t took =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
  return account.record(r, sample.stamp.seq, took, w.last_write_timed_out());
}

/// Health of one reader's upstream from its communication statuses. Deadline misses
/// repeat every deadline period while the writer is silent; they are counted raw
/// (deadline_missed) and as episodes (deadline_episodes: one per silence, ended by the
/// next received sample), and logged once per episode.
class ReaderHealth {
 public:
  ReaderHealth(std::string topic, TopicCounters& c) : topic_(std::move(topic)), c_(c) {}
  /// Adds the events taken from the reader since the last call; samples received since
  /// then (c.received grew) end a silent episode. Returns ev for stage-specific use.
  const dds::ReaderEvents& update(const dds::ReaderEvents& ev) noexcept;
  bool silent() const noexcept { return silent_; }

 private:
  std::string topic_;
  TopicCounters& c_;
  uint64_t received_seen_ = 0;
  uint64_t misses_in_episode_ = 0;
  bool silent_ = false;
};

/// Takes the reader's statuses and accounts for them.
template <class T>
dds::ReaderEvents take_health(dds::Reader<T>& r, ReaderHealth& h) {
  const dds::ReaderEvents ev = r.take_events();
  h.update(ev);
  return ev;
}

/// One log line per topic with every counter; the stages call it when they stop.
void log_counters(const StageCounters& counters);

}  // namespace safescad
