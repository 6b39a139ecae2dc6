#include "safescad/adapt/simulate.hpp"

#include <stdexcept>

namespace safescad::adapt {

LoopSimulator::LoopSimulator(const synth::Spec& truth, uint64_t seed) : s_(truth), rng_(seed) {
  synth::validate_spec(s_);
}

void LoopSimulator::new_journey() {
  level_ = 0;
  comb_ = 0;
  active_ = false;
  announced_ = false;
  acc_ = {};
}

void LoopSimulator::run(const ControllerTable& table, double seconds, const Observer& observe) {
  if (!(table.dims == s_.dims))
    throw std::invalid_argument("simulate: table " + table.id + " has other dimensions than the spec");
  if (!(seconds >= 0)) throw std::invalid_argument("simulate: seconds must be >= 0");
  const int n = s_.dims.levels;
  const double mu = s_.planning_rate.value, theta = s_.timer_rate.value;
  const double end = t_ + seconds;
  if (!announced_ && observe) observe(t_, level_, comb_);
  announced_ = true;
  for (;;) {
    double driver = 0;
    for (int l = 0; l < n; ++l)
      if (l != level_) driver += s_.driver_rate(level_, l, comb_);
    const double ctrl = active_ ? mu : (level_ != 0 ? theta : 0);
    const double total = driver + ctrl;
    const double dt = total > 0 ? rng_.exponential(total) : end - t_;
    const double step = std::min(dt, end - t_);
    for (int o = 0; o < 3; ++o)
      acc_[static_cast<size_t>(o)] += step * s_.reward(static_cast<synth::Objective>(o), level_, comb_);
    if (t_ + dt >= end) {
      t_ = end;
      return;
    }
    t_ += dt;
    double u = rng_.uniform() * total;
    if (u < driver) {
      int to = -1, last = -1;
      for (int l = 0; l < n && to < 0; ++l) {
        if (l == level_ || s_.driver_rate(level_, l, comb_) <= 0) continue;
        last = l;
        u -= s_.driver_rate(level_, l, comb_);
        if (u < 0) to = l;
      }
      level_ = to >= 0 ? to : last;  // `last`: rounding at the end of the sum
      active_ = true;
    } else if (active_) {
      comb_ = level_ == 0 ? 0 : table.next(level_, comb_);
      active_ = false;
    } else {
      active_ = true;  // timer
      continue;
    }
    if (observe) observe(t_, level_, comb_);
  }
}

}  // namespace safescad::adapt
