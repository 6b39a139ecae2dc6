#include "safescad/stats.hpp"

namespace safescad {

void to_json(nlohmann::json& j, const TopicCounters& c) {
  j = nlohmann::json{{"sent", c.sent},
                     {"send_failures", c.send_failures},
                     {"received", c.received},
                     {"lost", c.lost},
                     {"duplicates", c.duplicates},
                     {"blocked_writes", c.blocked_writes},
                     {"write_timeouts", c.write_timeouts},
                     {"deadline_missed", c.deadline_missed},
                     {"deadline_episodes", c.deadline_episodes},
                     {"liveliness_changes", c.liveliness_changes},
                     {"rejected", c.rejected}};
}

SequenceTracker::Verdict SequenceTracker::observe(uint64_t writer, uint64_t seq, TopicCounters& c) {
  auto [it, fresh] = last_.try_emplace(writer, 0);
  const uint64_t last = it->second;
  if (!fresh && seq <= last) {
    ++c.duplicates;
    return Verdict::Duplicate;
  }
  it->second = seq;
  // A writer we have not seen before may have published before we matched it (a late
  // joiner): its first sample sets the baseline rather than counting as loss.
  if (fresh) return Verdict::InOrder;
  if (seq > last + 1) {
    c.lost += seq - last - 1;
    return Verdict::Gap;
  }
  return Verdict::InOrder;
}

}  // namespace safescad
