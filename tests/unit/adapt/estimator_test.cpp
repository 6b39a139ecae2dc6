// The rate estimator: Gamma quantiles, counting and exposure, speed pooling, bad input, and
// the frequentist behaviour of the 99 % credible intervals on simulated drivers.
#include <gtest/gtest.h>

#include <cmath>

#include "safescad/adapt/estimator.hpp"
#include "safescad/adapt/simulate.hpp"

using namespace safescad;
using namespace safescad::adapt;

namespace {
synth::Spec shipped() { return synth::load_spec_file(synth::default_spec_path()); }
int comb(int alerts, int speed) { return alerts * 2 + speed; }  // default instance: q = 2
}  // namespace

TEST(GammaQuantile, KnownValues) {
  // Gamma(1, rate b) is Exponential(b): q(p) = -ln(1 - p) / b.
  for (double p : {0.005, 0.5, 0.995}) EXPECT_NEAR(gamma_quantile(1, 2, p), -std::log(1 - p) / 2, 1e-12);
  // Gamma(k/2, 1/2) is chi-square with k degrees of freedom (tabulated values).
  EXPECT_NEAR(gamma_quantile(0.5, 0.5, 0.995), 7.879438576, 1e-8);
  EXPECT_NEAR(gamma_quantile(5, 0.5, 0.005), 2.155856481, 1e-8);
  EXPECT_NEAR(gamma_quantile(5, 0.5, 0.995), 25.18817957, 1e-7);
  // Tiny shapes (a weak prior on a rare transition): finite, ordered, in (0, inf).
  const double lo = gamma_quantile(1e-3, 1, 0.005), hi = gamma_quantile(1e-3, 1, 0.995);
  EXPECT_GE(lo, 0);
  EXPECT_LT(lo, hi);
  EXPECT_TRUE(std::isfinite(hi));
  EXPECT_THROW(gamma_quantile(0, 1, 0.5), std::invalid_argument);
  EXPECT_THROW(gamma_quantile(1, -1, 0.5), std::invalid_argument);
  EXPECT_THROW(gamma_quantile(1, 1, 1.0), std::invalid_argument);
}

TEST(RateEstimator, PriorIsTheShippedInstance) {
  const auto s = shipped();
  EstimatorConfig c;
  c.prior_weight_s = 600;
  RateEstimator est(s, c);
  EXPECT_TRUE(est.pooled());                        // the default rates do not depend on speed
  const RateEstimate e = est.estimate(0, 2, 0, 0);  // A -> I, no alert: 1/7200
  EXPECT_DOUBLE_EQ(e.shipped, 1.0 / 7200);
  EXPECT_DOUBLE_EQ(e.shape, 600.0 / 7200);
  EXPECT_DOUBLE_EQ(e.rate, 600);
  EXPECT_DOUBLE_EQ(e.mean, 1.0 / 7200);
  EXPECT_LT(e.lower, e.shipped);
  EXPECT_GT(e.upper, e.shipped);
  // No data: the estimated spec is the shipped one (up to rounding of the text).
  const synth::Spec es = est.estimated_spec("0");
  EXPECT_EQ(es.id, "default-instance+est0");
  for (size_t i = 0; i < s.driver.size(); ++i) EXPECT_NEAR(es.driver[i].value, s.driver[i].value, 1e-15);
}

TEST(RateEstimator, CountsChangesUnderThePreviousCombinationAndExposure) {
  RateEstimator est(shipped(), {});
  est.observe(0, 0, comb(0, 0));
  est.observe(10, 1, comb(0, 0));    // A -> S with no alert after 10 s in A
  est.observe(15, 1, comb(2, 0));    // planner: acoustic (alert bits 10)
  est.observe(20, 0, comb(2, 0));    // S -> A under acoustic
  est.observe(20.5, 0, comb(0, 1));  // reset (speed 1: pooled with speed 0)
  est.advance(30);
  EXPECT_EQ(est.observed_changes(), 2);
  EXPECT_DOUBLE_EQ(est.observed_seconds(), 30);
  const auto as = est.estimate(0, 1, 0, 0);
  EXPECT_EQ(as.n, 1);
  EXPECT_DOUBLE_EQ(as.exposure, 10 + 9.5);  // A under 00 at both speeds (pooled)
  const auto sa = est.estimate(1, 0, 2, 0);
  EXPECT_EQ(sa.n, 1);
  EXPECT_DOUBLE_EQ(sa.exposure, 5);
  EXPECT_EQ(est.estimate(1, 0, 0, 0).n, 0);
  EXPECT_DOUBLE_EQ(est.estimate(1, 0, 0, 0).exposure, 5);
  EXPECT_DOUBLE_EQ(sa.mean, (300 * (1.0 / 20) + 1) / (300 + 5));
  // An interruption: no exposure for the gap, no change counted across it.
  est.observe(40, 2, comb(0, 0));    // A -> I at 40 (A exposure up to 40)
  est.interrupt(50);                 // I exposure 10, then nothing
  est.observe(1000, 0, comb(0, 0));  // next journey starts attentive: not an I -> A change
  est.advance(1010);
  EXPECT_EQ(est.observed_changes(), 3);
  EXPECT_DOUBLE_EQ(est.observed_seconds(), 60);
  EXPECT_EQ(est.estimate(2, 0, 0, 0).n, 0);
  EXPECT_DOUBLE_EQ(est.estimate(2, 0, 0, 0).exposure, 10);
}

TEST(RateEstimator, SeparateSpeeds) {
  EstimatorConfig c;
  c.speeds = SpeedPooling::separate;
  RateEstimator est(shipped(), c);
  EXPECT_FALSE(est.pooled());
  est.observe(0, 0, comb(0, 1));
  est.observe(7, 1, comb(0, 1));
  EXPECT_EQ(est.estimate(0, 1, 0, 1).n, 1);
  EXPECT_DOUBLE_EQ(est.estimate(0, 1, 0, 1).exposure, 7);
  EXPECT_EQ(est.estimate(0, 1, 0, 0).n, 0);
  EXPECT_EQ(est.estimates().size(), 6u * 4 * 2);
}

TEST(RateEstimator, BadInputAndConfigurationRejected) {
  const auto s = shipped();
  EstimatorConfig c;
  c.prior_weight_s = 0;
  try {
    RateEstimator e(s, c);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("prior_weight_s"), std::string::npos) << e.what();
  }
  c = {};
  c.credible_level = 1;
  EXPECT_THROW(RateEstimator(s, c), ConfigError);
  c.credible_level = std::nan("");
  EXPECT_THROW(RateEstimator(s, c), ConfigError);
  DeviationConfig d;
  d.margin = 0.9;
  try {
    validate(d);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("margin"), std::string::npos) << e.what();
  }
  d = {};
  d.min_events = 0;
  EXPECT_THROW(validate(d), ConfigError);
  d = {};
  d.min_exposure_s = -1;
  EXPECT_THROW(validate(d), ConfigError);
  RateEstimator est(s, {});
  est.observe(5, 0, 0);
  EXPECT_THROW(est.observe(4, 0, 0), std::invalid_argument);
  EXPECT_THROW(est.observe(6, 3, 0), std::invalid_argument);
  EXPECT_THROW(est.observe(6, 0, 8), std::invalid_argument);
  EXPECT_THROW(est.estimate(1, 1, 0, 0), std::invalid_argument);
}

namespace {
// Runs the shipped default table for `seconds` with a driver of spec `truth`; returns the estimator.
RateEstimator estimate_driver(const synth::Spec& prior, const synth::Spec& truth, double seconds, uint64_t seed,
                              const EstimatorConfig& c) {
  RateEstimator est(prior, c);
  LoopSimulator sim(truth, seed);
  sim.run(default_table(), seconds, [&](double t, int l, int k) { est.observe(t, l, k); });
  est.advance(sim.now());
  return est;
}
}  // namespace

// Exact calibration: with the true rates drawn from the prior, a 99 % posterior interval
// misses the true rate with probability exactly 1 %, whatever the exposure. 600 drivers x 24
// cells: misses ~ 144 +- 12 if independent; the band [80, 215] is over 5 standard deviations
// (still > 3.5 if correlation between cells doubled the variance).
TEST(RateEstimatorCoverage, CalibratedWhenRatesComeFromThePrior) {
  const auto s = shipped();
  EstimatorConfig c;
  c.prior_weight_s = 600;
  synth::Rng rng(42);
  long checks = 0, misses = 0;
  for (int rep = 0; rep < 600; ++rep) {
    synth::Spec truth = s;
    RateEstimator probe(s, c);
    // One draw per pooled cell (from, to, alerts), used at both speeds.
    for (int f = 0; f < 3; ++f)
      for (int t = 0; t < 3; ++t)
        for (int a = 0; a < 4 && f != t; ++a) {
          const auto e = probe.estimate(f, t, static_cast<uint32_t>(a), 0);
          const double lambda = gamma_quantile(e.shape, e.rate, rng.uniform_open0() * (1 - 1e-12));
          for (int v = 0; v < 2; ++v) truth.driver[static_cast<size_t>(((f * 3 + t) * 4 + a) * 2 + v)].value = lambda;
        }
    const RateEstimator est = estimate_driver(s, truth, 4 * 3600, 1000 + rep, c);
    for (const auto& e : est.estimates()) {
      ++checks;
      const double lambda = truth.driver_rate(e.from, e.to, static_cast<int>(e.alerts) * 2);
      if (lambda < e.lower || lambda > e.upper) ++misses;
    }
  }
  EXPECT_EQ(checks, 600 * 24);
  EXPECT_GE(misses, 80) << "intervals too wide";
  EXPECT_LE(misses, 215) << "intervals too narrow";
  std::printf("calibration: %ld misses in %ld checks (%.3f %%)\n", misses, checks, 100.0 * misses / checks);
}

// Fixed known rates (a driver who differs from the prior: 3x faster into I, recovering at
// half the rate), prior weight 300 s, 1000 drivers x 40 h each: every cell with at least 30
// events is checked. The intervals cover about 99 % (the prior pulls towards the shipped
// rates, by less than a tenth of the interval width with this much data).
TEST(RateEstimatorCoverage, CoversFixedTrueRates) {
  const auto s = shipped();
  synth::Spec truth = s;
  for (int a = 0; a < 8; ++a) {
    truth.driver[static_cast<size_t>((0 * 3 + 2) * 8 + a)].value *= 3;    // A -> I
    truth.driver[static_cast<size_t>((1 * 3 + 2) * 8 + a)].value *= 3;    // S -> I
    truth.driver[static_cast<size_t>((2 * 3 + 0) * 8 + a)].value *= 0.5;  // I -> A
    truth.driver[static_cast<size_t>((2 * 3 + 1) * 8 + a)].value *= 0.5;  // I -> S
  }
  long checks = 0, misses = 0;
  for (int rep = 0; rep < 1000; ++rep) {
    const RateEstimator est = estimate_driver(s, truth, 40 * 3600, 5000 + rep, {});
    for (const auto& e : est.estimates()) {
      if (e.n < 30) continue;
      ++checks;
      const double lambda = truth.driver_rate(e.from, e.to, static_cast<int>(e.alerts) * 2);
      if (lambda < e.lower || lambda > e.upper) ++misses;
    }
  }
  const double p = static_cast<double>(misses) / checks;
  std::printf("fixed rates: %ld misses in %ld checks (%.3f %%)\n", misses, checks, 100.0 * p);
  ASSERT_GT(checks, 5000);
  // Binomial(checks, 0.01): mean +- 5 sd, plus 0.2 % for the prior's pull and discreteness.
  const double sd = std::sqrt(0.01 * 0.99 / checks);
  EXPECT_LE(p, 0.01 + 5 * sd + 0.002);
  EXPECT_GE(p, 0.01 - 5 * sd - 0.002);
}

TEST(RateEstimator, AutomaticPoolingFollowsTheSpec) {
  synth::Spec s = shipped();
  s.driver[static_cast<size_t>(((0 * 3 + 1) * 4 + 0) * 2 + 1)].value *= 2;  // A -> S, no alert, reduced speed
  RateEstimator est(s, {});
  EXPECT_FALSE(est.pooled());
  EXPECT_DOUBLE_EQ(est.estimate(0, 1, 0, 1).shipped, 2.0 / 900);
  EXPECT_DOUBLE_EQ(est.estimate(0, 1, 0, 0).shipped, 1.0 / 900);
}

// The deviation test uses the Gamma CDF; it must decide exactly as comparing the interval's
// quantiles with the reference band does.
TEST(Deviations, CdfDecisionEqualsIntervalDecision) {
  const auto s = shipped();
  synth::Spec truth = s;
  for (auto& x : truth.driver) x.value *= 1.8;
  long flagged = 0, cells = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const RateEstimator est = estimate_driver(s, truth, 20 * 3600, seed, {});
    DeviationConfig c;
    c.min_events = 5;
    const auto dev = deviations(est, c);
    for (const auto& e : est.estimates()) {
      if (e.n < c.min_events && e.exposure < c.min_exposure_s) continue;
      ++cells;
      const bool expect = e.lower > e.shipped * c.margin || e.upper < e.shipped / c.margin;
      bool got = false;
      for (const auto& d : dev)
        if (d.cell.from == e.from && d.cell.to == e.to && d.cell.alerts == e.alerts) {
          got = true;
          EXPECT_DOUBLE_EQ(d.cell.lower, e.lower);
          EXPECT_NEAR(d.ratio, e.mean / e.shipped, 1e-12);
          EXPECT_NE(d.describe(s).find("n " + std::to_string(e.n)), std::string::npos) << d.describe(s);
        }
      EXPECT_EQ(got, expect) << e.from << "->" << e.to << " alerts " << e.alerts;
      flagged += got;
    }
  }
  std::printf("%ld of %ld cells with evidence flagged (all rates x1.8)\n", flagged, cells);
  EXPECT_GT(flagged, 0);
  EXPECT_LT(flagged, cells);
}

// "Too low" needs the counts to say so, not the prior alone: 10 h in A without a change is
// evidence against A->S (1/900: 40 expected, 26.7 at the band's edge r / 1.5) but not against
// A->I (1/7200: 5 expected, 3.3 at the edge, P(0) = 0.036 > 0.005). The posterior alone,
// with the prior's shape w r0 = 0.04 for A->I, put its 99 % interval below r / 1.5 and so
// flagged a matching driver after 10 quiet hours (a dnn-analyser car in docs/adaptation.md).
// After 200 quiet hours A->I is flagged too.
TEST(Deviations, AQuietCellIsTooLowOnlyWhenItsCountsSaySo) {
  const auto s = shipped();
  RateEstimator est(s);
  est.observe(0, 0, comb(0, 0));
  est.advance(36000);
  auto flagged = [&](int from, int to) {
    for (const auto& d : deviations(est, DeviationConfig{}))
      if (d.cell.from == from && d.cell.to == to && d.cell.alerts == 0) return true;
    return false;
  };
  const RateEstimate ai = est.estimate(0, 2, 0, 0);
  ASSERT_EQ(ai.n, 0);
  EXPECT_LT(ai.upper, s.driver_rate(0, 2, comb(0, 0)) / 1.5) << "the posterior alone calls A->I too low";
  EXPECT_TRUE(flagged(0, 1));
  EXPECT_FALSE(flagged(0, 2));
  est.advance(200 * 3600);
  EXPECT_TRUE(flagged(0, 2));
}
