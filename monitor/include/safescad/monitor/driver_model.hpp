// The shared physiological signal model: how a driver at level A, S or I looks to the
// sensors. One source of truth for the simulator and for the analyse stage's training-data
// generator (docs/monitor.md lists the numbers). Per-driver offsets are drawn once from the
// seed (inter-driver variability); every sample adds within-driver noise and occasional
// dropouts (valid bit cleared). Vehicle signals come from the VehicleModel, with sensor noise.
#pragma once
#include <array>
#include <cstdint>
#include <random>

#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/vehicle.hpp"

namespace safescad::monitor {

/// Population means per level (index = Level). These exact values are the contract with
/// the analyse stage's `rules` analyser.
struct LevelSignature {
  double gaze_x_sd_deg;  // gaze_x ~ N(0, sd); gaze_y ~ N(-2, sd/2)
  double fixation_ms;    // mean fixation duration
  double pupil_mm;
  double perclos;  // fraction of samples with eye_closure > 0.8
  double heart_rate_bpm;
  double rmssd_ms;  // RMS of successive rr_ms differences
  double skin_conductance_us;
};
constexpr double kGazeYMeanDeg = -2.0;
constexpr std::array<LevelSignature, 3> kLevelSignatures = {{
    {4.0, 350.0, 4.0, 0.03, 75.0, 40.0, 6.0},
    {9.0, 500.0, 3.6, 0.10, 70.0, 30.0, 5.0},
    {15.0, 900.0, 3.2, 0.30, 64.0, 20.0, 4.0},
}};

struct SignalParams {
  // Inter-driver offsets (sd of the per-driver shift, drawn once).
  double driver_gaze_y_sd_deg = 1.0;
  double driver_fixation_sd_ms = 30.0;
  double driver_pupil_sd_mm = 0.12;
  double driver_hr_sd_bpm = 3.0;
  double driver_sc_sd_us = 0.4;
  // Within-driver noise per sample.
  double fixation_cv = 0.30;  // fixation_ms is log-normal with this coefficient of variation
  double pupil_noise_mm = 0.15;
  double hr_noise_bpm = 1.5;
  double sc_noise_us = 0.25;
  // Vehicle sensor noise.
  double speed_noise_kmh = 0.3;
  double steering_sd_deg = 0.5;
  double lane_offset_sd_m = 0.08;  // stationary sd of the lane offset (AR(1), 2 s correlation)
  // Dropout probabilities per sample.
  double eye_dropout = 0.02;       // the eye tracker loses the eyes: gaze, fixation, pupil, closure invalid
  double cardiac_dropout = 0.005;  // heart_rate and rr_ms invalid
  double eda_dropout = 0.005;      // skin_conductance invalid
  double vehicle_dropout = 0.001;  // each vehicle field independently
};

/// One driver's fixed offsets from the population means.
struct DriverTraits {
  double gaze_y_deg = 0, fixation_ms = 0, pupil_mm = 0, heart_rate_bpm = 0, skin_conductance_us = 0;
};

class SignalModel {
 public:
  /// Draws this driver's traits from `seed`.
  SignalModel(const SignalParams& p, uint64_t seed);
  /// The driver with these traits, with its own stream of within-driver noise (e.g. the
  /// driver of a journey seen again on another drive: same offsets, independent noise).
  SignalModel(const SignalParams& p, const DriverTraits& traits, uint64_t noise_seed);
  const DriverTraits& traits() const noexcept { return traits_; }
  const SignalParams& params() const noexcept { return p_; }
  /// Eye, cardiac and electrodermal fields of s for a driver at `level` (A, S or I).
  void physiology(Level level, Sample& s);
  /// Vehicle fields from the model state; dt_s since the previous call (lane-offset dynamics).
  void vehicle(const VehicleModel& v, double dt_s, Sample& s);

 private:
  double normal(double mean, double sd) { return sd > 0 ? std::normal_distribution<double>(mean, sd)(rng_) : mean; }
  bool chance(double p) { return std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < p; }
  SignalParams p_;
  std::mt19937_64 rng_;
  DriverTraits traits_;
  double lane_offset_ = 0;
};

}  // namespace safescad::monitor
