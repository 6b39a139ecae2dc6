// Requirement (issue 2): the simulated driver's mean sojourn times match the configured
// rates; transitions go to each target with probability rate / exit rate; alert changes
// re-draw the residual holding time (exact by memorylessness); --driver-script parsing.
#include <gtest/gtest.h>

#include <cmath>

#include "safescad/monitor/driver_process.hpp"

using namespace safescad;
using namespace safescad::monitor;

namespace {

struct Stats {
  double time[3] = {0, 0, 0};
  double visits[3] = {0, 0, 0};
  double moves[3][3] = {};
};

/// Runs `jumps` sojourns of the CTMC under fixed conditions.
Stats run_fixed(uint32_t alerts, int speed, uint64_t seed, int jumps) {
  CtmcDriver d(DriverRates::defaults(), seed);
  d.set_conditions(0.0, alerts, speed);
  Stats s;
  double t = 0;
  for (int k = 0; k < jumps; ++k) {
    const int from = static_cast<int>(d.level());
    const double next = d.next_change_s();
    s.time[from] += next - t;
    s.visits[from] += 1;
    t = next;
    d.change();
    s.moves[from][static_cast<int>(d.level())] += 1;
  }
  return s;
}

}  // namespace

// Sojourns per level are >= ~40k in each run, so the relative standard error of a mean
// exponential sojourn is <= 0.5%; the 3% tolerance is 6 sigma (the seeds are fixed, so the
// test is deterministic, but a wrong rate by more than 3% cannot pass).
constexpr double kSojournTolerance = 0.03;

class MonitorSojourn : public ::testing::TestWithParam<uint32_t> {};

TEST_P(MonitorSojourn, MeanMatchesInverseExitRate) {
  const uint32_t alerts = GetParam();
  const DriverRates rates = DriverRates::defaults();
  const Stats s = run_fixed(alerts, 0, 1234 + alerts, 1000000);
  for (int l = 0; l < 3; ++l) {
    ASSERT_GT(s.visits[l], 30000) << "level " << l;
    const double mean = s.time[l] / s.visits[l];
    const double expected = 1.0 / rates.exit_rate(alerts, 0, l);
    EXPECT_NEAR(mean / expected, 1.0, kSojournTolerance)
        << "alerts " << alerts << " level " << l << ": mean " << mean << " s, expected " << expected << " s";
  }
}

TEST_P(MonitorSojourn, TransitionProportionsMatchRates) {
  const uint32_t alerts = GetParam();
  const DriverRates rates = DriverRates::defaults();
  const Stats s = run_fixed(alerts, 0, 99 + alerts, 1000000);
  for (int from = 0; from < 3; ++from) {
    for (int to = 0; to < 3; ++to) {
      if (to == from) {
        EXPECT_EQ(s.moves[from][to], 0) << "a CTMC jump never stays";
        continue;
      }
      const double p = rates.rate(alerts, 0, from, to) / rates.exit_rate(alerts, 0, from);
      const double observed = s.moves[from][to] / s.visits[from];
      // binomial sd <= 0.5/sqrt(30000) ~ 0.003: 0.015 is 5 sigma
      EXPECT_NEAR(observed, p, 0.015) << "alerts " << alerts << " " << from << "->" << to;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AlertCombinations, MonitorSojourn, ::testing::Values(0b00u, 0b10u, 0b01u, 0b11u));

TEST(MonitorCtmcDriver, SameSeedSameCommandsSamePath) {
  CtmcDriver a(DriverRates::defaults(), 7), b(DriverRates::defaults(), 7), c(DriverRates::defaults(), 8);
  for (int k = 0; k < 100; ++k) {
    if (k == 30) {
      a.set_conditions(a.next_change_s() - 1e-3, 0b11, 1);
      b.set_conditions(b.next_change_s() - 1e-3, 0b11, 1);
    }
    EXPECT_EQ(a.next_change_s(), b.next_change_s());
    a.change();
    b.change();
    EXPECT_EQ(a.level(), b.level());
  }
  EXPECT_NE(a.next_change_s(), c.next_change_s());
}

// With alerts toggled every 0.5 s between 00 and 11, the survival of a sojourn in S is
// exp(-integral of the time-varying exit rate); its mean sojourn is computable. Redrawing
// at each change must reproduce it (keeping the old holding time would give the 00 mean
// far more often; never redrawing would be wrong by a factor of ~7).
TEST(MonitorCtmcDriver, RedrawOnAlertChangeIsExact) {
  const DriverRates rates = DriverRates::defaults();
  const double q0 = rates.exit_rate(0b00, 0, 1), q1 = rates.exit_rate(0b11, 0, 1);
  const double half = 0.5;
  // Mean sojourn in S starting at a period boundary under 00: integral of survival over
  // one full period, geometric over periods.
  const double p0 = std::exp(-q0 * half), p1 = std::exp(-q1 * half);
  const double one_period = (1 - p0) / q0 + p0 * (1 - p1) / q1;
  const double expected = one_period / (1 - p0 * p1);

  double total = 0;
  int n = 0;
  for (int run = 0; run < 20000; ++run) {
    CtmcDriver d(DriverRates::defaults(), 5000 + static_cast<uint64_t>(run), Level::Semi);
    double t = 0;
    uint32_t alerts = 0;
    while (d.next_change_s() > t + half) {
      t += half;
      alerts ^= 0b11;
      d.set_conditions(t, alerts, 0);
    }
    total += d.next_change_s();
    ++n;
  }
  EXPECT_NEAR(total / n / expected, 1.0, 0.03) << "mean " << total / n << " s, expected " << expected << " s";
}

TEST(MonitorDriverRates, DefaultsAreTheInstanceTable) {
  const DriverRates r = DriverRates::defaults();
  EXPECT_DOUBLE_EQ(r.rate(0b00, 0, 0, 1), 1 / 900.0);
  EXPECT_DOUBLE_EQ(r.rate(0b10, 1, 1, 0), 1 / 20.0);  // acoustic: S->A
  EXPECT_DOUBLE_EQ(r.rate(0b01, 0, 1, 0), 1 / 15.0);  // haptic: S->A
  EXPECT_DOUBLE_EQ(r.rate(0b11, 1, 2, 1), 1 / 20.0);
  EXPECT_DOUBLE_EQ(r.rate(0b01, 1, 2, 0), 1 / 40.0);
  EXPECT_TRUE(r.validate().ok());
  DriverRates bad = r;
  bad.set(0b00, 0, 1, 0, -1.0);
  EXPECT_FALSE(bad.validate().ok());
  bad = r;
  bad.set(0b00, 1, 2, 0, 0.0);
  bad.set(0b00, 1, 2, 1, 0.0);
  ASSERT_FALSE(bad.validate().ok());
  EXPECT_NE(bad.validate().error().message.find("no exit"), std::string::npos);
}

TEST(MonitorDriverScript, ParsesGoodScripts) {
  auto r = parse_driver_script("0:A,10:S,30:I");
  ASSERT_TRUE(r.ok()) << r.error().message;
  const std::vector<ScriptEntry> want{{0, Level::Attentive}, {10, Level::Semi}, {30, Level::Inattentive}};
  EXPECT_EQ(*r, want);
  auto r2 = parse_driver_script("2.5:I");
  ASSERT_TRUE(r2.ok());
  EXPECT_EQ(r2->size(), 1u);
  EXPECT_DOUBLE_EQ((*r2)[0].t_s, 2.5);
  EXPECT_EQ(to_string(*r), "0:A,10:S,30:I");
}

TEST(MonitorDriverScript, RejectsBadScriptsWithClearErrors) {
  const std::pair<const char*, const char*> cases[] = {
      {"", "empty"},
      {"0:A,10", "entry 2 '10': expected SECONDS:LEVEL"},
      {"0:A,x:S", "time 'x' is not a number"},
      {"0:A,:S", "time '' is not a number"},
      {"0:A,10:X", "level 'X' is not A, S or I"},
      {"0:A,10:U", "level 'U'"},
      {"0:A,10:", "level ''"},
      {"-1:A", "finite and >= 0"},
      {"0:A,10:S,10:I", "strictly increasing"},
      {"0:A,10:S,5:I", "entry 3 '5:I'"},
      {"0:A,", "entry 2 ''"},
      {"inf:A", "finite"},
      {"1e400:A", "not a number"},
  };
  for (const auto& [text, needle] : cases) {
    auto r = parse_driver_script(text);
    ASSERT_FALSE(r.ok()) << "accepted '" << text << "'";
    EXPECT_NE(r.error().message.find(needle), std::string::npos) << "'" << text << "': " << r.error().message;
  }
}

TEST(MonitorScriptedDriver, FollowsScriptAndHoldsLast) {
  ScriptedDriver d(parse_driver_script("5:S,10:S,20:I").value());
  EXPECT_EQ(d.level(), Level::Attentive);  // before the first entry
  EXPECT_EQ(d.next_change_s(), 5.0);
  EXPECT_TRUE(d.change());
  EXPECT_EQ(d.level(), Level::Semi);
  EXPECT_FALSE(d.change());  // S again: not a level change
  EXPECT_TRUE(d.change());
  EXPECT_EQ(d.level(), Level::Inattentive);
  EXPECT_TRUE(std::isinf(d.next_change_s()));
  ScriptedDriver z(parse_driver_script("0:I").value());
  EXPECT_EQ(z.level(), Level::Inattentive);
}

TEST(MonitorCtmcDriver, SpeedDependentRatesApply) {
  DriverRates r = DriverRates::defaults();
  // At the reduced speed level, S is left 10x faster towards A (alerts off).
  r.set(0b00, 1, 1, 0, 10 * r.rate(0b00, 0, 1, 0));
  double total = 0;
  int n = 0;
  for (int run = 0; run < 20000; ++run) {
    CtmcDriver d(r, 77 + static_cast<uint64_t>(run), Level::Semi);
    d.set_conditions(0.0, 0b00, 1);
    total += d.next_change_s();
    ++n;
  }
  EXPECT_NEAR(total / n * r.exit_rate(0b00, 1, 1), 1.0, 0.03);
  EXPECT_GT(r.exit_rate(0b00, 1, 1), 5 * r.exit_rate(0b00, 0, 1));
}
