// The journey summary: merges the stats files the four stages write at exit into one
// report (objectives accrued, events, messages per topic, resources per stage).
#pragma once
#include <map>
#include <string>

#include <nlohmann/json.hpp>

namespace safescad::launcher {

struct StageResources {
  long peak_rss_kib = 0;
  double cpu_s = 0;
  int exit_code = -1;  // -1: did not exit by itself
};

/// stats: stage name ("monitor", "analyse", "plan", "execute") -> its stats JSON (may be
/// missing when a stage died). Topic counters are merged: "sent" from the writer's
/// stage, received/lost per reading stage.
nlohmann::json compose_summary(const std::map<std::string, nlohmann::json>& stats,
                               const std::map<std::string, StageResources>& resources, const nlohmann::json& run_info);

/// Human-readable table of a summary.
std::string format_summary(const nlohmann::json& summary);

}  // namespace safescad::launcher
