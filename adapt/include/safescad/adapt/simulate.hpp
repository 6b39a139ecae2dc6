// A simulated closed loop for tests and measurements: a driver who changes level at the
// rates of a (true) spec given the alerts and speed in force, and the planner of the running
// system: it wakes at every level change and, while the level is not attentive, at the timer
// rate theta; after an exponential planning time (rate mu) it applies the controller table
// (attentive: reset to combination 0). Unlike the synthesis model, the driver keeps moving
// while the planner plans (as in the running system), so every second spent in a level under
// a combination is exposure for the estimator. Rewards accrue at the spec's state rates.
#pragma once
#include <array>
#include <cstdint>
#include <functional>

#include "safescad/controller_table.hpp"
#include "safescad/synth/rng.hpp"
#include "safescad/synth/spec.hpp"

namespace safescad::adapt {

class LoopSimulator {
 public:
  /// Called at time t with the new (level, combination) at the start and after every change.
  using Observer = std::function<void(double t, int level, int combination)>;
  LoopSimulator(const synth::Spec& truth, uint64_t seed);
  /// Runs `seconds` more with `table` (whose dimensions must be the spec's).
  void run(const ControllerTable& table, double seconds, const Observer& observe);
  /// Starts a new journey: state (A, 0, planner idle), accrued rewards 0 (time keeps going).
  void new_journey();
  double now() const noexcept { return t_; }
  /// Nuisance, progress (km), risk accrued since the last new_journey().
  const std::array<double, 3>& accrued() const noexcept { return acc_; }
  int level() const noexcept { return level_; }
  int combination() const noexcept { return comb_; }

 private:
  synth::Spec s_;
  synth::Rng rng_;
  double t_ = 0;
  int level_ = 0, comb_ = 0;
  bool active_ = false, announced_ = false;
  std::array<double, 3> acc_{};
};

}  // namespace safescad::adapt
