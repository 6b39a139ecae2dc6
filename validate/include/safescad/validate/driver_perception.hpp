// Per-driver perception models for a paired perception-aware prediction
// (docs/validation.md, "Per-driver perception-aware prediction").
//
// An analyser whose errors belong to the driver (the dnn reads some drivers, by their own
// signal offsets, one or two levels low in every episode) is not described by one
// perception model for all drivers: the per-journey values are a mixture over drivers,
// and a few drivers carry most of the nuisance. What can be predicted is each driver's
// journey. So each journey's driver -- the traits the journey's simulator draws from its
// seed -- is first driven again on a scripted calibration drive (same offsets, independent
// sensor noise, the loop's own analyser and pipeline at each speed set-point), the
// detection-lag ("hold") model of that drive is measured, and the journey's prediction is
// the spec's exact value under that driver's model. The comparison is then paired: per
// journey, measured - predicted, whose mean must be 0.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/synth/spec.hpp"
#include "safescad/validate/loop.hpp"

namespace safescad::validation {

struct CalibrationSettings {
  double segment_s = 60;  ///< journey seconds per level of the script A S I S A I A
  int rounds = 4;         ///< times the script is driven at each speed
  /// Mixed into the journey seed for the calibration drive's sensor noise (so the drive is
  /// independent of the journey's own samples, but reproducible).
  uint64_t noise_salt = 0xca11b7a7e5eedULL;
  /// false: hold model (one catch-up per change, rate 1 / mean lag per speed); true: step
  /// model (the report moves one level per redraw, as the analyser publishes A -> S -> I;
  /// rate per speed and true level = report steps towards that level / their total time).
  bool step = false;
  /// With step: the fraction of multi-level catch-ups that pass the level between, as
  /// measured for the driver (per speed; synth's step_fraction) instead of 1 (always).
  bool measured_step_fraction = false;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

struct DriverCalibration {
  uint64_t seed = 0;  ///< the journey seed whose driver was calibrated
  /// counts[v][true level][published A, S, I, UNKNOWN], after the feature window settles.
  std::vector<std::array<std::array<uint64_t, 4>, 3>> counts;
  std::vector<double> lag_mean_s;  ///< per speed: mean time from a true change to the new level's usual report
  std::vector<uint64_t> lag_n;     ///< per speed: changes that went into lag_mean_s
  /// step model: per speed and true level (v * 3 + l), report steps towards l and their total time.
  std::vector<uint64_t> steps;
  std::vector<double> step_time_s;
  /// per speed: changes whose usual reports are two levels apart (A <-> I for a driver read
  /// right), and how many of them published the level between before the final one.
  std::vector<uint64_t> two_level, two_level_via_middle;
  synth::Perception model;  ///< counts per speed; hold: redraw rate 1 / lag_mean_s[v]; step: steps / step time
  nlohmann::json to_json() const;
};

/// Drives journey seed `journey_seed`'s driver on the calibration script at each of the
/// execute stage's speed set-points (setup.execute.speeds_kmh, speed level v) with a fresh
/// analyser (setup.make_analyser) and pipeline (setup.analyse), and measures its hold model
/// for `spec` (levels and speed names). A speed where no change was ever followed by a
/// change of the report gets the mean lag of the other speeds, or the analyser window's
/// length when there is none. Throws std::invalid_argument for unusable settings.
DriverCalibration calibrate_driver(const LoopSetup& setup, const synth::Spec& spec, uint64_t journey_seed,
                                   const CalibrationSettings& settings);

/// calibrate_driver for seeds first_seed .. first_seed + count - 1 on `threads` threads
/// (results in seed order, independent of the thread count).
std::vector<DriverCalibration> calibrate_drivers(const LoopSetup& setup, const synth::Spec& spec, uint64_t first_seed,
                                                 int count, const CalibrationSettings& settings, int threads = 2);

}  // namespace safescad::validation
