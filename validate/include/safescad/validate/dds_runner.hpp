// The DDS mode of closed-loop validation: every journey runs the four real stage
// processes (safescad-monitor, -analyse, -plan, -execute) on a private DDS domain with the
// loopback Cyclone configuration, in accelerated journey time, started like safescad-up
// starts them (downstream first, one shared epoch). The journey's values come from the
// stages' stats files (the monitor's journey account, execute's events, plan's wake-ups).
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "safescad/validate/loop.hpp"

namespace safescad::validation {

struct DdsOptions {
  std::string bin_dir;          ///< where safescad-<stage> are
  std::string config_dir;       ///< monitor.toml ... execute.toml (missing files: built-in defaults)
  std::string controller_file;  ///< empty: the planner's built-in default table
  std::string analyser = "oracle";
  double journey_s = 14400;
  double time_scale = 100;
  double startup_s = 1.5;  ///< real seconds for discovery before journey time 0
  int parallel = 1;        ///< journeys run concurrently (each on its own domain)
  int first_domain = -1;   ///< -1: derived from the pid (distinct across processes)
  std::string work_dir;    ///< logs and stats; empty: a new directory in /tmp
  bool keep_logs = false;  ///< keep work_dir after a successful run
  int speeds = 2;          ///< q (sizes the empty confusion matrix of a DDS journey)
  /// > 0: the execute stage runs with this take-over window tau (an execute.toml derived
  /// from config_dir's, with takeover_window_s replaced, is written to each journey's dir).
  double takeover_window_s = 0;
  /// A journey with host stalls (JourneyResult::host_stalls) is run again with the same
  /// seed, up to this many more times; the last run counts. 0: every journey runs once.
  int rerun_stalled = 0;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Runs journeys with seeds first_seed .. first_seed + journeys - 1; results in seed
/// order. `progress` (optional) is called after each finished journey. Throws
/// std::runtime_error naming the stage, its exit code and its log when a journey fails.
/// The confusion matrix of a DDS journey is empty (the analyser's classifications are
/// not observed; the in-process mode measures it with the same analyser library).
std::vector<JourneyResult> run_dds_journeys(const DdsOptions& o, int journeys, uint64_t first_seed,
                                            const std::function<void(int done, int total)>& progress = {});

/// A journey's result from the stages' stats files (exposed for tests). `analyse` gives
/// the host stalls (its input stale before the journey's end); empty: none counted.
JourneyResult journey_from_stats(uint64_t seed, const nlohmann::json& monitor, const nlohmann::json& plan,
                                 const nlohmann::json& execute, int speeds,
                                 const nlohmann::json& analyse = nlohmann::json::object());

}  // namespace safescad::validation
