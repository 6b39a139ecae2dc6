#include "safescad/plan/config.hpp"

#include "safescad/config.hpp"

namespace safescad::plan {

PlanConfig load_plan_config(const std::string& path) {
  PlanConfig c;
  auto r = ConfigReader::from_file(path);
  r.get("table_file", c.table_file);
  r.get("state_dir", c.state_dir);
  r.get("table_public_key", c.table_public_key);
  {
    auto s = r.section("controller");
    s.get("timer_period_s", c.controller.timer_period_s, 0.001, 3600.0);
    s.get("stale_after_s", c.controller.stale_after_s, 0.001, 3600.0);
    s.get("startup_grace_s", c.controller.startup_grace_s, 0.0, 60.0);
    s.finish();
  }
  {
    auto s = r.section("dimensions");
    s.get("levels", c.controller.dims.levels, 2, 8);
    s.get("alerts", c.controller.dims.alerts, 0, 6);
    s.get("speeds", c.controller.dims.speeds, 1, 8);
    s.finish();
    if (auto v = validate_dimensions(c.controller.dims); !v)
      throw StartupError("configuration " + path + " [dimensions]: " + v.error().message);
  }
  r.finish();
  return c;
}

}  // namespace safescad::plan
