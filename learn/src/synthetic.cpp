#include "safescad/learn/synthetic.hpp"

#include <algorithm>
#include <cmath>

namespace safescad::analyse {

LevelMeans level_means(Level l) noexcept {
  switch (l) {
    case Level::Attentive:
      return {4.0, 350.0, 4.0, 0.03, 75.0, 40.0, 6.0};
    case Level::Semi:
      return {9.0, 500.0, 3.6, 0.10, 70.0, 30.0, 5.0};
    default:
      return {15.0, 900.0, 3.2, 0.30, 64.0, 20.0, 4.0};
  }
}

SyntheticDriver::SyntheticDriver(uint64_t seed, const SyntheticSettings& s, std::string vehicle)
    : s_(s), vehicle_(std::move(vehicle)), rng_(seed) {
  auto g = [&](double sd) { return sd * s_.driver_spread * std::normal_distribution<double>(0.0, 1.0)(rng_); };
  off_gaze_factor_ = std::clamp(1.0 + g(0.1), 0.7, 1.3);
  off_fixation_ = g(40.0);
  off_pupil_ = g(0.12);
  off_hr_ = g(3.0);
  off_sc_ = g(0.4);
}

msg::SensorSample SyntheticDriver::next(Level level, int64_t t_ns) {
  const LevelMeans m = level_means(level);
  msg::SensorSample x{};
  copy_bounded(x.vehicle_id, vehicle_);
  x.stamp = stamper_.next(t_ns);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  x.gaze_x_deg =
      static_cast<float>(std::normal_distribution<double>(0.0, 1.0)(rng_) * m.gaze_sd_deg * off_gaze_factor_);
  x.gaze_y_deg = static_cast<float>(n(3.0));
  x.fixation_ms = static_cast<float>(std::max(50.0, m.fixation_ms + off_fixation_ + n(120.0)));
  x.pupil_mm = static_cast<float>(std::clamp(m.pupil_mm + off_pupil_ + n(0.25), 1.5, 8.0));
  x.eye_closure = static_cast<float>(u(rng_) < m.perclos ? std::clamp(0.9 + n(0.04), 0.81, 1.0)
                                                         : std::clamp(0.15 + n(0.08), 0.0, 0.7));
  const double hr = m.heart_rate_bpm + off_hr_ + n(1.5);
  x.heart_rate_bpm = static_cast<float>(hr);
  if (static_cast<double>(t_ns) >= next_beat_ns_) {
    // Independent beat-to-beat variation of sd rmssd / sqrt(2): successive differences have RMS rmssd.
    rr_ = static_cast<float>(60000.0 / (m.heart_rate_bpm + off_hr_) + n(m.rmssd_ms / std::sqrt(2.0)));
    next_beat_ns_ = static_cast<double>(t_ns) + static_cast<double>(rr_) * 1e6;
  }
  x.rr_ms = rr_;
  x.skin_conductance_us = static_cast<float>(std::max(0.1, m.skin_conductance_us + off_sc_ + n(0.3)));
  x.speed_kmh = static_cast<float>(std::clamp(60.0 + n(0.8), 0.0, 300.0));
  x.steering_deg = static_cast<float>(n(2.5));
  x.lane_offset_m = static_cast<float>(n(0.15));
  x.throttle = static_cast<float>(std::clamp(0.3 + n(0.03), 0.0, 1.0));
  x.brake = 0.0f;
  uint32_t mask = (1u << 13) - 1u;
  if (s_.dropout > 0.0)
    for (int i = 0; i < 13; ++i)
      if (u(rng_) < s_.dropout) mask &= ~(1u << i);
  x.valid_mask = mask;
  x.truth_valid = true;
  x.true_level = static_cast<safescad_msg_Level>(static_cast<int>(level));
  return x;
}

}  // namespace safescad::analyse
