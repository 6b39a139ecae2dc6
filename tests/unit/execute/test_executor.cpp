// Requirement (issue 2): execute maps plans to acoustic, haptic, optical and speed
// commands and supervises the take-over window: level I for tau -> transition demand ->
// MRM (speed to 0), recorded as an event; the driver taking over ends it.
#include <gtest/gtest.h>

#include "safescad/clock.hpp"
#include "safescad/execute/config.hpp"
#include "safescad/execute/executor.hpp"

using namespace safescad;
using namespace safescad::execute;

namespace {
constexpr int64_t s = 1'000'000'000;
PlanInput plan(uint64_t seq, int level, uint32_t alerts, int speed) { return PlanInput{seq, level, alerts, speed, 0}; }
}  // namespace

TEST(Executor, MapsAlertBitsToEffectorsAndSpeedLevels) {
  Executor ex(ExecuteConfig{});
  auto c = ex.on_plan(plan(1, 1, 0b10, 0), 0);  // acoustic, nominal
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->acoustic);
  EXPECT_FALSE(c->haptic);
  EXPECT_EQ(c->optical, safescad_msg_OPTICAL_WARNING);
  EXPECT_DOUBLE_EQ(c->speed_setpoint_kmh, 60.0);
  EXPECT_EQ(c->plan_seq, 1u);
  c = ex.on_plan(plan(2, 2, 0b01, 1), 1 * s);  // haptic, reduced
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->acoustic);
  EXPECT_TRUE(c->haptic);
  EXPECT_DOUBLE_EQ(c->speed_setpoint_kmh, 30.0);
  c = ex.on_plan(plan(3, 1, 0, 0), 2 * s);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->optical, safescad_msg_OPTICAL_INFO);  // no alert, driver not attentive
  c = ex.on_plan(plan(4, 0, 0, 0), 3 * s);
  EXPECT_EQ(c->optical, safescad_msg_OPTICAL_OFF);
  EXPECT_EQ(ex.alerts_raised(), 2u);  // acoustic once, haptic once
}

TEST(Executor, InattentiveForTauStartsMrm) {
  Executor ex(ExecuteConfig{});
  ex.on_level(Level::Inattentive, 10 * s, 0);
  ASSERT_TRUE(ex.next_deadline_ns());
  EXPECT_EQ(*ex.next_deadline_ns(), 25 * s);
  EXPECT_FALSE(ex.on_tick(24 * s));
  auto c = ex.on_tick(25 * s);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->mrm);
  EXPECT_TRUE(c->transition_demand);
  EXPECT_DOUBLE_EQ(c->speed_setpoint_kmh, 0.0);
  EXPECT_EQ(c->optical, safescad_msg_OPTICAL_TAKEOVER);
  EXPECT_EQ(ex.mrm_count(), 1u);
  ASSERT_EQ(ex.events().size(), 2u);
  EXPECT_EQ(ex.events()[0].kind, Event::TransitionDemand);
  EXPECT_EQ(ex.events()[1].kind, Event::MrmStarted);
  // Plans do not override a running MRM.
  EXPECT_FALSE(ex.on_plan(plan(5, 2, 0b11, 1), 26 * s));
  EXPECT_TRUE(ex.current().mrm);
  // The driver takes over.
  c = ex.on_level(Level::Attentive, 30 * s, 0);
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->mrm);
  EXPECT_DOUBLE_EQ(c->speed_setpoint_kmh, 60.0);
  EXPECT_EQ(c->alerts, 0u);
  EXPECT_EQ(ex.events().back().kind, Event::MrmEnded);
}

TEST(Executor, ImprovingWithinTauCancelsTheWindow) {
  Executor ex(ExecuteConfig{});
  ex.on_level(Level::Inattentive, 0, 0);
  ex.on_level(Level::Semi, 14 * s, 0);
  EXPECT_FALSE(ex.next_deadline_ns());
  EXPECT_FALSE(ex.on_tick(100 * s));
  ex.on_level(Level::Inattentive, 101 * s, 0);
  EXPECT_EQ(*ex.next_deadline_ns(), 116 * s);  // a fresh window
  EXPECT_EQ(ex.mrm_count(), 0u);
}

TEST(Executor, UnknownLevelCountsAsInattentive) {
  Executor ex(ExecuteConfig{});
  ex.on_level(Level::Unknown, 0, 0);
  EXPECT_TRUE(ex.on_tick(15 * s));
}

TEST(Executor, PlanLevelAlsoOpensTheWindow) {
  Executor ex(ExecuteConfig{});
  ex.on_plan(plan(1, 2, 0b11, 1), 3 * s);
  ASSERT_TRUE(ex.next_deadline_ns());
  EXPECT_EQ(*ex.next_deadline_ns(), 18 * s);
}

TEST(Executor, RejectsPlansOutsideDimensions) {
  Executor ex(ExecuteConfig{});
  EXPECT_FALSE(ex.on_plan(plan(1, 1, 0b100, 0), 0));
  EXPECT_FALSE(ex.on_plan(plan(2, 1, 0, 2), 0));
}

TEST(ExecuteConfig, ValidatesSizesAndNames) {
  ExecuteConfig c;
  c.speeds_kmh = {60};
  EXPECT_THROW(validate(c), StartupError);
  c = ExecuteConfig{};
  c.alert_effectors = {"acoustic", "horn"};
  EXPECT_THROW(validate(c), StartupError);
  c = ExecuteConfig{};
  c.speeds_kmh = {60, -5};
  EXPECT_THROW(validate(c), StartupError);
  EXPECT_NO_THROW(load_execute_config(SAFESCAD_SOURCE_DIR "/deploy/config/execute.toml"));
}

TEST(Executor, SameEffectsAreNotCommandedTwice) {
  Executor ex(ExecuteConfig{});
  EXPECT_TRUE(ex.on_plan(plan(1, 1, 0b10, 0), 0));
  EXPECT_FALSE(ex.on_plan(plan(2, 1, 0b10, 0), 5 * s));  // timer wake-up, same combination
  EXPECT_TRUE(ex.on_plan(plan(3, 1, 0b11, 0), 10 * s));
  EXPECT_EQ(ex.alerts_raised(), 2u);
  EXPECT_FALSE(ex.on_plan(plan(4, 1, 0b11, 0), 11 * s));  // a timer wake-up keeping the combination
  EXPECT_EQ(ex.plan_answers().commanded, 2u);
  EXPECT_EQ(ex.plan_answers().in_effect, 2u);
  EXPECT_EQ(ex.plan_answers().held_by_mrm, 0u);
}

// Requirement (issue 5): a lost planner -> safe default (alerts on, reduced speed) and
// the take-over sequence: transition demand at once, MRM if still lost after tau.
TEST(Executor, LostPlannerGivesSafeDefaultThenMrm) {
  Executor ex(ExecuteConfig{});
  ex.on_plan(plan(1, 0, 0, 0), 0);
  auto c = ex.on_planner_lost(10 * s);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->acoustic);
  EXPECT_TRUE(c->haptic);
  EXPECT_EQ(c->speed_level, 1);
  EXPECT_DOUBLE_EQ(c->speed_setpoint_kmh, 30.0);
  EXPECT_TRUE(c->transition_demand);
  EXPECT_FALSE(c->mrm);
  EXPECT_FALSE(ex.on_planner_lost(11 * s));  // debounced
  ASSERT_TRUE(ex.next_deadline_ns());
  EXPECT_EQ(*ex.next_deadline_ns(), 25 * s);
  c = ex.on_tick(25 * s);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->mrm);
  EXPECT_FALSE(ex.on_plan(plan(2, 2, 0b11, 1), 26 * s));  // remembered, the MRM overrides
  EXPECT_EQ(ex.plan_answers().held_by_mrm, 1u);
}

TEST(Executor, PlannerBackBeforeTauCancelsTheSequence) {
  Executor ex(ExecuteConfig{});
  ex.on_planner_lost(0);
  auto c = ex.on_plan(plan(1, 0, 0, 0), 3 * s);
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->transition_demand);
  EXPECT_DOUBLE_EQ(c->speed_setpoint_kmh, 60.0);
  EXPECT_FALSE(ex.planner_lost());
  EXPECT_FALSE(ex.next_deadline_ns());
  EXPECT_FALSE(ex.on_tick(100 * s));
  EXPECT_EQ(ex.mrm_count(), 0u);
}

namespace {
size_t count_events(const Executor& ex, Event::Kind k) {
  size_t n = 0;
  for (const auto& e : ex.events()) n += e.kind == k;
  return n;
}
}  // namespace

// Requirement (issue 15): a clean stop is not a fault. After the planner's stop notice, the
// end of its liveliness changes nothing on the effectors and records PlannerStopped, with no
// transition demand.
TEST(Executor, StopNoticeThenPlannerGoneIsACleanStop) {
  Executor ex(ExecuteConfig{});
  ex.on_plan(plan(1, 1, 0b10, 0), 0);
  const Command before = ex.current();
  ex.on_stop_notice(10 * s);
  EXPECT_FALSE(ex.on_planner_gone(10 * s + 1));
  EXPECT_TRUE(ex.planner_stopped());
  EXPECT_FALSE(ex.planner_lost());
  EXPECT_TRUE(same_effects(ex.current(), before));
  EXPECT_EQ(count_events(ex, Event::PlannerStopped), 1u);
  EXPECT_EQ(count_events(ex, Event::PlannerLost), 0u);
  EXPECT_EQ(count_events(ex, Event::TransitionDemand), 0u);
  EXPECT_FALSE(ex.on_planner_gone(10 * s + 2));  // debounced
  // A planner back within the grace (a restart) simply takes over again.
  EXPECT_FALSE(ex.on_tick(12 * s));
  ex.on_plan(plan(2, 1, 0b10, 0), 13 * s);
  EXPECT_FALSE(ex.planner_stopped());
  EXPECT_FALSE(ex.next_deadline_ns());
  EXPECT_FALSE(ex.on_tick(100 * s));
  EXPECT_EQ(count_events(ex, Event::PlannerLost), 0u);
}

// ... but a planner stopped on command mid-journey that does not come back within the grace
// leaves the vehicle without a planner: lost after all, with the safe default.
TEST(Executor, StoppedPlannerNotBackWithinTheGraceIsLost) {
  ExecuteConfig cfg;
  cfg.planner_stop_grace_s = 5.0;
  Executor ex(cfg);
  ex.count_until(1000 * s);
  ex.on_plan(plan(1, 0, 0, 0), 0);
  ex.on_stop_notice(10 * s);
  EXPECT_FALSE(ex.on_planner_gone(10 * s));
  ASSERT_TRUE(ex.next_deadline_ns());
  EXPECT_EQ(*ex.next_deadline_ns(), 15 * s);
  EXPECT_FALSE(ex.on_tick(15 * s - 1));
  auto c = ex.on_tick(15 * s);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->transition_demand);
  EXPECT_FALSE(c->mrm);
  EXPECT_TRUE(ex.planner_lost());
  EXPECT_FALSE(ex.planner_stopped());
  EXPECT_EQ(count_events(ex, Event::PlannerLost), 1u);
  EXPECT_EQ(*ex.next_deadline_ns(), 30 * s);  // and the MRM after tau, as for any loss
}

// Without a notice the loss is a fault, unless the journey is over; a notice older than the
// grace does not excuse a later loss (e.g. of a second, redundant planner).
TEST(Executor, PlannerGoneWithoutNoticeIsAFaultExceptAfterTheJourney) {
  Executor ex(ExecuteConfig{});
  ex.count_until(100 * s);
  EXPECT_TRUE(ex.on_planner_gone(50 * s));
  EXPECT_EQ(count_events(ex, Event::PlannerLost), 1u);

  Executor late(ExecuteConfig{});
  late.count_until(100 * s);
  EXPECT_FALSE(late.on_planner_gone(100 * s + 1));
  EXPECT_TRUE(late.planner_stopped());
  EXPECT_FALSE(late.next_deadline_ns());  // nothing to make safe after the journey
  EXPECT_FALSE(late.on_tick(200 * s));
  EXPECT_EQ(count_events(late, Event::PlannerLost), 0u);
  EXPECT_EQ(count_events(late, Event::TransitionDemand), 0u);

  Executor stale(ExecuteConfig{});  // grace 5 s
  stale.on_stop_notice(10 * s);
  EXPECT_TRUE(stale.on_planner_gone(16 * s));
  EXPECT_TRUE(stale.planner_lost());
}

// Requirement (issue 15): a clean end. The stages stopping after the journey (the monitor
// first, so the analyser reports UNKNOWN) start no take-over window that runs out.
TEST(Executor, NoTransitionDemandOrMrmAfterTheJourneysEnd) {
  Executor ex(ExecuteConfig{});  // tau 15 s
  ex.count_until(100 * s);
  ex.on_plan(plan(1, 0, 0, 0), 0);
  ex.on_level(Level::Unknown, 99 * s, 0);  // the window would close at 114 s, after the end
  EXPECT_FALSE(ex.next_deadline_ns());
  EXPECT_FALSE(ex.on_tick(120 * s));
  EXPECT_EQ(count_events(ex, Event::TransitionDemand), 0u);
  EXPECT_EQ(count_events(ex, Event::MrmStarted), 0u);
  // Within the journey the window runs as always.
  Executor in(ExecuteConfig{});
  in.count_until(100 * s);
  in.on_level(Level::Inattentive, 10 * s, 0);
  ASSERT_TRUE(in.next_deadline_ns());
  EXPECT_TRUE(in.on_tick(25 * s));
}

TEST(ExecuteConfig, RejectsBadSafeDefaults) {
  ExecuteConfig c;
  c.safe_alerts = 4;
  EXPECT_THROW(validate(c), StartupError);
  c = ExecuteConfig{};
  c.safe_speed_level = 2;
  EXPECT_THROW(validate(c), StartupError);
  c = ExecuteConfig{};
  c.planner_stop_grace_s = 0;
  EXPECT_THROW(validate(c), StartupError);
}

TEST(Executor, CountsOnlyWithinTheJourney) {
  Executor ex(ExecuteConfig{});
  ex.count_until(20 * s);
  ex.on_plan(plan(1, 1, 0b10, 0), 10 * s);
  ex.on_plan(plan(2, 2, 0b11, 1), 25 * s);  // haptic raised after the end: not counted
  EXPECT_EQ(ex.alerts_raised(), 1u);
  ex.on_level(Level::Inattentive, 25 * s, 0);
  // Issue 15 (a clean end): after the journey nothing is driven by the loop, so a take-over
  // window opened while the stages stop never runs out into an MRM (it used to, uncounted).
  EXPECT_FALSE(ex.next_deadline_ns());
  EXPECT_FALSE(ex.on_tick(40 * s));
  EXPECT_EQ(ex.mrm_count(), 0u);
  EXPECT_TRUE(ex.events().empty());
}

TEST(Executor, ALatePlanDoesNotResetTheTakeoverWindow) {
  Executor ex(ExecuteConfig{});
  ex.on_level(Level::Inattentive, 40 * s, 0);
  ex.on_plan(plan(7, 1, 0b10, 0), 41 * s);  // decided for S before the driver became I
  ASSERT_TRUE(ex.next_deadline_ns());
  EXPECT_EQ(*ex.next_deadline_ns(), 55 * s);
}
