// The analyse node (ROS 2 component style): the DDS wiring of analyse::Pipeline;
// safescad-analyse's main only runs it under the shared stage runtime (common/stage.hpp).
#pragma once
#include <string>

#include "safescad/stage.hpp"

namespace safescad::analyse {

struct NodeOptions {
  std::string analyser;  ///< overrides the configuration's 'analyser' (empty: as configured)
};

/// Runs the analyse stage until shutdown; returns the exit code.
int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown);

}  // namespace safescad::analyse
