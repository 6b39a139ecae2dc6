#include "safescad/monitor/source.hpp"

#include <algorithm>
#include <cmath>

namespace safescad::monitor {

namespace {
/// Independent, reproducible streams from one seed (splitmix64 finaliser).
uint64_t stream_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

double effective_setpoint(const Command& c) { return c.mrm ? 0.0 : c.setpoint_kmh; }
}  // namespace

SimSource::SimSource(const SimParams& p)
    : p_(p), signals_(p.signals, stream_seed(p.seed, 2)), vehicle_(p.vehicle), account_(p.rewards), cmd_(p.initial) {
  // The driver's CTMC and the signal noise use separate streams: the hidden-level path for
  // a seed and command sequence does not depend on how many signal samples were drawn.
  if (p.script.empty())
    driver_ = std::make_unique<CtmcDriver>(p.rates, stream_seed(p.seed, 1));
  else
    driver_ = std::make_unique<ScriptedDriver>(p.script);
  driver_->set_conditions(0.0, cmd_.alerts, cmd_.speed_level);
  vehicle_.set_setpoint(effective_setpoint(cmd_));
}

DriverTraits SimSource::driver_traits(const SimParams& p) {
  return SignalModel(p.signals, stream_seed(p.seed, 2)).traits();
}

void SimSource::advance_to(double t) {
  while (t > t_s_ || driver_->next_change_s() <= t_s_) {
    const double e = driver_->next_change_s();
    const double seg_end = std::min(e, t);
    if (seg_end > t_s_) {
      const double dt = seg_end - t_s_;
      const double km = vehicle_.advance(dt);
      account_.accrue(dt, driver_->level(), cmd_.alerts, cmd_.speed_level, km);
      t_s_ = seg_end;
    }
    if (e <= t) {
      if (driver_->change()) account_.count_level_change();
    } else {
      break;
    }
  }
}

std::optional<int64_t> SimSource::next_sample_ns() {
  return static_cast<int64_t>(std::llround(static_cast<double>(k_) * 1e9 / p_.rate_hz));
}

Sample SimSource::take_sample() {
  Sample s;
  s.t_ns = *next_sample_ns();
  const double t = ns_to_s(s.t_ns);
  advance_to(t);
  signals_.physiology(driver_->level(), s);
  signals_.vehicle(vehicle_, k_ == 0 ? 0.0 : t - last_sample_s_, s);
  s.truth = driver_->level();
  last_sample_s_ = t;
  ++k_;
  return s;
}

void SimSource::start_at(int64_t t_ns) {
  advance_to(ns_to_s(t_ns));
  while (*next_sample_ns() < t_ns) ++k_;
  last_sample_s_ = ns_to_s(t_ns);
}

void SimSource::on_command(int64_t t_ns, const Command& c) {
  advance_to(ns_to_s(t_ns));
  ++commands_;
  if (c == cmd_) return;
  const bool conditions = c.alerts != cmd_.alerts || c.speed_level != cmd_.speed_level;
  cmd_ = c;
  vehicle_.set_setpoint(effective_setpoint(c));
  if (conditions) driver_->set_conditions(std::max(t_s_, ns_to_s(t_ns)), c.alerts, c.speed_level);
}

nlohmann::json SimSource::stats() const {
  return nlohmann::json{
      {"seed", p_.seed}, {"driver", p_.script.empty() ? "ctmc" : "script"}, {"commands_applied", commands_},
      {"samples", k_},   {"final_level", level_name(driver_->level())},     {"final_speed_kmh", vehicle_.speed_kmh()}};
}

}  // namespace safescad::monitor
