// The discrete-event controller of the design space, as plain logic (no DDS): it wakes
// on a change of attentiveness level and on a timer while the driver is not attentive.
// On a wake-up: attentive -> alerts off at nominal speed (combination 0); otherwise the
// next combination is table[level][current combination]. Tables are swapped atomically
// between wake-ups; an invalid or not-newer table is refused and the active one stays.
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "safescad/controller_table.hpp"
#include "safescad/result.hpp"
#include "safescad/topics.hpp"

namespace safescad::plan {

struct ControllerConfig {
  Dimensions dims{};            // the design space this planner serves
  double timer_period_s = 5.0;  // journey seconds between timer wake-ups while not attentive
  /// Fail-safe: with no classification for this long (journey s), the driver is taken to
  /// be one level less attentive than last known, and one more level per further period,
  /// down to the least attentive level. Never freezes on the last good level.
  double stale_after_s = 2.0;
  /// Start-up: until the first known level, UNKNOWN is not acted on for this long (journey
  /// s) after the planner's start, so an analyser filling its window is not read as an
  /// inattentive driver (no alert at every engine start). After it, UNKNOWN counts as the
  /// least attentive level as always, and an analyser silent from the start gets the
  /// fail-safe escalation at grace + stale_after_s. 0: no grace.
  double startup_grace_s = 3.0;
};

enum class WakeReason { LevelChange, Timer, Stale };

struct Decision {
  int level = 0;        // level acted on (0..n-1)
  int combination = 0;  // next alert/speed combination
  WakeReason wake = WakeReason::LevelChange;
  uint64_t cause_seq = 0;  // Attentiveness seq (0 for timer wake-ups)
};

class Controller {
 public:
  /// Throws StartupError if `initial` is not a valid table for cfg.dims. Staleness counts
  /// from start_ns (or journey time 0 if later: nothing is due before the journey).
  Controller(const ControllerConfig& cfg, ControllerTable initial, int64_t start_ns = 0);

  /// A classification arrived. Unknown counts as the least attentive level. Returns a
  /// decision when the level differs from the last one acted on (or none was seen yet).
  std::optional<Decision> on_level(Level level, int64_t now_ns, uint64_t cause_seq);
  /// Timer wake-up if one is due at now_ns; at the end of the start-up grace, the decision
  /// for an UNKNOWN held during it.
  std::optional<Decision> on_timer(int64_t now_ns);
  /// Fail-safe escalation if classifications have been missing for stale_after_s.
  std::optional<Decision> on_stale(int64_t now_ns);
  /// When on_stale must next run (journey ns).
  int64_t next_stale_check_ns() const noexcept { return last_fresh_ + stale_ns_ * (escalated_ + 1); }
  bool stale() const noexcept { return escalated_ > 0; }
  uint64_t escalations() const noexcept { return escalations_; }
  /// Adopts the combination the effectors are known to run (e.g. after a restart, from
  /// the execute stage's last command), so the table lookup resumes where it was.
  void resume_combination(int combination) noexcept;
  /// When the next timer wake-up is due (journey ns); empty while attentive or before
  /// the first classification (except the end of the start-up grace with an UNKNOWN held).
  std::optional<int64_t> next_timer_ns() const noexcept {
    return !level_ && held_unknown_ ? std::optional<int64_t>(grace_end_) : next_timer_;
  }
  /// Whether an UNKNOWN is being held in the start-up grace (nothing decided yet).
  bool in_startup_grace() const noexcept { return !level_ && held_unknown_.has_value(); }

  /// Validates and, if newer than the active table, swaps it in. The error says why not.
  Result<void> offer_table(ControllerTable t);
  const ControllerTable& table() const noexcept { return table_; }
  int combination() const noexcept { return combination_; }
  std::optional<int> level() const noexcept { return level_; }
  uint64_t swaps() const noexcept { return swaps_; }

 private:
  Decision decide(WakeReason why, int64_t now_ns, uint64_t cause_seq);
  ControllerConfig cfg_;
  ControllerTable table_;
  std::optional<int> level_;
  int combination_ = 0;
  std::optional<int64_t> next_timer_;
  uint64_t swaps_ = 0;
  int64_t stale_ns_;
  int64_t grace_end_ = 0;                 // journey ns: end of the start-up grace
  std::optional<uint64_t> held_unknown_;  // cause seq of the newest UNKNOWN held in the grace
  int64_t last_fresh_ = 0;
  int escalated_ = 0;  // escalation steps since the last fresh classification
  uint64_t escalations_ = 0;
};

/// Level as the controller's index: Unknown -> n-1.
int level_index(Level l, const Dimensions& d) noexcept;

}  // namespace safescad::plan
