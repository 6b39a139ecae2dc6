#include "safescad/execute/executor.hpp"

#include <bit>

#include "safescad/clock.hpp"
#include "safescad/result.hpp"

namespace safescad::execute {

void validate(const ExecuteConfig& c) {
  if (auto r = validate_dimensions(c.dims); !r) throw StartupError("execute [dimensions]: " + r.error().message);
  if (static_cast<int>(c.speeds_kmh.size()) != c.dims.speeds)
    throw StartupError("execute speeds_kmh has " + std::to_string(c.speeds_kmh.size()) +
                       " entries, expected q = " + std::to_string(c.dims.speeds));
  for (double v : c.speeds_kmh)
    if (!(v >= 0 && v <= 300))
      throw StartupError("execute speeds_kmh: " + std::to_string(v) + " is not in 0..300 km/h");
  if (static_cast<int>(c.alert_effectors.size()) != c.dims.alerts)
    throw StartupError("execute alert_effectors has " + std::to_string(c.alert_effectors.size()) +
                       " entries, expected m = " + std::to_string(c.dims.alerts));
  for (const auto& e : c.alert_effectors)
    if (e != "acoustic" && e != "haptic" && e != "optical")
      throw StartupError("execute alert_effectors: unknown effector '" + e + "' (acoustic, haptic, optical)");
  if (!(c.takeover_window_s > 0)) throw StartupError("execute takeover_window_s must be > 0");
  if (c.safe_alerts < -1 || c.safe_alerts >= (1 << c.dims.alerts))
    throw StartupError("execute safe_alerts = " + std::to_string(c.safe_alerts) + " is not an alert bit set (0.." +
                       std::to_string((1 << c.dims.alerts) - 1) + ", or -1 for all)");
  if (c.safe_speed_level < -1 || c.safe_speed_level >= c.dims.speeds)
    throw StartupError("execute safe_speed_level = " + std::to_string(c.safe_speed_level) + " is not a speed level");
  if (!(c.planner_stop_grace_s > 0)) throw StartupError("execute planner_stop_grace_s must be > 0");
}

bool same_effects(const Command& a, const Command& b) noexcept {
  return a.alerts == b.alerts && a.acoustic == b.acoustic && a.haptic == b.haptic && a.optical == b.optical &&
         a.speed_level == b.speed_level && a.speed_setpoint_kmh == b.speed_setpoint_kmh &&
         a.transition_demand == b.transition_demand && a.mrm == b.mrm;
}

Executor::Executor(ExecuteConfig cfg) : cfg_(std::move(cfg)) {
  validate(cfg_);
  stop_grace_ns_ = seconds_to_ns(cfg_.planner_stop_grace_s);
  // Nothing commanded yet: the first plan always produces a command.
  current_.speed_setpoint_kmh = -1;
}

Command Executor::from_plan(const PlanInput& p) const {
  Command c;
  c.plan_seq = p.seq;
  c.alerts = p.alerts;
  c.speed_level = p.speed_level;
  c.speed_setpoint_kmh = cfg_.speeds_kmh[static_cast<size_t>(p.speed_level)];
  bool optical_alert = false;
  for (int i = 0; i < cfg_.dims.alerts; ++i) {
    if (!alert_on(p.alerts, i, cfg_.dims)) continue;
    const std::string& e = cfg_.alert_effectors[static_cast<size_t>(i)];
    c.acoustic |= e == "acoustic";
    c.haptic |= e == "haptic";
    optical_alert |= e == "optical";
  }
  // The optical channel always shows the state: a warning while any alert is on, an
  // information sign while the driver is not fully attentive.
  if (optical_alert || p.alerts != 0)
    c.optical = safescad_msg_OPTICAL_WARNING;
  else if (p.level != 0)
    c.optical = safescad_msg_OPTICAL_INFO;
  c.origin_wall_ns = p.origin_wall_ns;
  return c;
}

Command Executor::mrm_command(int64_t origin_wall_ns) const {
  Command c;
  c.alerts = (1u << cfg_.dims.alerts) - 1;
  c.acoustic = c.haptic = true;
  c.optical = safescad_msg_OPTICAL_TAKEOVER;
  c.speed_level = cfg_.dims.speeds - 1;
  c.speed_setpoint_kmh = 0;
  c.transition_demand = true;
  c.mrm = true;
  c.origin_wall_ns = origin_wall_ns;
  return c;
}

void Executor::count_raised(uint32_t before, uint32_t after) {
  if (now_ > count_until_) return;
  alerts_raised_ += static_cast<uint64_t>(std::popcount(after & ~before));
}

std::optional<Command> Executor::on_plan(const PlanInput& p, int64_t now_ns) {
  now_ = now_ns;
  if (p.speed_level < 0 || p.speed_level >= cfg_.dims.speeds || p.alerts >= (1u << cfg_.dims.alerts))
    return std::nullopt;  // the caller counts it as rejected
  last_plan_ = p;
  on_planner_back(now_ns);  // a plan is the best sign of life
  // An inattentive plan also opens the take-over window, in case classifications are
  // late or missing. It never closes it: under loss a plan can arrive after a newer
  // classification, and only classifications say the driver has improved.
  if ((p.level == static_cast<int>(Level::Inattentive) || p.level == static_cast<int>(Level::Unknown)) &&
      !inattentive_since_)
    inattentive_since_ = now_ns;
  if (mrm_) {
    ++answers_.held_by_mrm;
    return std::nullopt;
  }
  Command c = from_plan(p);
  // Effectors get a command only when something changes: a timer wake-up that keeps the
  // combination (or a restarted planner re-deciding the same) is not a new command.
  if (same_effects(c, current_)) {
    ++answers_.in_effect;
    return std::nullopt;
  }
  ++answers_.commanded;
  count_raised(current_.alerts, c.alerts);
  current_ = c;
  return c;
}

std::optional<Command> Executor::on_level(Level level, int64_t now_ns, int64_t origin_wall_ns) {
  const bool inattentive = level == Level::Inattentive || level == Level::Unknown;
  if (inattentive) {
    if (!inattentive_since_) inattentive_since_ = now_ns;
    return std::nullopt;
  }
  inattentive_since_.reset();
  if (mrm_ && level == Level::Attentive) {
    // The driver took over: end the manoeuvre with what the planner does for an attentive
    // driver (alerts off, nominal speed); its own plan for the new level follows.
    mrm_ = false;
    events_.push_back({Event::MrmEnded, now_ns});
    Command c = from_plan(PlanInput{0, 0, 0, 0, origin_wall_ns});
    current_ = c;
    return c;
  }
  return std::nullopt;
}

std::optional<int64_t> Executor::next_deadline_ns() const noexcept {
  if (mrm_) return std::nullopt;
  std::optional<int64_t> due;
  if (inattentive_since_) due = *inattentive_since_ + seconds_to_ns(cfg_.takeover_window_s);
  if (planner_lost_since_) {
    const int64_t d = *planner_lost_since_ + seconds_to_ns(cfg_.takeover_window_s);
    due = due ? std::min(*due, d) : d;
  }
  if (auto d = stop_deadline_ns()) due = due ? std::min(*due, *d) : *d;
  // After the journey's end the vehicle is no longer driven by the loop: no transition
  // demand or MRM for what the stages do while they are being stopped (the analyser's
  // UNKNOWN once the monitor has gone).
  if (due && *due > count_until_) return std::nullopt;
  return due;
}

std::optional<int64_t> Executor::stop_deadline_ns() const noexcept {
  if (!planner_stopped_since_) return std::nullopt;
  const int64_t d = *planner_stopped_since_ + stop_grace_ns_;
  // After the journey's end the vehicle is no longer driven by the loop: nothing to make safe.
  if (d > count_until_) return std::nullopt;
  return d;
}

std::optional<Command> Executor::on_planner_gone(int64_t now_ns) {
  now_ = now_ns;
  if (planner_lost_since_ || planner_stopped_since_) return std::nullopt;
  const bool noticed = stop_notice_at_ && now_ns - *stop_notice_at_ <= stop_grace_ns_;
  if (noticed || now_ns > count_until_) {
    planner_stopped_since_ = now_ns;
    events_.push_back({Event::PlannerStopped, now_ns});
    return std::nullopt;
  }
  return on_planner_lost(now_ns);
}

std::optional<Command> Executor::on_planner_lost(int64_t now_ns) {
  now_ = now_ns;
  if (planner_lost_since_) return std::nullopt;
  planner_lost_since_ = now_ns;
  events_.push_back({Event::PlannerLost, now_ns});
  if (mrm_) return std::nullopt;
  PlanInput safe;
  safe.level = 2;  // shown as not attentive
  safe.alerts = cfg_.safe_alerts < 0 ? (1u << cfg_.dims.alerts) - 1 : static_cast<uint32_t>(cfg_.safe_alerts);
  safe.speed_level = cfg_.safe_speed_level < 0 ? cfg_.dims.speeds - 1 : cfg_.safe_speed_level;
  Command c = from_plan(safe);
  c.plan_seq = 0;
  c.transition_demand = true;
  c.optical = safescad_msg_OPTICAL_TAKEOVER;
  events_.push_back({Event::TransitionDemand, now_ns});
  count_raised(current_.alerts, c.alerts);
  current_ = c;
  return c;
}

void Executor::on_planner_back(int64_t now_ns) {
  stop_notice_at_.reset();
  if (planner_stopped_since_) {
    planner_stopped_since_.reset();
    events_.push_back({Event::PlannerBack, now_ns});
  }
  if (!planner_lost_since_) return;
  planner_lost_since_.reset();
  events_.push_back({Event::PlannerBack, now_ns});
}

std::optional<Command> Executor::on_tick(int64_t now_ns) {
  // A stopped planner that is not back within the grace, mid-journey: lost after all.
  if (auto d = stop_deadline_ns(); d && now_ns >= *d) {
    planner_stopped_since_.reset();
    stop_notice_at_.reset();
    return on_planner_lost(now_ns);
  }
  const auto due = next_deadline_ns();
  if (!due || now_ns < *due) return std::nullopt;
  mrm_ = true;
  now_ = now_ns;
  if (now_ns <= count_until_) ++mrms_;
  if (!planner_lost_since_) events_.push_back({Event::TransitionDemand, now_ns});
  events_.push_back({Event::MrmStarted, now_ns});
  Command c = mrm_command(0);
  count_raised(current_.alerts, c.alerts);
  current_ = c;
  return c;
}

}  // namespace safescad::execute
