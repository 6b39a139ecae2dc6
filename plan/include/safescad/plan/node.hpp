// The planner node (ROS 2 component style): the DDS wiring of plan::Controller, the table
// trust, the resume from the effectors' last command and the stats; safescad-plan's main
// only runs it under the shared stage runtime (common/stage.hpp).
#pragma once
#include <string>

#include "safescad/stage.hpp"

namespace safescad::plan {

struct NodeOptions {
  std::string table_file;  ///< overrides table_file in the configuration
  std::string state_dir;   ///< overrides state_dir
  double hang_at_s = -1;   ///< fault injection (tests): the loop hangs at this journey time (< 0: never)
};

/// Runs the planner until shutdown; returns the exit code (throws StartupError on bad
/// configuration).
int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown);

}  // namespace safescad::plan
