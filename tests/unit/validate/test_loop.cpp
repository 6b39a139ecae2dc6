// The in-process loop drives the real stage libraries in journey time: causality and
// timing of a scripted drive, reproducibility, journey accounting, run-time table swaps.
#include <gtest/gtest.h>

#include <cmath>

#include "safescad/validate/loop.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
LoopSetup oracle_setup(double journey_s, double hop_s = 0) {
  LoopSetup s = load_loop_setup("", "oracle", default_table(), journey_s, 1);
  s.delays = LoopDelays::uniform(hop_s);
  return s;
}
struct Seen {
  double t;
  monitor::Command c;
};
}  // namespace

TEST(InProcessLoop, ScriptedDriverGetsTheTablesAnswerAndTheMrmOnTime) {
  // Default table: I at combination 0 -> 5 (acoustic, reduced speed); I at 5 -> 5. A driver
  // inattentive from 30 s gets the alert at 30 s plus four hops, and the MRM at 30 + tau.
  const double hop = 0.01;
  LoopSetup s = oracle_setup(60, hop);
  s.sim.script = monitor::parse_driver_script("0:A,10:S,30:I").value();
  InProcessLoop loop(s, 1);
  std::vector<Seen> seen;
  loop.on_command = [&](double t, const monitor::Command& c) { seen.push_back({t, c}); };
  const JourneyResult r = loop.finish();
  ASSERT_EQ(seen.size(), 4u);
  // First command: attentive at journey start -> alerts off, nominal, four hops after the
  // first sample (monitor -> analyse -> plan -> execute -> monitor).
  EXPECT_NEAR(seen[0].t, 4 * hop, 1e-9);
  EXPECT_EQ(seen[0].c.alerts, 0u);
  EXPECT_EQ(seen[0].c.speed_level, 0);
  // S at 10 s: the default table's S0 is 0 (same alerts and speed), but execute still sends
  // a command: the optical channel switches to the information sign for a driver who is
  // not attentive (the monitor applies alerts, speed and MRM only: nothing changes there).
  EXPECT_NEAR(seen[1].t, 10 + 4 * hop, 1e-9);
  EXPECT_EQ(seen[1].c, seen[0].c);
  // Timer wake-ups at 15, 20, 25 s keep S0 -> 0: no command. I at 30 s: I0 = 5 (acoustic, reduced).
  EXPECT_NEAR(seen[2].t, 30 + 4 * hop, 1e-9);
  EXPECT_EQ(seen[2].c.alerts, 0b10u);
  EXPECT_EQ(seen[2].c.speed_level, 1);
  EXPECT_EQ(seen[2].c.setpoint_kmh, 30.0);
  EXPECT_FALSE(seen[2].c.mrm);
  // The take-over window opens when execute hears the I classification (30 s + 2 hops);
  // the MRM command reaches the monitor one hop after it expires.
  EXPECT_NEAR(seen[3].t, 30 + 2 * hop + 15 + hop, 1e-9);
  EXPECT_TRUE(seen[3].c.mrm);
  EXPECT_EQ(seen[3].c.alerts, 0b11u);
  EXPECT_EQ(r.mrms, 1u);
  EXPECT_EQ(r.transition_demands, 1u);
  EXPECT_EQ(r.samples, 600u);
  EXPECT_DOUBLE_EQ(r.sim_seconds, 60.0);
  // Oracle: every sample reported at its true level.
  EXPECT_EQ(r.confusion.total(), 600u);
  EXPECT_DOUBLE_EQ(r.confusion.accuracy(), 1.0);
  // Nuisance accrues 1/s (acoustic) from the alert until the MRM, then 4/s (both).
  const double alert_on = seen[2].t, mrm_on = seen[3].t;
  EXPECT_NEAR(r.nuisance, (mrm_on - alert_on) * 1 + (60 - mrm_on) * 4, 1e-9);
  EXPECT_NEAR(r.time_in_level_s[0] + r.time_in_level_s[1] + r.time_in_level_s[2], 60.0, 1e-9);
  EXPECT_NEAR(r.time_in_level_s[1], 20.0, 1e-9);
  EXPECT_NEAR(r.time_in_level_s[2], 30.0, 1e-9);
  // Risk: S at nominal for 20 s (1.0/s), I at nominal until the reduced-speed command
  // (8/s), then I at the reduced speed level (2/s; the MRM runs at speed level q-1) to the end.
  EXPECT_NEAR(r.risk, 20 * 1.0 + (alert_on - 30) * 8 + (60 - alert_on) * 2, 1e-9);
  // Progress: 60 km/h until the reduced set-point, then the vehicle's first-order lag.
  EXPECT_LT(r.progress_km, 60 * 60 / 3600.0);
  EXPECT_GT(r.progress_km, 30.04 * 60 / 3600.0 + 15 * 30 / 3600.0);
}

TEST(InProcessLoop, TimerWakesEveryPeriodWhileNotAttentive) {
  LoopSetup s = oracle_setup(40);
  s.sim.script = monitor::parse_driver_script("0:A,10:S").value();
  InProcessLoop loop(s, 1);
  const JourneyResult r = loop.finish();
  // Level changes at 0 and 10 s, then the 5 s timer at 15, 20, ..., 35. The journey is
  // [0, T): the wake-up due at T = 40 s is not part of it (as the sample due at T is not).
  EXPECT_EQ(r.level_wakes, 2u);
  EXPECT_EQ(r.timer_wakes, 5u);
}

TEST(InProcessLoop, ReproducibleAndIndependentOfThreads) {
  const LoopSetup s = oracle_setup(1800, 0.0075);
  const auto one = run_journeys(s, 4, 11, 1);
  const auto two = run_journeys(s, 4, 11, 2);
  ASSERT_EQ(one.size(), 4u);
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].seed, 11 + i);
    EXPECT_EQ(one[i].nuisance, two[i].nuisance);
    EXPECT_EQ(one[i].risk, two[i].risk);
    EXPECT_EQ(one[i].progress_km, two[i].progress_km);
  }
  EXPECT_NE(one[0].risk + one[0].nuisance, one[1].risk + one[1].nuisance);
  // Progress: at most 60 km/h for the whole journey.
  for (const auto& r : one) EXPECT_LE(r.progress_km, 30.0 + 1e-9);
}

TEST(InProcessLoop, RunUntilStepsAndTablesSwapThroughThePlannersPath) {
  const LoopSetup s = oracle_setup(100);
  InProcessLoop loop(s, 3);
  EXPECT_TRUE(loop.run_until(50));
  EXPECT_DOUBLE_EQ(loop.now_s(), 50.0);
  ControllerTable t = default_table();
  auto same = loop.offer_table(t);
  EXPECT_FALSE(same);  // already active
  t.version += 1;
  t.id = "newer";
  t.options.assign(t.options.size(), 7);  // every non-attentive state: both alerts, reduced speed
  seal(t);
  ASSERT_TRUE(loop.offer_table(t));
  EXPECT_EQ(loop.controller().table().id, "newer");
  ControllerTable bad = t;
  bad.version += 1;
  bad.options.pop_back();
  EXPECT_FALSE(loop.offer_table(bad));
  const JourneyResult r = loop.finish();
  EXPECT_EQ(r.table_swaps, 1u);
  EXPECT_FALSE(loop.run_until(200));
}

// A population of drivers: journey i's driver has member i mod M's rates. A member who
// (almost) never leaves A stays attentive all journey; the shipped driver does not.
TEST(InProcessLoop, PopulationDriversHaveTheirMembersRates) {
  LoopSetup s = oracle_setup(3600);
  monitor::DriverRates calm = s.sim.rates;
  for (uint32_t a = 0; a < 4; ++a)
    for (int v = 0; v < 2; ++v) {
      calm.set(a, v, 0, 1, 1e-9);
      calm.set(a, v, 0, 2, 1e-9);
    }
  const std::vector<monitor::DriverRates> members = {calm, s.sim.rates};
  const auto js = run_journeys(s, 6, 1, 2, members);
  const auto plain = run_journeys(s, 6, 1, 2);
  for (size_t i = 0; i < js.size(); ++i) {
    if (i % 2 == 0) {
      EXPECT_EQ(js[i].level_changes, 0u) << i;
      EXPECT_NEAR(js[i].time_in_level_s[0], 3600, 1e-6) << i;
    } else {  // the second member is the setup's own driver: the plain run's journey, bit for bit
      EXPECT_EQ(js[i].level_changes, plain[i].level_changes) << i;
      EXPECT_EQ(js[i].risk, plain[i].risk) << i;
    }
  }
  uint64_t changes = 0;
  for (size_t i = 0; i < plain.size(); i += 2) changes += plain[i].level_changes;
  EXPECT_GT(changes, 0u) << "the shipped driver leaves A within 3 h of journeys";
  monitor::DriverRates bad = s.sim.rates;
  bad.set(0, 0, 0, 1, -1);
  EXPECT_THROW(run_journeys(s, 2, 1, 1, {s.sim.rates, bad}), std::invalid_argument);
}

TEST(InProcessLoop, BadSetupIsRefused) {
  LoopSetup s = oracle_setup(100);
  s.delays.plan_to_execute_s = -1;
  EXPECT_THROW(InProcessLoop(s, 1), std::invalid_argument);
  s = oracle_setup(100);
  s.journey_s = 0;
  EXPECT_THROW(InProcessLoop(s, 1), std::invalid_argument);
  EXPECT_THROW(load_loop_setup("", "nosuch", default_table(), 100, 1), StartupError);
}

TEST(InProcessLoop, ImperfectAnalyserHasOffDiagonalConfusion) {
  const LoopSetup s = load_loop_setup("", "rules", default_table(), 1800, 1);
  const auto rs = run_journeys(s, 2, 5, 2);
  Confusion c(2);
  for (const auto& r : rs) c.merge(r.confusion);
  EXPECT_EQ(c.total(), 2u * 18000u);
  EXPECT_LT(c.accuracy(), 1.0);
  EXPECT_GT(c.accuracy(), 0.5);
}
