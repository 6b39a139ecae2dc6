// The execute node (ROS 2 component style): the DDS wiring of execute::Executor and the
// planner-liveliness supervision; safescad-execute's main only runs it under the shared
// stage runtime (common/stage.hpp).
#pragma once
#include "safescad/stage.hpp"

namespace safescad::execute {

struct NodeOptions {
  double journey_s = 0;  ///< alerts raised and MRMs after it are not counted in the stats (0: no end)
};

/// Runs the execute stage until shutdown; returns the exit code.
int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown);

}  // namespace safescad::execute
