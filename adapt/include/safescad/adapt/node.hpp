// The adaptation node (ROS 2 component style): the DDS wiring of the Adapter, the table
// trust, candidate tables, the state file and the stats; safescad-adapt's main only runs it
// under the shared stage runtime (common/stage.hpp).
#pragma once
#include <string>

#include "safescad/stage.hpp"

namespace safescad::adapt {

struct NodeOptions {
  std::string table_file;  ///< the table the planner runs at start (overrides table_file)
  std::string state_file;  ///< overrides state_file
};

/// Runs the adaptation process until shutdown; returns the exit code.
int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown);

}  // namespace safescad::adapt
