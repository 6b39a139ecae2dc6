// Readable ticks: 1-2-5 steps, inside the range, as many as allowed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "safescad/dashboard/ticks.hpp"

using safescad::dashboard::format_tick;
using safescad::dashboard::nice_ticks;

namespace {
bool one_two_five(double step) {
  const double e = std::floor(std::log10(step));
  const double m = step / std::pow(10.0, e);
  return std::abs(m - 1) < 1e-9 || std::abs(m - 2) < 1e-9 || std::abs(m - 5) < 1e-9;
}
}  // namespace

TEST(Ticks, TheIssuesExamplesBecomeRoundNumbers) {
  // A synthesiser axis from -43.04 to 1.168e4 (the issue's example).
  const auto t = nice_ticks(-43.04, 11680, 6);
  EXPECT_EQ(t.step, 2000);  // the finest 1-2-5 step with at most 6 ticks
  EXPECT_EQ(t.values, (std::vector<double>{0, 2000, 4000, 6000, 8000, 10000}));
  EXPECT_EQ(format_tick(t.values[0], t.decimals), "0");
  EXPECT_EQ(nice_ticks(-43.04, 11680, 3).values, (std::vector<double>{0, 5000, 10000}));
  EXPECT_EQ(t.decimals, 0);
  const auto r = nice_ticks(146.3, 467.7, 6);
  EXPECT_EQ(r.values, (std::vector<double>{200, 300, 400}));
}

TEST(Ticks, SmallRangesGetDecimals) {
  const auto t = nice_ticks(0.0123, 0.0171, 6);
  EXPECT_DOUBLE_EQ(t.step, 0.001);
  EXPECT_EQ(t.decimals, 3);
  ASSERT_EQ(t.values.size(), 5u);
  EXPECT_EQ(format_tick(t.values[0], t.decimals), "0.013");
  EXPECT_EQ(format_tick(t.values[4], t.decimals), "0.017");
}

TEST(Ticks, EveryRangeGetsOneTwoFiveStepsInsideItAndAtMostTheLimit) {
  uint64_t s = 12345;
  for (int i = 0; i < 20000; ++i) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    const double a =
        (static_cast<double>(s >> 11) / 9007199254740992.0 - 0.5) * std::pow(10.0, static_cast<int>(s % 13) - 4);
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    const double w =
        static_cast<double>(s >> 11) / 9007199254740992.0 * std::pow(10.0, static_cast<int>(s % 11) - 4) + 1e-12;
    const int max = 2 + static_cast<int>(s % 9);
    const auto t = nice_ticks(a, a + w, max);
    ASSERT_TRUE(one_two_five(t.step)) << a << " " << w;
    ASSERT_LE(static_cast<int>(t.values.size()), max);
    for (double v : t.values) {
      ASSERT_GE(v, a - 1e-9 * w);
      ASSERT_LE(v, a + w + 1e-9 * w);
      // Every tick prints exactly as a multiple of the step with the given decimals.
      const double back = std::stod(format_tick(v, t.decimals));
      ASSERT_NEAR(back, v, std::max(t.step * 1e-6, std::abs(v) * 1e-14));
    }
    // The next smaller 1-2-5 step would exceed the limit (the step is the finest allowed).
    if (t.values.size() >= 2) {
      const double e = std::floor(std::log10(t.step)), m = std::round(t.step / std::pow(10.0, e));
      const double finer = m == 1 ? 0.5 * t.step : m == 2 ? 0.5 * t.step : 0.4 * t.step;
      const double n = std::floor((a + w) / finer + 1e-9) - std::ceil(a / finer - 1e-9) + 1;
      ASSERT_GT(n, max) << a << " " << w << " step " << t.step;
    }
  }
}

TEST(Ticks, DegenerateRanges) {
  EXPECT_EQ(nice_ticks(3, 3).values, (std::vector<double>{3}));
  EXPECT_TRUE(nice_ticks(NAN, 1).values.empty());
  EXPECT_EQ(nice_ticks(10, 0, 3).values, (std::vector<double>{0, 5, 10}));
  EXPECT_EQ(format_tick(-0.0001, 2), "0.00");
}
