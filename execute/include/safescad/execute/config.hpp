// safescad-execute configuration (execute.toml); documented in deploy/config/execute.toml.
#pragma once
#include <string>

#include "safescad/execute/executor.hpp"

namespace safescad::execute {
/// Reads and validates `path` (empty: defaults); throws StartupError naming key and value.
ExecuteConfig load_execute_config(const std::string& path);
}  // namespace safescad::execute
