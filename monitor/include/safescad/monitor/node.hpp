// The monitor node (ROS 2 component style): the DDS wiring of the sensor sources (source.hpp)
// and the journey account; safescad-monitor's main only runs it under the shared stage
// runtime (common/stage.hpp). Each option, when given, overrides monitor.toml.
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "safescad/stage.hpp"

namespace safescad::monitor {

struct NodeOptions {
  std::optional<std::string> source;         ///< sim, replay or camera
  std::optional<std::string> replay;         ///< CSV drive (replay; with camera: the non-camera fields)
  std::optional<int> device;                 ///< camera: V4L2 device index
  std::optional<std::string> video;          ///< camera: a video file
  std::optional<std::string> features_out;   ///< camera: the derived samples as CSV
  std::optional<std::string> record;         ///< every published sample as CSV
  std::optional<double> rate_hz;             ///< sample rate, journey-time Hz
  std::optional<double> journey_s;           ///< journey length (0: until stopped)
  std::optional<uint64_t> seed;              ///< simulator seed
  std::optional<std::string> driver_script;  ///< forced hidden level, "0:A,10:S,30:I"
};

/// Runs the monitor stage until the journey ends or shutdown; returns the exit code.
int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown);

}  // namespace safescad::monitor
