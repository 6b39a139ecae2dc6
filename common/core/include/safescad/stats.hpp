// Per-topic message counters. Loss is counted from sequence-number gaps per writer,
// because the middleware does not report every lost sample.
#pragma once
#include <cstdint>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

namespace safescad {

struct TopicCounters {
  uint64_t sent = 0;
  uint64_t send_failures = 0;  // write returned an error (e.g. timeout on a full history)
  uint64_t received = 0;
  uint64_t lost = 0;               // sequence gaps
  uint64_t duplicates = 0;         // seq not newer than the last from the same writer
  uint64_t blocked_writes = 0;     // writes that waited for the reliable history (>= 1 ms) or timed out
  uint64_t write_timeouts = 0;     // of those, writes that returned TIMEOUT after max-blocking-time
  uint64_t deadline_missed = 0;    // raw deadline-missed events (one per period of silence)
  uint64_t deadline_episodes = 0;  // silent episodes: consecutive misses count once
  uint64_t liveliness_changes = 0;
  uint64_t rejected = 0;  // received but refused as invalid
};

void to_json(nlohmann::json& j, const TopicCounters& c);

/// Tracks the last sequence number per writer (publication handle); a restarted writer
/// is a new publication handle, so its numbering starting at 1 is not counted as loss.
class SequenceTracker {
 public:
  enum class Verdict { InOrder, Gap, Duplicate };
  /// Records seq from writer; adds gaps/duplicates to c. Returns what it saw.
  Verdict observe(uint64_t writer, uint64_t seq, TopicCounters& c);

 private:
  std::map<uint64_t, uint64_t> last_;
};

/// All counters of one process, keyed by topic name.
using StageCounters = std::map<std::string, TopicCounters>;

}  // namespace safescad
