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
  Dimensions dims{};             // the design space this planner serves
  double timer_period_s = 5.0;   // journey seconds between timer wake-ups while not attentive
};

enum class WakeReason { LevelChange, Timer };

struct Decision {
  int level = 0;                 // level acted on (0..n-1)
  int combination = 0;           // next alert/speed combination
  WakeReason wake = WakeReason::LevelChange;
  uint64_t cause_seq = 0;        // Attentiveness seq (0 for timer wake-ups)
};

class Controller {
 public:
  /// Throws StartupError if `initial` is not a valid table for cfg.dims.
  Controller(const ControllerConfig& cfg, ControllerTable initial);

  /// A classification arrived. Unknown counts as the least attentive level. Returns a
  /// decision when the level differs from the last one acted on (or none was seen yet).
  std::optional<Decision> on_level(Level level, int64_t now_ns, uint64_t cause_seq);
  /// Timer wake-up if one is due at now_ns.
  std::optional<Decision> on_timer(int64_t now_ns);
  /// When the next timer wake-up is due (journey ns); empty while attentive or before
  /// the first classification.
  std::optional<int64_t> next_timer_ns() const noexcept { return next_timer_; }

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
};

/// Level as the controller's index: Unknown -> n-1.
int level_index(Level l, const Dimensions& d) noexcept;

}  // namespace safescad::plan
