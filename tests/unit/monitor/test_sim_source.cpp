// Requirement (issue 2, journey accounting and simulator): nuisance, progress, risk, level
// changes and time per level are integrated exactly over journey time (hand-computed
// cases); samples come at the configured rate with ground truth; the simulation is
// reproducible for a seed and command sequence; the vehicle follows the commanded speed.
#include <gtest/gtest.h>

#include <cmath>

#include "safescad/monitor/source.hpp"

using namespace safescad;
using namespace safescad::monitor;

namespace {
constexpr int64_t s_ns(double s) { return static_cast<int64_t>(s * 1e9); }

SimParams scripted(const char* script) {
  SimParams p;
  p.rate_hz = 10;
  p.seed = 42;
  p.script = parse_driver_script(script).value();
  return p;
}

/// Drives the source like the executable does: samples at their times, commands between.
void run_until(SimSource& src, double t_s) {
  while (*src.next_sample_ns() < s_ns(t_s)) src.take_sample();
}
}  // namespace

TEST(MonitorJourneyAccount, HandComputedCaseAtConstantSpeed) {
  // A 0-10 s, S 10-30 s, I after; at 20 s acoustic alert + reduced speed level but the
  // set-point kept at 60 km/h, so progress is simply 60 km/h * 40 s.
  SimSource src(scripted("0:A,10:S,30:I"));
  run_until(src, 20);
  src.on_command(s_ns(20), Command{0b10, 1, 60.0, false});
  run_until(src, 40);
  src.finish(s_ns(40));
  const JourneyAccount& j = src.journey();
  EXPECT_DOUBLE_EQ(j.sim_seconds(), 40.0);
  EXPECT_NEAR(j.nuisance(), 20.0 * 1.0, 1e-9);
  EXPECT_NEAR(j.progress_km(), 60.0 * 40 / 3600, 1e-12);
  EXPECT_NEAR(j.risk(), 10 * 1.0 + 10 * 0.3 + 10 * 2.0, 1e-9);  // S@v0, S@v1, I@v1
  EXPECT_EQ(j.level_changes(), 2u);
  EXPECT_NEAR(j.time_in_level_s(Level::Attentive), 10.0, 1e-9);
  EXPECT_NEAR(j.time_in_level_s(Level::Semi), 20.0, 1e-9);
  EXPECT_NEAR(j.time_in_level_s(Level::Inattentive), 10.0, 1e-9);
  const auto json = j.to_json();
  EXPECT_EQ(json["level_changes"], 2);
  EXPECT_NEAR(json["time_in_level_s"]["S"].get<double>(), 20.0, 1e-9);
}

TEST(MonitorJourneyAccount, HandComputedCaseWithSpeedChangeAndHaptic) {
  // Set-point 60 -> 30 at 20 s (lag T = 3 s); haptic + acoustic (11) from 20 s, off at 35 s.
  SimSource src(scripted("0:S"));
  run_until(src, 20);
  src.on_command(s_ns(20), Command{0b11, 1, 30.0, false});
  run_until(src, 35);
  src.on_command(s_ns(35), Command{0b01, 1, 30.0, false});
  run_until(src, 40);
  src.finish(s_ns(40));
  const JourneyAccount& j = src.journey();
  const double km = (60.0 * 20 + 30.0 * 20 + 30.0 * 3 * (1 - std::exp(-20.0 / 3))) / 3600;
  EXPECT_NEAR(j.progress_km(), km, 1e-12);
  EXPECT_NEAR(j.nuisance(), 15 * 4.0 + 5 * 2.0, 1e-9);
  EXPECT_NEAR(j.risk(), 20 * 1.0 + 20 * 0.3, 1e-9);
  EXPECT_EQ(j.level_changes(), 0u);  // the script's level at t = 0 is the initial level, not a change
  EXPECT_NEAR(src.vehicle().speed_kmh(), 30.0 + 30.0 * std::exp(-20.0 / 3), 1e-9);
}

TEST(MonitorSimSource, MrmStopsTheVehicle) {
  SimSource src(scripted("0:I"));
  src.on_command(s_ns(1), Command{0b11, 1, 30.0, true});
  src.finish(s_ns(40));
  EXPECT_NEAR(src.vehicle().speed_kmh(), 60.0 * std::exp(-39.0 / 3), 1e-9);  // set-point 0, not 30
}

TEST(MonitorSimSource, SamplesAtRateWithTruthAndScript) {
  SimSource src(scripted("0:A,10:S,30:I"));
  int n = 0;
  while (*src.next_sample_ns() < s_ns(35)) {
    const int64_t due = *src.next_sample_ns();
    const Sample s = src.take_sample();
    EXPECT_EQ(s.t_ns, due);
    EXPECT_EQ(s.t_ns, static_cast<int64_t>(n) * 100'000'000);
    ASSERT_TRUE(s.truth.has_value());
    const double t = static_cast<double>(s.t_ns) * 1e-9;
    const Level want = t < 10 ? Level::Attentive : t < 30 ? Level::Semi : Level::Inattentive;
    EXPECT_EQ(*s.truth, want) << "t = " << t;
    ++n;
  }
  EXPECT_EQ(n, 350);
}

TEST(MonitorSimSource, ReproducibleForSeedAndCommands) {
  SimParams p;
  p.seed = 11;
  auto drive = [&](SimParams q) {
    SimSource src(q);
    std::vector<Sample> out;
    for (int k = 0; k < 3000; ++k) {
      if (k == 1000) src.on_command(*src.next_sample_ns(), Command{0b11, 1, 30.0, false});
      out.push_back(src.take_sample());
    }
    return out;
  };
  const auto a = drive(p), b = drive(p);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].value, b[i].value) << i;
    ASSERT_EQ(a[i].truth, b[i].truth) << i;
  }
  p.seed = 12;
  const auto c = drive(p);
  EXPECT_NE(a[5].value, c[5].value);
}

TEST(MonitorSimSource, CtmcJourneyLevelShareMatchesStationaryShare) {
  // Over a long journey the time share per level approaches the stationary distribution of
  // the CTMC for the commanded alerts (computed from the 3x3 generator): alerts off by
  // default, and both alerts after a command at t = 0 (checks that commands reach the CTMC).
  for (const uint32_t alerts : {0b00u, 0b11u}) {
    SimParams p;
    p.seed = 3 + alerts;
    SimSource src(p);
    if (alerts) src.on_command(0, Command{alerts, 0, 60.0, false});
    const double T = 2e8;
    src.finish(s_ns(T));
    const DriverRates r = DriverRates::defaults();
    auto q = [&](int i, int j) { return r.rate(alerts, 0, i, j); };
    // Stationary pi solves pi Q = 0: closed form for 3 states (spanning-tree weights).
    const double wA = q(1, 0) * q(2, 0) + q(1, 2) * q(2, 0) + q(2, 1) * q(1, 0);
    const double wS = q(0, 1) * q(2, 0) + q(0, 1) * q(2, 1) + q(0, 2) * q(2, 1);
    const double wI = q(0, 2) * q(1, 0) + q(0, 2) * q(1, 2) + q(0, 1) * q(1, 2);
    const double sum = wA + wS + wI;
    const JourneyAccount& j = src.journey();
    // Relative tolerance 5% of each share: >= 6000 sojourns in I (the rarest level, alerts 11:
    // entered about once per 8 h), so the statistical error of each share is ~1-2%.
    EXPECT_NEAR(j.time_in_level_s(Level::Attentive) / T, wA / sum, 0.05 * wA / sum) << alerts;
    EXPECT_NEAR(j.time_in_level_s(Level::Semi) / T, wS / sum, 0.05 * wS / sum) << alerts;
    EXPECT_NEAR(j.time_in_level_s(Level::Inattentive) / T, wI / sum, 0.05 * wI / sum) << alerts;
    EXPECT_GT(j.level_changes(), 10000u);
    EXPECT_NEAR(j.progress_km(), 60.0 * T / 3600, 1e-9 * T);
    EXPECT_NEAR(j.nuisance(), (alerts ? 4.0 : 0.0) * T, 1e-6 * T);
  }
}

TEST(MonitorSimSource, LateStartSkipsSamplesButAccountsTheTime) {
  SimSource src(scripted("0:A,10:S"));
  src.start_at(s_ns(12.34));
  EXPECT_EQ(*src.next_sample_ns(), s_ns(12.4));
  EXPECT_EQ(src.take_sample().truth, Level::Semi);
  EXPECT_NEAR(src.journey().time_in_level_s(Level::Attentive), 10.0, 1e-9);
  EXPECT_NEAR(src.journey().sim_seconds(), 12.4, 1e-9);
  EXPECT_EQ(src.journey().level_changes(), 1u);
}

TEST(MonitorCommand, ValidatesReceivedCommands) {
  msg::ActuatorCommand c{};
  c.stamp.seq = 9;
  c.alerts = 0b11;
  c.speed_level = 1;
  c.speed_setpoint_kmh = 30.0f;
  c.mrm = true;
  auto ok = command_from_message(c, 2, 2);
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(*ok, (Command{0b11, 1, 30.0, true}));
  c.alerts = 0b100;
  ASSERT_FALSE(command_from_message(c, 2, 2).ok());
  EXPECT_NE(command_from_message(c, 2, 2).error().message.find("seq 9: alerts 4"), std::string::npos);
  c.alerts = 0;
  c.speed_level = 2;
  EXPECT_FALSE(command_from_message(c, 2, 2).ok());
  c.speed_level = 0;
  c.speed_setpoint_kmh = std::nanf("");
  EXPECT_FALSE(command_from_message(c, 2, 2).ok());
  c.speed_setpoint_kmh = -1.0f;
  EXPECT_FALSE(command_from_message(c, 2, 2).ok());
}

TEST(MonitorSimSource, DriverTraitsAreTheJourneysDriver) {
  // safescad-validate's per-driver calibration asks which driver a journey seed simulates:
  // the heart rate of that journey's samples averages to the population mean plus exactly
  // those traits' offset, and other seeds give other drivers.
  SimParams p = scripted("0:A");
  const DriverTraits t = SimSource::driver_traits(p);
  SimSource src(p);
  double hr = 0, n = 0;
  for (int k = 0; k < 20000; ++k) {
    const Sample s = src.take_sample();
    if (s.valid(Field::HeartRate)) hr += s[Field::HeartRate], n += 1;
  }
  EXPECT_NEAR(hr / n, kLevelSignatures[0].heart_rate_bpm + t.heart_rate_bpm, 0.1);
  SimParams q = p;
  q.seed = p.seed + 1;
  EXPECT_NE(SimSource::driver_traits(q).heart_rate_bpm, t.heart_rate_bpm);
  EXPECT_EQ(SimSource::driver_traits(p).skin_conductance_us, t.skin_conductance_us);
}
