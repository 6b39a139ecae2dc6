// Requirement (issue 2, shared signal model): per-level means of the physiological signals
// are the documented values (docs/monitor.md); inter-driver offsets average out over
// drivers; dropouts clear the valid bit; the vehicle follows the set-point.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/vehicle.hpp"

using namespace safescad;
using namespace safescad::monitor;

namespace {

struct Means {
  double gaze_x_sd = 0, gaze_y = 0, fixation = 0, pupil = 0, perclos = 0, hr = 0, rmssd = 0, sc = 0;
};

/// Population means over `drivers` drivers x `n` samples each at `level`.
Means measure(Level level, int drivers, int n, const SignalParams& p) {
  double gx2 = 0, gy = 0, fix = 0, pup = 0, closed = 0, hr = 0, dd = 0, sc = 0;
  double eye_n = 0, card_n = 0, diff_n = 0, sc_n = 0;
  for (int d = 0; d < drivers; ++d) {
    SignalModel m(p, 1000 + static_cast<uint64_t>(d));
    double prev_rr = std::nan("");
    for (int k = 0; k < n; ++k) {
      Sample s;
      m.physiology(level, s);
      if (s.valid(Field::GazeX)) {
        gx2 += s[Field::GazeX] * s[Field::GazeX];
        gy += s[Field::GazeY];
        fix += s[Field::FixationMs];
        pup += s[Field::PupilMm];
        closed += s[Field::EyeClosure] > 0.8f ? 1 : 0;
        eye_n += 1;
      }
      if (s.valid(Field::HeartRate)) {
        hr += s[Field::HeartRate];
        card_n += 1;
        if (!std::isnan(prev_rr)) {
          dd += (s[Field::RrMs] - prev_rr) * (s[Field::RrMs] - prev_rr);
          diff_n += 1;
        }
        prev_rr = s[Field::RrMs];
      } else {
        prev_rr = std::nan("");
      }
      if (s.valid(Field::SkinConductance)) {
        sc += s[Field::SkinConductance];
        sc_n += 1;
      }
    }
  }
  return Means{std::sqrt(gx2 / eye_n), gy / eye_n, fix / eye_n, pup / eye_n, closed / eye_n, hr / card_n,
               std::sqrt(dd / diff_n), sc / sc_n};
}

void expect_level(const Means& m, Level level, double offsets_scale) {
  const LevelSignature& e = kLevelSignatures[static_cast<size_t>(level)];
  // Tolerances: sampling error of the means (plus, with offsets, the error of averaging
  // 400 drivers' offsets: sd/sqrt(400) = sd/20) stays well inside them; the level means
  // differ by more than 4 tolerances, so a swapped or wrong level cannot pass.
  EXPECT_NEAR(m.gaze_x_sd, e.gaze_x_sd_deg, 0.03 * e.gaze_x_sd_deg) << level_name(level);
  EXPECT_NEAR(m.gaze_y, kGazeYMeanDeg, 0.15 + 0.25 * offsets_scale) << level_name(level);
  EXPECT_NEAR(m.fixation, e.fixation_ms, 5.0 + 5.0 * offsets_scale) << level_name(level);
  EXPECT_NEAR(m.pupil, e.pupil_mm, 0.01 + 0.03 * offsets_scale) << level_name(level);
  EXPECT_NEAR(m.perclos, e.perclos, 0.01) << level_name(level);
  EXPECT_NEAR(m.hr, e.heart_rate_bpm, 0.1 + 0.6 * offsets_scale) << level_name(level);
  EXPECT_NEAR(m.rmssd, e.rmssd_ms, 0.06 * e.rmssd_ms) << level_name(level);
  EXPECT_NEAR(m.sc, e.skin_conductance_us, 0.02 + 0.1 * offsets_scale) << level_name(level);
}

}  // namespace

TEST(MonitorSignalModel, LevelMeansWithoutDriverOffsets) {
  SignalParams p;
  p.driver_gaze_y_sd_deg = p.driver_fixation_sd_ms = p.driver_pupil_sd_mm = p.driver_hr_sd_bpm = p.driver_sc_sd_us = 0;
  for (Level l : {Level::Attentive, Level::Semi, Level::Inattentive}) expect_level(measure(l, 1, 40000, p), l, 0.0);
}

TEST(MonitorSignalModel, PopulationMeansWithDriverOffsets) {
  const SignalParams p;  // default (moderate) offsets
  for (Level l : {Level::Attentive, Level::Semi, Level::Inattentive}) expect_level(measure(l, 400, 100, p), l, 1.0);
}

TEST(MonitorSignalModel, DriversDifferAndSeedsReproduce) {
  const SignalParams p;
  SignalModel a(p, 1), b(p, 1), c(p, 2);
  EXPECT_EQ(a.traits().heart_rate_bpm, b.traits().heart_rate_bpm);
  EXPECT_NE(a.traits().heart_rate_bpm, c.traits().heart_rate_bpm);
  Sample sa, sb;
  a.physiology(Level::Semi, sa);
  b.physiology(Level::Semi, sb);
  EXPECT_EQ(sa.value, sb.value);
  EXPECT_EQ(sa.valid_mask, sb.valid_mask);
}

TEST(MonitorSignalModel, SameDriverWithIndependentNoise) {
  // The per-driver calibration of safescad-validate sees a journey's driver again: the same
  // offsets, another noise stream. Its heart rate then averages to the same driver's mean.
  const SignalParams p;
  SignalModel journey(p, 77);
  SignalModel again(p, journey.traits(), 12345);
  EXPECT_EQ(again.traits().heart_rate_bpm, journey.traits().heart_rate_bpm);
  EXPECT_EQ(again.traits().skin_conductance_us, journey.traits().skin_conductance_us);
  EXPECT_EQ(again.traits().pupil_mm, journey.traits().pupil_mm);
  double hr_j = 0, hr_a = 0, n_j = 0, n_a = 0;
  bool all_equal = true;
  for (int k = 0; k < 20000; ++k) {
    Sample sj, sa;
    journey.physiology(Level::Attentive, sj);
    again.physiology(Level::Attentive, sa);
    all_equal = all_equal && sj.value == sa.value;
    if (sj.valid(Field::HeartRate)) hr_j += sj[Field::HeartRate], n_j += 1;
    if (sa.valid(Field::HeartRate)) hr_a += sa[Field::HeartRate], n_a += 1;
  }
  EXPECT_FALSE(all_equal) << "the noise streams must differ";
  const double expected = kLevelSignatures[0].heart_rate_bpm + journey.traits().heart_rate_bpm;
  EXPECT_NEAR(hr_j / n_j, expected, 0.1);
  EXPECT_NEAR(hr_a / n_a, expected, 0.1);
}

TEST(MonitorSignalModel, DropoutsClearValidBitsAtConfiguredRates) {
  SignalParams p;
  p.eye_dropout = 0.2;
  p.cardiac_dropout = 0.1;
  p.eda_dropout = 0;
  p.vehicle_dropout = 0;
  SignalModel m(p, 3);
  VehicleModel v(VehicleParams{});
  int eye_invalid = 0, cardiac_invalid = 0, sc_invalid = 0, vehicle_invalid = 0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    Sample s;
    m.physiology(Level::Attentive, s);
    m.vehicle(v, 0.1, s);
    eye_invalid += !s.valid(Field::GazeX);
    EXPECT_EQ(s.valid(Field::GazeX), s.valid(Field::EyeClosure));  // the tracker loses all eye fields together
    EXPECT_EQ(s.valid(Field::HeartRate), s.valid(Field::RrMs));
    if (!s.valid(Field::PupilMm)) {
      EXPECT_EQ(s[Field::PupilMm], 0.0f);
    }
    cardiac_invalid += !s.valid(Field::HeartRate);
    sc_invalid += !s.valid(Field::SkinConductance);
    for (Field f : {Field::SpeedKmh, Field::SteeringDeg, Field::LaneOffsetM, Field::Throttle, Field::Brake})
      vehicle_invalid += !s.valid(f);
  }
  EXPECT_NEAR(eye_invalid / double(n), 0.2, 0.015);
  EXPECT_NEAR(cardiac_invalid / double(n), 0.1, 0.01);
  EXPECT_EQ(sc_invalid, 0);
  EXPECT_EQ(vehicle_invalid, 0);
}

TEST(MonitorSignalModel, VehicleSignalsAreLevelIndependentAndPlausible) {
  SignalParams p;
  p.vehicle_dropout = 0;
  SignalModel m(p, 4);
  VehicleModel v(VehicleParams{3.0, 60.0});
  v.set_setpoint(60.0);
  double lane2 = 0, steer2 = 0, speed = 0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    Sample s;
    m.vehicle(v, 0.1, s);
    lane2 += s[Field::LaneOffsetM] * s[Field::LaneOffsetM];
    steer2 += s[Field::SteeringDeg] * s[Field::SteeringDeg];
    speed += s[Field::SpeedKmh];
    EXPECT_EQ(s[Field::Brake], 0.0f);
    EXPECT_GT(s[Field::Throttle], 0.0f);
  }
  EXPECT_NEAR(std::sqrt(lane2 / n), p.lane_offset_sd_m, 0.02);
  EXPECT_NEAR(std::sqrt(steer2 / n), p.steering_sd_deg, 0.02);
  EXPECT_NEAR(speed / n, 60.0, 0.05);
  // Braking when the set-point drops.
  v.set_setpoint(30.0);
  Sample s;
  m.vehicle(v, 0.1, s);
  EXPECT_GT(s[Field::Brake], 0.0f);
  EXPECT_EQ(s[Field::Throttle], 0.0f);
}

TEST(MonitorVehicleModel, FollowsSetpointWithFirstOrderLag) {
  VehicleModel v(VehicleParams{3.0, 60.0});
  v.set_setpoint(30.0);
  double km = 0;
  for (int k = 0; k < 30; ++k) km += v.advance(0.1);  // 3 s = one time constant
  EXPECT_NEAR(v.speed_kmh(), 30.0 + 30.0 * std::exp(-1.0), 1e-9);
  // Exact distance: (30*3 + 30*3*(1 - e^-1)) km/h*s.
  EXPECT_NEAR(km, (30.0 * 3 + 30.0 * 3 * (1 - std::exp(-1.0))) / 3600.0, 1e-12);
  for (int k = 0; k < 300; ++k) v.advance(0.1);
  EXPECT_NEAR(v.speed_kmh(), 30.0, 1e-3);  // 33 s: settled
  EXPECT_LT(v.accel_mps2(), 0.0);
  // One big step equals many small ones (the integral is exact, not discretised).
  VehicleModel a(VehicleParams{3.0, 0.0}), b(VehicleParams{3.0, 0.0});
  a.set_setpoint(60);
  b.set_setpoint(60);
  double da = a.advance(10.0), db = 0;
  for (int k = 0; k < 1000; ++k) db += b.advance(0.01);
  EXPECT_NEAR(da, db, 1e-12);
  EXPECT_NEAR(a.speed_kmh(), b.speed_kmh(), 1e-9);
  EXPECT_EQ(a.advance(0.0), 0.0);
}
