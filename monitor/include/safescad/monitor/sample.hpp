// Plain-value sensor sample of the monitor stage: the SensorSample fields without DDS,
// so sources, the CSV format and the tests work on values. Field order = valid_mask bit
// order of idl/safescad.idl (gaze_x = bit 0 .. brake = bit 12).
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "safescad/topics.hpp"

namespace safescad::monitor {

enum class Field : int {
  GazeX = 0,
  GazeY,
  FixationMs,
  PupilMm,
  EyeClosure,
  HeartRate,
  RrMs,
  SkinConductance,
  SpeedKmh,
  SteeringDeg,
  LaneOffsetM,
  Throttle,
  Brake,
};
constexpr int kFieldCount = 13;

/// The SensorSample member names, indexed by Field (also the CSV column names).
constexpr std::array<std::string_view, kFieldCount> kFieldNames = {
    "gaze_x_deg",          "gaze_y_deg", "fixation_ms",  "pupil_mm",      "eye_closure", "heart_rate_bpm", "rr_ms",
    "skin_conductance_us", "speed_kmh",  "steering_deg", "lane_offset_m", "throttle",    "brake"};

struct Sample {
  int64_t t_ns = 0;                        // journey time of the sample
  std::array<float, kFieldCount> value{};  // meaningless where the valid bit is clear
  uint32_t valid_mask = 0;
  std::optional<Level> truth;  // ground truth (simulator, or a replay's true_level)

  float& operator[](Field f) noexcept { return value[static_cast<size_t>(f)]; }
  float operator[](Field f) const noexcept { return value[static_cast<size_t>(f)]; }
  bool valid(Field f) const noexcept { return (valid_mask >> static_cast<int>(f)) & 1u; }
  void set(Field f, float v) noexcept {
    value[static_cast<size_t>(f)] = v;
    valid_mask |= 1u << static_cast<int>(f);
  }
  void invalidate(Field f) noexcept {
    value[static_cast<size_t>(f)] = 0.0f;
    valid_mask &= ~(1u << static_cast<int>(f));
  }
};

constexpr uint32_t kAllValid = (1u << kFieldCount) - 1u;

/// Fills the DDS message (stamp and vehicle id are the caller's).
void to_message(const Sample& s, msg::SensorSample& out) noexcept;

/// What the execute stage last commanded, as the simulator needs it.
struct Command {
  uint32_t alerts = 0;  // a1 is the MSB of m bits
  int speed_level = 0;  // 0 = nominal
  double setpoint_kmh = 60.0;
  bool mrm = false;
  bool operator==(const Command&) const = default;
};

/// Checks and converts a received command: alert bits within m, speed level within q,
/// finite set-point in [0, 300] km/h. The error names the field and value.
Result<Command> command_from_message(const msg::ActuatorCommand& c, int alerts, int speeds);

}  // namespace safescad::monitor
