#include "safescad/monitor/sample.hpp"

namespace safescad::monitor {

void to_message(const Sample& s, msg::SensorSample& m) noexcept {
  m.gaze_x_deg = s[Field::GazeX];
  m.gaze_y_deg = s[Field::GazeY];
  m.fixation_ms = s[Field::FixationMs];
  m.pupil_mm = s[Field::PupilMm];
  m.eye_closure = s[Field::EyeClosure];
  m.heart_rate_bpm = s[Field::HeartRate];
  m.rr_ms = s[Field::RrMs];
  m.skin_conductance_us = s[Field::SkinConductance];
  m.speed_kmh = s[Field::SpeedKmh];
  m.steering_deg = s[Field::SteeringDeg];
  m.lane_offset_m = s[Field::LaneOffsetM];
  m.throttle = s[Field::Throttle];
  m.brake = s[Field::Brake];
  m.valid_mask = s.valid_mask;
  m.truth_valid = s.truth.has_value();
  m.true_level = static_cast<safescad_msg_Level>(s.truth ? static_cast<int>(*s.truth) : 0);
}

}  // namespace safescad::monitor
