#include "safescad/monitor/driver_model.hpp"

#include <algorithm>
#include <cmath>

namespace safescad::monitor {

SignalModel::SignalModel(const SignalParams& p, uint64_t seed) : p_(p), rng_(seed) {
  traits_.gaze_y_deg = normal(0, p_.driver_gaze_y_sd_deg);
  traits_.fixation_ms = normal(0, p_.driver_fixation_sd_ms);
  traits_.pupil_mm = normal(0, p_.driver_pupil_sd_mm);
  traits_.heart_rate_bpm = normal(0, p_.driver_hr_sd_bpm);
  traits_.skin_conductance_us = normal(0, p_.driver_sc_sd_us);
  lane_offset_ = normal(0, p_.lane_offset_sd_m);
}

SignalModel::SignalModel(const SignalParams& p, const DriverTraits& traits, uint64_t noise_seed)
    : p_(p), rng_(noise_seed), traits_(traits) {
  lane_offset_ = normal(0, p_.lane_offset_sd_m);
}

void SignalModel::physiology(Level level, Sample& s) {
  const LevelSignature& sig = kLevelSignatures[static_cast<size_t>(std::clamp(static_cast<int>(level), 0, 2))];
  if (chance(p_.eye_dropout)) {
    for (Field f : {Field::GazeX, Field::GazeY, Field::FixationMs, Field::PupilMm, Field::EyeClosure}) s.invalidate(f);
  } else {
    s.set(Field::GazeX, static_cast<float>(normal(0.0, sig.gaze_x_sd_deg)));
    s.set(Field::GazeY, static_cast<float>(normal(kGazeYMeanDeg + traits_.gaze_y_deg, sig.gaze_x_sd_deg / 2)));
    // Log-normal with mean m and coefficient of variation cv: sigma^2 = ln(1 + cv^2), mu = ln m - sigma^2/2.
    const double m = std::max(50.0, sig.fixation_ms + traits_.fixation_ms);
    const double s2 = std::log1p(p_.fixation_cv * p_.fixation_cv);
    s.set(Field::FixationMs, static_cast<float>(std::exp(normal(std::log(m) - s2 / 2, std::sqrt(s2)))));
    s.set(Field::PupilMm,
          static_cast<float>(std::clamp(normal(sig.pupil_mm + traits_.pupil_mm, p_.pupil_noise_mm), 1.5, 9.0)));
    // PERCLOS: closure > 0.8 in exactly a `perclos` fraction of samples.
    const double u = std::uniform_real_distribution<double>(0.0, 1.0)(rng_);
    double closure;
    if (chance(sig.perclos))
      closure = 0.81 + 0.19 * (1.0 - u);  // (0.81, 1]: clearly above 0.8 even as a float
    else
      closure = std::clamp(std::abs(normal(0.1, 0.08)), 0.0, 0.75);
    s.set(Field::EyeClosure, static_cast<float>(std::min(closure, 1.0)));
  }
  if (chance(p_.cardiac_dropout)) {
    s.invalidate(Field::HeartRate);
    s.invalidate(Field::RrMs);
  } else {
    const double hr_mean = sig.heart_rate_bpm + traits_.heart_rate_bpm;
    s.set(Field::HeartRate, static_cast<float>(std::max(30.0, normal(hr_mean, p_.hr_noise_bpm))));
    // Independent beat-to-beat variation of sd rmssd/sqrt(2): successive differences then
    // have RMS = rmssd.
    s.set(Field::RrMs, static_cast<float>(std::max(250.0, normal(60000.0 / hr_mean, sig.rmssd_ms / std::sqrt(2.0)))));
  }
  if (chance(p_.eda_dropout))
    s.invalidate(Field::SkinConductance);
  else
    s.set(Field::SkinConductance,
          static_cast<float>(
              std::max(0.1, normal(sig.skin_conductance_us + traits_.skin_conductance_us, p_.sc_noise_us))));
}

void SignalModel::vehicle(const VehicleModel& v, double dt_s, Sample& s) {
  const double a = v.accel_mps2();
  const double speed = v.speed_kmh();
  s.set(Field::SpeedKmh, static_cast<float>(std::max(0.0, normal(speed, p_.speed_noise_kmh))));
  // The ALKS steers: steering and lane offset are small and independent of the driver.
  s.set(Field::SteeringDeg, static_cast<float>(normal(0.0, p_.steering_sd_deg)));
  const double phi = std::exp(-std::max(dt_s, 0.0) / 2.0);  // 2 s correlation time
  lane_offset_ = phi * lane_offset_ + std::sqrt(1 - phi * phi) * normal(0.0, p_.lane_offset_sd_m);
  s.set(Field::LaneOffsetM, static_cast<float>(lane_offset_));
  // Throttle holds the cruise (rolling + air resistance, roughly proportional to speed) and
  // adds acceleration; braking only when decelerating harder than coasting does.
  double throttle = 0, brake = 0;
  if (a < -0.3)
    brake = std::clamp(-a / 4.0, 0.0, 1.0);
  else if (speed > 0.5)
    throttle = std::clamp(0.25 * speed / 60.0 + std::max(a, 0.0) / 2.5, 0.0, 1.0);
  s.set(Field::Throttle, static_cast<float>(throttle));
  s.set(Field::Brake, static_cast<float>(brake));
  for (Field f : {Field::SpeedKmh, Field::SteeringDeg, Field::LaneOffsetM, Field::Throttle, Field::Brake})
    if (chance(p_.vehicle_dropout)) s.invalidate(f);
}

}  // namespace safescad::monitor
