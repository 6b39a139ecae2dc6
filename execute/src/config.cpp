#include "safescad/execute/config.hpp"

#include "safescad/config.hpp"

namespace safescad::execute {

ExecuteConfig load_execute_config(const std::string& path) {
  ExecuteConfig c;
  auto r = ConfigReader::from_file(path);
  r.get("takeover_window_s", c.takeover_window_s, 0.1, 600.0);
  r.get("speeds_kmh", c.speeds_kmh);
  r.get("alert_effectors", c.alert_effectors);
  r.get("safe_alerts", c.safe_alerts);
  r.get("safe_speed_level", c.safe_speed_level);
  r.get("planner_stop_grace_s", c.planner_stop_grace_s, 0.001, 600.0);
  {
    auto s = r.section("dimensions");
    s.get("levels", c.dims.levels, 2, 8);
    s.get("alerts", c.dims.alerts, 0, 6);
    s.get("speeds", c.dims.speeds, 1, 8);
    s.finish();
  }
  r.finish();
  try {
    validate(c);
  } catch (const StartupError& e) {
    throw StartupError("configuration " + r.where() + ": " + e.what());
  }
  return c;
}

}  // namespace safescad::execute
