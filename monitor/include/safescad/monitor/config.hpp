// Configuration of the monitor stage: one TOML file (deploy/config/monitor.toml documents
// every key), strictly validated, overridable from the command line, logged as the
// effective configuration at start.
#pragma once
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "safescad/config.hpp"
#include "safescad/monitor/eye_state.hpp"
#include "safescad/monitor/source.hpp"

namespace safescad::monitor {

struct MonitorConfig {
  std::string source = "sim";  // "sim" (built-in simulator), "replay" (CSV drive) or "camera"
  std::string replay_path;     // CSV file for source = "replay" (with "camera": the non-camera fields)
  std::string record_path;     // write every published sample to this CSV file; empty: off
  double journey_s = 14400.0;  // journey length in journey seconds; 0: until stopped (or replay end)
  int alerts = 2;              // m: alert bits in ActuatorCommand.alerts
  int speeds = 2;              // q: speed levels
  SimParams sim;               // rate, seed, driver rates, script, signals, vehicle, rewards
  CameraParams camera;         // [camera]: device or video, face and eye settings (source = "camera")
};

/// Reads every key from `r` (and its sections) and calls finish() on each; throws
/// StartupError naming file, key and value.
MonitorConfig load_monitor_config(ConfigReader& r);
/// Cross-field checks after command-line overrides (source/replay consistency, ranges).
void validate_monitor_config(const MonitorConfig& c);
/// The effective configuration as JSON, for the start-up log.
nlohmann::json describe(const MonitorConfig& c);

/// Alert combinations as bit strings, a1 first ("00", "10", ...), the config's key form.
std::string alert_key(uint32_t bits, int alerts);

}  // namespace safescad::monitor
