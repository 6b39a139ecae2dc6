// safescad-plan configuration (plan.toml). Every field has a default; see
// deploy/config/plan.toml for the documented file.
#pragma once
#include <string>

#include "safescad/plan/controller.hpp"

namespace safescad::plan {

struct PlanConfig {
  ControllerConfig controller{};  // [controller] timer_period_s, [dimensions] levels/alerts/speeds
  std::string table_file;         // controller table loaded at start; empty: the built-in default
  std::string state_dir;          // where a hot-swapped table is persisted for restarts; empty: not persisted
  std::string table_public_key;   // PEM public key tables must be signed with; empty: signatures not checked
};

/// Reads and validates `path` (empty: defaults); throws StartupError naming key and value.
PlanConfig load_plan_config(const std::string& path);

}  // namespace safescad::plan
