// Synthetic driver signals for the analyse stage's own tests and evaluation tool: a
// driver at a given level produces samples whose per-level means match the monitor's
// simulator calibration, plus per-driver offsets, sensor noise and dropouts. This is test
// support, not a driver model: the loop's simulator lives in monitor/.
#pragma once
#include <cstdint>
#include <random>
#include <string>

#include "safescad/topics.hpp"

namespace safescad::analyse {

struct SyntheticSettings {
  double rate_hz = 100.0;      // samples per journey second
  double noise = 1.0;          // scales every per-sample noise sd (0: noiseless)
  double driver_spread = 1.0;  // scales the per-driver offsets (0: everyone is the population mean)
  double dropout = 0.0;        // per-field probability that a sample's field is flagged invalid
};

/// Per-level population means (A, S, I), as the monitor's simulator is calibrated.
struct LevelMeans {
  double gaze_sd_deg, fixation_ms, pupil_mm, perclos, heart_rate_bpm, rmssd_ms, skin_conductance_us;
};
LevelMeans level_means(Level l) noexcept;

class SyntheticDriver {
 public:
  SyntheticDriver(uint64_t seed, const SyntheticSettings& s = {}, std::string vehicle = "vehicle-1");
  /// The next sample at journey time t_ns (the caller advances time by 1/rate_hz).
  msg::SensorSample next(Level level, int64_t t_ns);
  int64_t period_ns() const noexcept { return static_cast<int64_t>(1e9 / s_.rate_hz); }

 private:
  double n(double sd) { return sd * s_.noise * std::normal_distribution<double>(0.0, 1.0)(rng_); }
  SyntheticSettings s_;
  std::string vehicle_;
  std::mt19937_64 rng_;
  Stamper stamper_;
  // Per-driver offsets, drawn once.
  double off_gaze_factor_, off_fixation_, off_pupil_, off_hr_, off_sc_;
  // Heart-beat state: rr_ms is the last inter-beat interval until the next beat.
  double next_beat_ns_ = 0.0;
  float rr_ = 800.0f;
};

}  // namespace safescad::analyse
