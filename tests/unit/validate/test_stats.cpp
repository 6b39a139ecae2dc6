// Statistics used by closed-loop validation, against published table values.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "safescad/validate/stats.hpp"

using namespace safescad::validation;

TEST(Stats, StudentTQuantilesMatchTables) {
  // Two-sided 99 % and 95 % critical values (any statistics table).
  EXPECT_NEAR(student_t_quantile(0.995, 1), 63.65674, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.995, 10), 3.169273, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.995, 29), 2.756386, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 5), 2.570582, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.995, 1e6), 2.575831, 1e-5);  // tends to the normal's
  EXPECT_NEAR(student_t_quantile(0.005, 10), -3.169273, 1e-6);
  EXPECT_NEAR(student_t_cdf(0.0, 3.5), 0.5, 1e-15);
  EXPECT_NEAR(student_t_cdf(2.0, 4.0), 0.9419417, 1e-7);
}

TEST(Stats, IncompleteBetaKnownValues) {
  EXPECT_NEAR(incomplete_beta(1, 1, 0.3), 0.3, 1e-14);     // uniform
  EXPECT_NEAR(incomplete_beta(2, 3, 0.4), 0.5248, 1e-12);  // 1 - sum binomial
  EXPECT_NEAR(incomplete_beta(0.5, 0.5, 0.5), 0.5, 1e-12);
  EXPECT_THROW(incomplete_beta(0, 1, 0.5), std::invalid_argument);
  EXPECT_THROW(incomplete_beta(1, 1, 1.5), std::invalid_argument);
}

TEST(Stats, SummaryIntervalByHand) {
  const std::vector<double> x = {1, 2, 3, 4, 5};
  const Summary s = summarise(x, 0.95);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  EXPECT_NEAR(s.stddev, std::sqrt(2.5), 1e-14);
  EXPECT_NEAR(s.half_width(), 2.776445 * std::sqrt(2.5) / std::sqrt(5.0), 1e-5);
  EXPECT_TRUE(s.contains(3.0));
  EXPECT_THROW(summarise({1.0, NAN}), std::invalid_argument);
  EXPECT_THROW(summarise(x, 1.0), std::invalid_argument);
  const Summary one = summarise({7.0});
  EXPECT_EQ(one.lo, 7.0);
  EXPECT_EQ(one.hi, 7.0);
}

TEST(Stats, WelchMatchesHandComputation) {
  const std::vector<double> a = {27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1,
                                 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4};
  const std::vector<double> b = {27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0,
                                 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4};
  const WelchResult w = welch_test(a, b);
  // Welch's (1947) example as computed by R's t.test: t = -2.46, df = 24.99, p = 0.021.
  EXPECT_NEAR(w.t, -2.46, 0.01);
  EXPECT_NEAR(w.df, 24.99, 0.02);
  EXPECT_NEAR(w.p_value, 0.021, 0.001);
  EXPECT_THROW(welch_test({1.0}, b), std::invalid_argument);
  EXPECT_EQ(welch_test({1, 1}, {1, 1}).p_value, 1.0);
}

TEST(Stats, CoverageOfNinetyNinePercentIntervals) {
  // Normal samples of 10: the 99 % t interval covers the mean in 99 % of repetitions.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(5.0, 2.0);
  int covered = 0;
  const int reps = 20000;
  for (int r = 0; r < reps; ++r) {
    std::vector<double> x(10);
    for (double& v : x) v = n(rng);
    covered += summarise(x, 0.99).contains(5.0);
  }
  // Binomial sd at p = 0.99, 20000 reps: 0.0007; 5 sd either side.
  EXPECT_NEAR(covered / static_cast<double>(reps), 0.99, 0.0035);
}
