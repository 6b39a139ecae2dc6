#include "safescad/monitor/sample.hpp"

#include <string>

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

Result<Command> command_from_message(const msg::ActuatorCommand& c, int alerts, int speeds) {
  const std::string where = "ActuatorCommand seq " + std::to_string(c.stamp.seq) + ": ";
  if (c.alerts >= (1u << alerts))
    return make_error(where + "alerts " + std::to_string(c.alerts) + " has bits beyond the " + std::to_string(alerts) +
                      " alerts");
  if (c.speed_level >= speeds)
    return make_error(where + "speed_level " + std::to_string(c.speed_level) + " is not below " +
                      std::to_string(speeds));
  if (!(c.speed_setpoint_kmh >= 0.0f && c.speed_setpoint_kmh <= 300.0f))
    return make_error(where + "speed_setpoint_kmh " + std::to_string(c.speed_setpoint_kmh) + " is not in [0, 300]");
  return Command{c.alerts, c.speed_level, c.speed_setpoint_kmh, c.mrm};
}

}  // namespace safescad::monitor
