// Evaluation: closed forms on a chain solved by hand, the deviation and uniformisation
// methods agreeing on the default instance, Monte Carlo confidence intervals, bounds.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <Eigen/Dense>

#include "safescad/synth/evaluate.hpp"
#include "safescad/synth/rng.hpp"

using namespace safescad::synth;

namespace {
const DesignSpace& ds() {
  static const DesignSpace d(load_spec_file(default_spec_path()));
  return d;
}
Number num(double v) { return Number{v, std::to_string(v)}; }

// n = 2 (A, I), m = 0, q = 1: four states A-idle, A-active, I-idle, I-active.
Spec two_level(double a, double b, double mu, double theta, double T) {
  Spec s;
  s.id = "two-level";
  s.dims = safescad::Dimensions{2, 0, 1};
  s.level_names = {"A", "I"};
  s.speed_names = {"only"};
  s.journey_length = num(T);
  s.planning_rate = num(mu);
  s.timer_rate = num(theta);
  s.driver = {num(0), num(a), num(b), num(0)};  // (from*n+to)
  s.nuisance = {num(0.5)};
  s.progress = {num(1.0 / 60)};
  s.risk = {num(0), num(1)};
  s.risk_mrm = num(0);
  return s;
}

double rel(double x, double y) { return std::abs(x - y) / std::max(std::abs(y), 1e-300); }
}  // namespace

TEST(Evaluate, ClosedFormTwoLevelChain) {
  const double a = 0.01, b = 0.05, mu = 2, theta = 0.2, T = 3000;
  const DesignSpace d(two_level(a, b, mu, theta, T));
  Evaluator ev(d);
  const Evaluation e = ev.evaluate(Options{0});
  // By hand (states 0 A-idle, 1 A-active, 2 I-idle, 3 I-active): equal flux around the
  // cycle, pi0 a = pi1 mu = pi2 b, pi3 mu = pi0 a + pi2 theta.
  double p0 = 1, p1 = a / mu, p2 = a / b, p3 = (a + a * theta / b) / mu;
  const double z = p0 + p1 + p2 + p3;
  p0 /= z, p1 /= z, p2 /= z, p3 /= z;
  const double g = p2 + p3;  // time fraction inattentive
  // Poisson equation Q h = g - r, h0 = 0.
  const double h0 = 0, h3 = g / a, h2 = h3 + (g - 1) / mu, h1 = h2 + (g - 1 - theta * (h3 - h2)) / b;
  EXPECT_NEAR(h1, -g / mu, 1e-12);  // the fourth equation, as a check of the algebra
  const double c = p0 * h0 + p1 * h1 + p2 * h2 + p3 * h3;
  const double risk = T * g - c;  // remainder below e^{-0.01 * 3000}
  EXPECT_LT(rel(e.value[2], risk), 1e-11) << e.value[2] << " vs " << risk;
  EXPECT_LT(rel(e.value[0], 0.5 * T), 1e-13);
  EXPECT_LT(rel(e.value[1], T / 60), 1e-13);
  EXPECT_LE(e.bound[2], 1e-10 * risk);
  EXPECT_FALSE(e.fallback_used);
  EXPECT_EQ(e.states, 4);
  const Evaluation u = evaluate_uniformisation(d.build(Options{0}), T, 1e-20);
  EXPECT_LT(rel(u.value[2], risk), 1e-11);
}

TEST(Evaluate, ShortHorizonNeedsTheRemainder) {
  // T = 20 s: the transient is far from decayed; the bound must make the method compute
  // the remainder (or certify it), and the answer must still match uniformisation.
  const DesignSpace d(two_level(0.3, 0.5, 2, 0.2, 20));
  Evaluator ev(d);
  const Evaluation e = ev.evaluate(Options{0});
  const Evaluation u = evaluate_uniformisation(d.build(Options{0}), 20, 1e-20);
  EXPECT_LT(rel(e.value[2], u.value[2]), 1e-10);
  EXPECT_LE(e.bound[2], 1e-10 * e.value[2]);
  EvalSettings strict;
  strict.fallback = false;
  // Without the fallback the method either certifies the bound or refuses.
  try {
    const Evaluation s = ev.evaluate(Options{0}, strict);
    EXPECT_LE(s.bound[2], 1e-10 * s.value[2]);
  } catch (const UnsupportedChain&) {
    SUCCEED();
  }
}

TEST(Evaluate, DeviationAndUniformisationAgreeOnTheDefaultInstance) {
  Evaluator ev(ds());
  Rng rng(11);
  std::vector<Options> cs = {Options(16, 0), Options{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7}, Options(16, 7),
                             Options{1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0}};
  for (int i = 0; i < 6; ++i) {
    Options o(16);
    for (auto& x : o) x = static_cast<uint16_t>(rng.below(8));
    cs.push_back(o);
  }
  for (const auto& o : cs) {
    const auto ch = ds().build(o);
    const Evaluation e = ev.evaluate_chain(ch);
    const Evaluation u = evaluate_uniformisation(ch, 14400, 1e-20);
    EXPECT_GT(u.uniformisation_steps, 28800);
    for (int k = 0; k < 3; ++k) {
      if (u.value[k] == 0) {
        EXPECT_EQ(e.value[k], 0) << format_options(o);
        continue;
      }
      EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << format_options(o) << " objective " << k;
      EXPECT_LE(e.bound[k], 1e-10 * std::abs(e.value[k]));
      EXPECT_LE(u.bound[k], 1e-12 * std::abs(u.value[k]));
    }
    // Progress can never exceed 60 km/h over 4 h.
    EXPECT_LE(e.value[1], 240.0 + 1e-9);
    EXPECT_GE(e.value[1], 120.0 - 1e-9);
  }
}

TEST(Evaluate, MonteCarloIntervalsContainTheExactValues) {
  Evaluator ev(ds());
  for (const Options& o : {Options{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7},
                           Options{2, 1, 2, 7, 5, 1, 3, 7, 1, 1, 1, 7, 1, 3, 2, 6}}) {
    const auto ch = ds().build(o);
    const Evaluation e = ev.evaluate_chain(ch);
    const MonteCarloResult mc = simulate(ch, 14400, 30000, 20261213);
    const auto hw = mc.half_width(4.5);  // ~7e-6 chance per interval of a false alarm
    for (int k = 0; k < 3; ++k) {
      EXPECT_LE(std::abs(mc.mean[k] - e.value[k]), hw[k]) << format_options(o) << " objective " << k << ": MC "
                                                          << mc.mean[k] << " +- " << hw[k] << ", exact " << e.value[k];
      EXPECT_GT(hw[k], 0);
      // The interval is informative: at most a few percent wide.
      EXPECT_LT(hw[k], 0.1 * e.value[k]);
    }
  }
}

TEST(Evaluate, ReportsAccuracyAndMethod) {
  Evaluator ev(ds());
  const Evaluation e = ev.evaluate(Options{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7});
  EXPECT_EQ(e.method, Method::deviation);
  EXPECT_GT(e.gap_certified, 0);
  EXPECT_LE(e.max_relative_bound(), 1e-10);
  for (int k = 0; k < 3; ++k) EXPECT_LT(e.rounding_indicator[k], 1e-9 * e.value[k]);
  EvalSettings tight;
  tight.epsilon = 1e-13;
  const Evaluation f = ev.evaluate(Options{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7}, tight);
  EXPECT_LE(f.max_relative_bound(), 1e-13);
  for (int k = 0; k < 3; ++k) EXPECT_LT(rel(f.value[k], e.value[k]), 1e-11);
}

TEST(Evaluate, ReducibleChainIsRefusedOrHandledRigorously) {
  // Only an alert gets the driver out of I; a controller that never alerts in I traps it.
  Spec s = two_level(0.01, 0.05, 2, 0.2, 1000);
  s.dims = safescad::Dimensions{2, 1, 1};
  s.alert_names = {"beep"};
  // driver[((from*2+to)*2 + alert)*1]
  s.driver = {num(0), num(0), num(0.01), num(0.01), num(0), num(0.05), num(0), num(0)};
  s.nuisance = {num(0), num(1)};
  const DesignSpace d(s);
  EXPECT_FALSE(irreducible(d.build(Options{0, 0})));
  EXPECT_TRUE(irreducible(d.build(Options{1, 1})));
  Evaluator ev(d);
  EvalSettings strict;
  strict.fallback = false;
  EXPECT_THROW(ev.evaluate(Options{0, 0}, strict), UnsupportedChain);
  const Evaluation e = ev.evaluate(Options{0, 0});
  EXPECT_TRUE(e.fallback_used);
  EXPECT_EQ(e.method, Method::uniformisation);
  // Once inattentive, always: risk = expected time in I = T - E[time to leave A] ...
  // = T - (1 - e^{-aT}) / a - (time in the A-active state, ~ 1/mu).
  const double a = 0.01, T = 1000;
  EXPECT_NEAR(e.value[2], T - (1 - std::exp(-a * T)) / a, 0.6);
}

TEST(Evaluate, PoissonWindow) {
  for (double lambda : {0.5, 3.0, 100.0, 28800.0}) {
    const PoissonWindow w = poisson_window(lambda, 1e-20);
    double sum = 0, mean = 0;
    for (size_t i = 0; i < w.p.size(); ++i) {
      sum += w.p[i];
      mean += (w.left + static_cast<double>(i)) * w.p[i];
    }
    EXPECT_NEAR(sum, 1, 1e-14);
    EXPECT_NEAR(mean / lambda, 1, 1e-12) << lambda;
    EXPECT_LE(w.left_tail, 1e-18);
    EXPECT_LE(w.right_tail, 1e-18);
    EXPECT_LE(w.left, static_cast<int>(lambda));
    EXPECT_GE(w.right, static_cast<int>(lambda));
  }
}

namespace {
// e^{Qt} by dense uniformisation (Poisson window to 1e-20): entries to ~1e-15.
Eigen::MatrixXd transition_matrix(const ReachableChain& ch, double t) {
  const int n = ch.states();
  double lambda = 0;
  for (double e : ch.exit) lambda = std::max(lambda, e);
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(n, n);
  for (int i = 0; i < n; ++i)
    for (int k = ch.row_begin[static_cast<size_t>(i)]; k < ch.row_begin[static_cast<size_t>(i) + 1]; ++k) {
      P(i, ch.col[static_cast<size_t>(k)]) += ch.rate[static_cast<size_t>(k)] / lambda;
      P(i, i) -= ch.rate[static_cast<size_t>(k)] / lambda;
    }
  const PoissonWindow w = poisson_window(lambda * t, 1e-20);
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(n, n), Pk = Eigen::MatrixXd::Identity(n, n), next(n, n);
  for (int k = 0; k <= w.right; ++k) {
    if (k >= w.left) E += w.p[static_cast<size_t>(k - w.left)] * Pk;
    next.noalias() = Pk * P;
    Pk.swap(next);
  }
  return E;
}
// delta(E) = max_{i,j} (1/2) sum_k |E_ik - E_jk|.
double dobrushin_coefficient(const Eigen::MatrixXd& E) {
  double d = 0;
  for (int i = 0; i < E.rows(); ++i)
    for (int j = i + 1; j < E.rows(); ++j) d = std::max(d, 0.5 * (E.row(i) - E.row(j)).cwiseAbs().sum());
  return d;
}
// Controllers of the default instance whose remainder the gap certificate cannot bound
// (about 0.3 % of random controllers; 2.6 % of Pareto-front ones).
std::vector<Options> dobrushin_tier_controllers(size_t want) {
  Evaluator ev(ds());
  Rng rng(2026);
  std::vector<Options> out;
  for (int i = 0; i < 20000 && out.size() < want; ++i) {
    Options o(16);
    for (auto& x : o) x = static_cast<uint16_t>(rng.below(8));
    if (std::string(ev.evaluate(o).remainder) == "dobrushin") out.push_back(o);
  }
  return out;
}
}  // namespace

TEST(Evaluate, DobrushinCoefficientBoundIsSound) {
  // The certified bound must be at least the true coefficient of e^{Qt} (computed densely
  // to ~1e-15) at every horizon, from "hardly mixed" to "mixed", and informative once the
  // chain has mixed.
  auto cs = dobrushin_tier_controllers(5);
  ASSERT_GE(cs.size(), 4u);
  std::vector<ReachableChain> chains;
  for (const auto& o : cs) chains.push_back(ds().build(o));
  chains.push_back(ds().build(Options{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7}));  // a gap-tier chain
  chains.push_back(DesignSpace(two_level(0.3, 0.5, 2, 0.2, 20)).build(Options{0}));
  for (const auto& ch : chains) {
    for (double t : {2.0, 20.0, 60.0, 200.0, 800.0, 3000.0}) {
      int squarings = -1;
      const double b = dobrushin_coefficient_bound(ch, t, &squarings);
      const double d = dobrushin_coefficient(transition_matrix(ch, t));
      EXPECT_GE(b, d - 1e-13) << ch.states() << " states, t = " << t;  // d itself to ~1e-15
      EXPECT_LE(b, 1.0);
      EXPECT_GE(squarings, 0);
      // Informative: within a square root of the truth while that is above its rounding
      // level (at t = 800 s, 0.17 against 0.097 for the first chains; 1.5e-3 against
      // 6.6e-5 at 3000 s).
      if (d > 1e-12) {
        EXPECT_LE(b, std::sqrt(d)) << ch.states() << " states, t = " << t << ": " << b << " vs " << d;
      }
    }
  }
}

TEST(Evaluate, DobrushinTierCertifiesWhatTheGapCertificateCannot) {
  // Without the uniformisation fallback, every such chain is certified by the Dobrushin
  // tier to the default epsilon and agrees with uniformisation.
  auto cs = dobrushin_tier_controllers(6);
  ASSERT_GE(cs.size(), 4u);
  Evaluator ev(ds());
  EvalSettings strict;
  strict.fallback = false;
  for (const auto& o : cs) {
    const auto ch = ds().build(o);
    const Evaluation e = ev.evaluate_chain(ch, strict);
    EXPECT_STREQ(e.remainder, "dobrushin") << format_options(o);
    EXPECT_FALSE(e.fallback_used);
    EXPECT_GT(e.gap_needed, 0);
    EXPECT_GE(e.dobrushin_squarings, 1);
    EXPECT_LE(e.dobrushin_squarings, 15);  // tau <= T = 14400 s, Lambda = 2
    EXPECT_LE(e.max_relative_bound(), 1e-10) << format_options(o);
    const Evaluation u = evaluate_uniformisation(ch, 14400, 1e-20);
    for (int k = 0; k < 3; ++k) {
      if (u.value[k] == 0) continue;
      EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << format_options(o) << " objective " << k;
    }
  }
}
