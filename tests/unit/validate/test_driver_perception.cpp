// Per-driver calibration (driver_perception.hpp): a journey seed's driver, driven on the
// calibration script through the loop's own analyser, gives that driver's hold model.
#include <gtest/gtest.h>

#include "safescad/synth/spec.hpp"
#include "safescad/validate/driver_perception.hpp"
#include "safescad/validate/loop.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
const synth::Spec& spec() {
  static const synth::Spec s = synth::load_spec_file(synth::default_spec_path());
  return s;
}
CalibrationSettings quick() {
  CalibrationSettings c;
  c.segment_s = 30;
  c.rounds = 2;
  return c;
}
}  // namespace

TEST(DriverCalibration, OracleIsPerfectWithoutLag) {
  const LoopSetup s = load_loop_setup("", "oracle", default_table(), 600, 1);
  const DriverCalibration c = calibrate_driver(s, spec(), 3, quick());
  ASSERT_EQ(c.counts.size(), 2u);
  for (int v = 0; v < 2; ++v) {
    for (int l = 0; l < 3; ++l)
      for (int r = 0; r < 4; ++r)
        if (l == r)
          EXPECT_GT(c.counts[v][l][r], 0u) << v << l;
        else
          EXPECT_EQ(c.counts[v][l][r], 0u) << v << l << r;
    // 6 changes per round, every one to a different report; the oracle publishes the new
    // level with the first sample after it (t = 0 of the segment), counted as one period.
    EXPECT_EQ(c.lag_n[v], 12u);
    EXPECT_DOUBLE_EQ(c.lag_mean_s[v], 0.1);  // one sample period at 10 Hz: the floor
    EXPECT_DOUBLE_EQ(c.model.redraw_rate(3, v, 0), 10.0);
    EXPECT_EQ(c.two_level[v], 4u);  // A -> I and I -> A, twice
    EXPECT_EQ(c.two_level_via_middle[v], 0u) << "the oracle jumps";
  }
  // Mixed model of the oracle: fraction 0 (every two-level change jumps), one redraw each.
  CalibrationSettings st = quick();
  st.step = st.measured_step_fraction = true;
  const DriverCalibration m = calibrate_driver(s, spec(), 3, st);
  EXPECT_DOUBLE_EQ(m.model.step_fraction_at(0), 0.0);
  EXPECT_DOUBLE_EQ(m.model.step_fraction_at(1), 0.0);
  EXPECT_EQ(m.steps[2], 4u);  // towards I: S->I and A->I, twice, one redraw each
  EXPECT_TRUE(c.model.identity(3));
  EXPECT_TRUE(c.model.hold_on_change);
}

TEST(DriverCalibration, RulesAnalyserLagsByItsWindowAndIsReproducible) {
  const LoopSetup s = load_loop_setup("", "rules", default_table(), 600, 1);
  const DriverCalibration a = calibrate_driver(s, spec(), 8, quick());
  const DriverCalibration b = calibrate_driver(s, spec(), 8, quick());
  EXPECT_EQ(a.counts, b.counts);
  // The rules analyser's 3 s window: the new level is published 1-3 s after a change.
  EXPECT_GT(a.lag_mean_s[0], 1.0);
  EXPECT_LT(a.lag_mean_s[0], 3.5);
  EXPECT_NEAR(a.model.redraw_rate(3, 0, 1), 1.0 / a.lag_mean_s[0], 1e-12);
  // Another seed is another driver with its own noise: the rules analyser is right in steady
  // state for both, but its lags differ.
  const DriverCalibration c = calibrate_driver(s, spec(), 9, quick());
  EXPECT_NE(a.lag_mean_s, c.lag_mean_s);
  // Results in seed order, independent of the thread count.
  const auto many = calibrate_drivers(s, spec(), 8, 2, quick(), 2);
  ASSERT_EQ(many.size(), 2u);
  EXPECT_EQ(many[0].counts, a.counts);
  EXPECT_EQ(many[1].counts, c.counts);
  EXPECT_EQ(many[1].lag_mean_s, c.lag_mean_s);
}

TEST(DriverCalibration, StepModelCountsTwoStepsForATwoLevelChange) {
  // The script A S I S A I A per round has, towards A: S->A (1 step) and I->A (2 steps);
  // towards S: A->S and I->S (1 each); towards I: S->I (1) and A->I (2). The rules analyser
  // reports each level correctly in steady state, so with 2 rounds: 6, 4 and 6 steps.
  const LoopSetup s = load_loop_setup("", "rules", default_table(), 600, 1);
  CalibrationSettings st = quick();
  st.step = true;
  const DriverCalibration c = calibrate_driver(s, spec(), 8, st);
  EXPECT_TRUE(c.model.step_on_change);
  for (int v = 0; v < 2; ++v) {
    EXPECT_EQ(c.steps[v * 3 + 0], 6u);
    EXPECT_EQ(c.steps[v * 3 + 1], 4u);
    EXPECT_EQ(c.steps[v * 3 + 2], 6u);
    for (int l = 0; l < 3; ++l)
      EXPECT_NEAR(c.model.redraw_rate(3, v, l), static_cast<double>(c.steps[v * 3 + l]) / c.step_time_s[v * 3 + l],
                  1e-12);
  }
  // The rules analyser publishes A -> I as A -> S -> I (its window passes through S).
  EXPECT_EQ(c.two_level[0], 4u);
  EXPECT_EQ(c.two_level_via_middle[0], 4u);
  // Mixed: the rules analyser always passes the middle level, so its fraction is 1 and the
  // steps are those of the step model.
  st.measured_step_fraction = true;
  const DriverCalibration mx = calibrate_driver(s, spec(), 8, st);
  ASSERT_EQ(mx.model.step_fraction.size(), 2u);
  EXPECT_DOUBLE_EQ(mx.model.step_fraction_at(0), 1.0);
  EXPECT_EQ(mx.steps, c.steps);
  // Same drive, hold model: one rate per speed, and the same counts.
  const DriverCalibration h = calibrate_driver(s, spec(), 8, quick());
  EXPECT_FALSE(h.model.step_on_change);
  EXPECT_EQ(h.counts, c.counts);
}

TEST(DriverCalibration, BadSettingsAreRefused) {
  const LoopSetup s = load_loop_setup("", "oracle", default_table(), 600, 1);
  CalibrationSettings c = quick();
  c.segment_s = 0;
  EXPECT_THROW(calibrate_driver(s, spec(), 1, c), std::invalid_argument);
  c = quick();
  c.rounds = 0;
  EXPECT_THROW(calibrate_driver(s, spec(), 1, c), std::invalid_argument);
}
