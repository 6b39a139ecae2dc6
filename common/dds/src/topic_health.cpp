#include "safescad/topic_health.hpp"

#include <spdlog/spdlog.h>

namespace safescad {

void FailureLog::error(const std::string& what) noexcept {
  const auto now = std::chrono::steady_clock::now();
  if (logged_ < 10 || now - last_ >= std::chrono::seconds(5)) {
    try {
      spdlog::error("{}{}", what,
                    suppressed_ ? " (" + std::to_string(suppressed_) + " similar failures not logged)" : std::string());
    } catch (...) {
    }
    ++logged_;
    suppressed_ = 0;
    last_ = now;
  } else {
    ++suppressed_;
  }
}

bool WriteAccount::record(const Result<void>& r, uint64_t seq, int64_t took_ns, bool timed_out) noexcept {
  if (took_ns >= kBlockedWriteNs || timed_out) ++c_.blocked_writes;
  if (r) {
    ++c_.sent;
    return true;
  }
  ++c_.send_failures;
  if (timed_out) ++c_.write_timeouts;
  try {
    log_.error(topic_ + " seq " + std::to_string(seq) + " not sent" +
               (timed_out ? " (blocked " + std::to_string(took_ns / 1'000'000) + " ms, timed out)" : std::string()) +
               ": " + r.error().message);
  } catch (...) {
  }
  return false;
}

void ReadAccount::callback_failed(const char* what) noexcept {
  ++c_.rejected;
  try {
    log_.error(topic_ + ": a received sample could not be handled and is dropped: " + what);
  } catch (...) {
  }
}

void ReadAccount::take_failed(const std::string& what) noexcept {
  try {
    log_.error(topic_ + ": taking samples failed: " + what);
  } catch (...) {
  }
}

const dds::ReaderEvents& ReaderHealth::update(const dds::ReaderEvents& ev) noexcept {
  c_.liveliness_changes += ev.liveliness_changes;
  c_.deadline_missed += ev.deadline_missed;
  const bool got_samples = c_.received > received_seen_;
  received_seen_ = c_.received;
  try {
    if (ev.deadline_missed > 0 && !silent_ && !got_samples) {
      silent_ = true;
      ++c_.deadline_episodes;
      misses_in_episode_ = ev.deadline_missed;
      spdlog::warn("{}: deadline missed: no sample within the deadline (silent episode {})", topic_,
                   c_.deadline_episodes);
    } else if (ev.deadline_missed > 0 && !silent_) {
      // Missed and recovered between two looks: an episode that is already over.
      ++c_.deadline_episodes;
      spdlog::warn("{}: deadline missed {} time(s), samples flowing again (episode {})", topic_, ev.deadline_missed,
                   c_.deadline_episodes);
    } else if (silent_) {
      misses_in_episode_ += ev.deadline_missed;
      if (got_samples) {
        silent_ = false;
        spdlog::info("{}: samples again after {} deadline miss(es) (episode {} over)", topic_, misses_in_episode_,
                     c_.deadline_episodes);
      }
    }
    if (ev.samples_lost) spdlog::warn("{}: middleware reports {} lost samples", topic_, ev.samples_lost);
  } catch (...) {
  }
  return ev;
}

void log_counters(const StageCounters& counters) {
  for (const auto& [name, c] : counters)
    spdlog::info(
        "{}: sent {} (failed {}, blocked {}, timed out {}), received {}, lost by gap {}, duplicates {}, "
        "rejected {}, deadline misses {} in {} episode(s), liveliness changes {}",
        name, c.sent, c.send_failures, c.blocked_writes, c.write_timeouts, c.received, c.lost, c.duplicates, c.rejected,
        c.deadline_missed, c.deadline_episodes, c.liveliness_changes);
}

}  // namespace safescad
