// The execute stage's logic as plain values (no DDS): plans become per-effector
// commands, and the take-over window is supervised. A driver inattentive for tau
// journey seconds gets a transition demand and the vehicle a minimum-risk manoeuvre
// (speed set-point 0, all alerts on, optical take-over request) until the driver is
// attentive again. While the MRM runs, plans are remembered but do not override it.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/topics.hpp"

namespace safescad::execute {

struct ExecuteConfig {
  Dimensions dims{};                                               // must match the planner's tables
  std::vector<double> speeds_kmh{60.0, 30.0};                      // set-point per speed level (q entries)
  std::vector<std::string> alert_effectors{"acoustic", "haptic"};  // effector of alert i (m entries)
  double takeover_window_s = 15.0;                                 // tau
  /// Fail-safe when the planner is lost (its writer's liveliness lapses: dead or hung):
  /// these alerts (bit layout of Plan.alerts; default all) at this speed level (default
  /// the lowest, q-1) with a transition demand at once, and the MRM if the planner is
  /// still lost after tau.
  int safe_alerts = -1;       // -1: all alerts
  int safe_speed_level = -1;  // -1: q-1
  /// A clean stop: after the planner's stop notice (its last plan, wake STOP), the loss of
  /// its liveliness is a commanded stop, not a fault, for this long (journey s; the stage
  /// applies the 1 s wall-time floor of upstream silences). If no planner is back by then
  /// and execute still runs, the planner counts as lost after all (the safe default).
  double planner_stop_grace_s = 5.0;
};

/// Throws StartupError naming the field when sizes or names do not fit.
void validate(const ExecuteConfig& c);

struct Command {
  uint64_t plan_seq = 0;  // 0: issued by execute itself (MRM start/end)
  uint32_t alerts = 0;
  bool acoustic = false;
  bool haptic = false;
  safescad_msg_Optical optical = safescad_msg_OPTICAL_OFF;
  int speed_level = 0;
  double speed_setpoint_kmh = 0;
  bool transition_demand = false;
  bool mrm = false;
  int64_t origin_wall_ns = 0;  // traced from the sensor sample that caused it
};

/// Whether two commands drive the effectors identically (sequence and origin aside).
bool same_effects(const Command& a, const Command& b) noexcept;

struct PlanInput {
  uint64_t seq = 0;
  int level = 0;
  uint32_t alerts = 0;
  int speed_level = 0;
  int64_t origin_wall_ns = 0;
};

struct Event {
  // PlannerStopped: the planner ended on command (a stop notice, or after the journey's
  // end); not a fault.
  enum Kind { TransitionDemand, MrmStarted, MrmEnded, PlannerLost, PlannerBack, PlannerStopped } kind;
  int64_t at_ns;
};

class Executor {
 public:
  explicit Executor(ExecuteConfig cfg);

  /// A plan arrived; returns the command to publish (none while an MRM overrides).
  std::optional<Command> on_plan(const PlanInput& p, int64_t now_ns);
  /// A classification arrived; returns a command if it ends an MRM.
  std::optional<Command> on_level(Level level, int64_t now_ns, int64_t origin_wall_ns);
  /// Checks the take-over window; returns the MRM command when tau has expired, and the
  /// safe default when a stopped planner is not back within the stop grace.
  std::optional<Command> on_tick(int64_t now_ns);
  /// Journey ns at which on_tick must run next (the end of an open take-over window).
  std::optional<int64_t> next_deadline_ns() const noexcept;
  /// The planner's liveliness lapsed: the safe default (with a transition demand).
  std::optional<Command> on_planner_lost(int64_t now_ns);
  /// The planner's stop notice arrived (its last plan before a commanded stop).
  void on_stop_notice(int64_t now_ns) noexcept { stop_notice_at_ = now_ns; }
  /// Every planner writer's liveliness is gone. A stop, not a fault, when a stop notice came
  /// within planner_stop_grace_s or the journey is over (count_until): recorded as
  /// PlannerStopped, effectors unchanged, and the planner counts as lost only if none is back
  /// within the grace (on_tick). Otherwise on_planner_lost.
  std::optional<Command> on_planner_gone(int64_t now_ns);
  /// Overrides planner_stop_grace_s in ns (the stage applies its wall-time floor).
  void set_stop_grace_ns(int64_t ns) noexcept { stop_grace_ns_ = ns; }
  bool planner_stopped() const noexcept { return planner_stopped_since_.has_value(); }
  /// The planner is alive again: its next plan takes over (an MRM already running stays
  /// until the driver is attentive).
  void on_planner_back(int64_t now_ns);
  bool planner_lost() const noexcept { return planner_lost_since_.has_value(); }

  /// Alerts raised and MRMs are counted only up to this journey time (the end of a
  /// simulated journey; the stage's own reaction to the sensors stopping is not part of it).
  void count_until(int64_t ns) noexcept { count_until_ = ns; }
  bool mrm_active() const noexcept { return mrm_; }
  uint64_t mrm_count() const noexcept { return mrms_; }
  uint64_t alerts_raised() const noexcept { return alerts_raised_; }
  /// How each accepted plan was answered: a command, its effects already in force, or held
  /// (remembered, not applied) while an MRM overrides. Their sum is the plans accepted.
  struct PlanAnswers {
    uint64_t commanded = 0;
    uint64_t in_effect = 0;
    uint64_t held_by_mrm = 0;
  };
  const PlanAnswers& plan_answers() const noexcept { return answers_; }
  const std::vector<Event>& events() const noexcept { return events_; }
  const Command& current() const noexcept { return current_; }

 private:
  Command from_plan(const PlanInput& p) const;
  Command mrm_command(int64_t origin_wall_ns) const;
  void count_raised(uint32_t before, uint32_t after);
  std::optional<int64_t> stop_deadline_ns() const noexcept;
  ExecuteConfig cfg_;
  std::optional<PlanInput> last_plan_;
  std::optional<int64_t> inattentive_since_;
  std::optional<int64_t> planner_lost_since_;
  std::optional<int64_t> stop_notice_at_;
  std::optional<int64_t> planner_stopped_since_;
  int64_t stop_grace_ns_;
  bool mrm_ = false;
  Command current_{};
  uint64_t mrms_ = 0;
  int64_t count_until_ = INT64_MAX;
  int64_t now_ = 0;
  uint64_t alerts_raised_ = 0;
  PlanAnswers answers_;
  std::vector<Event> events_;
};

}  // namespace safescad::execute
