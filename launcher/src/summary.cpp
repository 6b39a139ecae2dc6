#include "safescad/launcher/summary.hpp"

#include <cstdio>
#include <sstream>

namespace safescad::launcher {

namespace {
// Per-topic counters summed over the stages (each counter is reported by the side that
// sees it: sent/blocked by the writer's stage, received/lost/deadline by each reader's).
constexpr const char* kSummedCounters[] = {
    "sent",       "send_failures", "blocked_writes",  "write_timeouts",    "received",          "lost",
    "duplicates", "rejected",      "deadline_missed", "deadline_episodes", "liveliness_changes"};

double num(const nlohmann::json& j, const char* k, double dflt = 0) {
  return j.is_object() && j.contains(k) && j[k].is_number() ? j[k].get<double>() : dflt;
}
}  // namespace

nlohmann::json compose_summary(const std::map<std::string, nlohmann::json>& stats,
                               const std::map<std::string, StageResources>& resources, const nlohmann::json& run_info) {
  nlohmann::json s = run_info;
  auto get = [&](const std::string& stage) -> const nlohmann::json& {
    static const nlohmann::json empty = nlohmann::json::object();
    auto it = stats.find(stage);
    return it == stats.end() ? empty : it->second;
  };
  const auto& mon = get("monitor");
  const auto& ex = get("execute");
  const nlohmann::json journey = mon.value("journey", nlohmann::json::object());
  s["journey_simulated_s"] = num(journey, "sim_seconds");
  s["nuisance"] = num(journey, "nuisance");
  s["progress_km"] = num(journey, "progress_km");
  s["risk"] = num(journey, "risk");
  s["level_changes"] = static_cast<uint64_t>(num(journey, "level_changes"));
  s["time_in_level_s"] = journey.value("time_in_level_s", nlohmann::json::object());
  s["alerts_raised"] = static_cast<uint64_t>(num(ex, "alerts_raised"));
  s["transition_demands"] = static_cast<uint64_t>(num(ex, "transition_demands"));
  s["mrms"] = static_cast<uint64_t>(num(ex, "mrms"));
  s["events"] = ex.value("events", nlohmann::json::array());
  if (const auto& pl = get("plan"); pl.contains("active_table")) s["active_table"] = pl["active_table"];
  if (const auto& pl = get("plan"); pl.contains("table_swaps")) s["table_swaps"] = pl["table_swaps"];
  if (const auto& ad = get("adapt"); ad.contains("tables_published"))
    s["adaptation"] = {{"observed_s", num(ad, "observed_seconds")},
                       {"deviations", static_cast<uint64_t>(num(ad, "deviations"))},
                       {"tables_published", static_cast<uint64_t>(num(ad, "tables_published"))},
                       {"tables_confirmed", static_cast<uint64_t>(num(ad, "tables_confirmed"))},
                       {"running_table", ad.value("running_table", nlohmann::json::object())}};

  // Merge topic counters: the stage that sends a topic reports "sent"; every stage that
  // receives it reports its own received/lost.
  nlohmann::json topics = nlohmann::json::object();
  for (const auto& [stage, j] : stats) {
    if (!j.contains("topics")) continue;
    for (auto it = j["topics"].begin(); it != j["topics"].end(); ++it) {
      auto& t = topics[it.key()];
      if (!t.contains("sent")) {
        for (const char* k : kSummedCounters) t[k] = 0;
        t["by_stage"] = nlohmann::json::object();
      }
      const auto& c = it.value();
      for (const char* k : kSummedCounters) t[k] = t[k].get<uint64_t>() + c.value(k, uint64_t{0});
      t["by_stage"][stage] = c;
    }
  }
  s["topics"] = topics;
  nlohmann::json st = nlohmann::json::object();
  for (const auto& [stage, r] : resources)
    st[stage] = {{"peak_rss_mib", static_cast<double>(r.peak_rss_kib) / 1024.0},
                 {"cpu_s", r.cpu_s},
                 {"exit_code", r.exit_code},
                 {"stats_written", stats.count(stage) > 0}};
  s["stages"] = st;
  return s;
}

std::string format_summary(const nlohmann::json& s) {
  std::ostringstream o;
  char line[256];
  std::snprintf(line, sizeof line, "journey: %.0f s simulated (time scale %g), analyser %s, seed %s%s\n",
                num(s, "journey_simulated_s"), num(s, "time_scale", 1), s.value("analyser", std::string("?")).c_str(),
                s.contains("seed") ? s["seed"].dump().c_str() : "?",
                s.value("interrupted", false) ? "  [INTERRUPTED]" : "");
  o << line;
  if (s.contains("active_table"))
    o << "controller: " << s["active_table"].value("id", std::string("?")) << " v"
      << s["active_table"].value("version", 0) << "\n";
  std::snprintf(line, sizeof line, "nuisance %.3f   progress %.3f km   risk %.3f\n", num(s, "nuisance"),
                num(s, "progress_km"), num(s, "risk"));
  o << line;
  std::snprintf(line, sizeof line, "level changes %lld   alerts raised %lld   transition demands %lld   MRMs %lld\n",
                static_cast<long long>(num(s, "level_changes")), static_cast<long long>(num(s, "alerts_raised")),
                static_cast<long long>(num(s, "transition_demands")), static_cast<long long>(num(s, "mrms")));
  o << line;
  if (s.contains("adaptation")) {
    const auto& a = s["adaptation"];
    std::snprintf(
        line, sizeof line,
        "adaptation: %.0f s observed, %llu deviation(s), %llu table(s) published, %llu taken by the planner\n",
        num(a, "observed_s"), static_cast<unsigned long long>(num(a, "deviations")),
        static_cast<unsigned long long>(num(a, "tables_published")),
        static_cast<unsigned long long>(num(a, "tables_confirmed")));
    o << line;
  }
  o << "messages:\n";
  std::snprintf(line, sizeof line, "  %-26s %10s %10s %8s %8s %9s %9s %9s\n", "topic", "sent", "received", "lost",
                "blocked", "deadline", "episodes", "liveness");
  o << line;
  if (s.contains("topics"))
    for (auto it = s["topics"].begin(); it != s["topics"].end(); ++it) {
      auto n = [&](const char* k) { return static_cast<unsigned long long>(it.value().value(k, uint64_t{0})); };
      std::snprintf(line, sizeof line, "  %-26s %10llu %10llu %8llu %8llu %9llu %9llu %9llu\n", it.key().c_str(),
                    n("sent"), n("received"), n("lost"), n("blocked_writes"), n("deadline_missed"),
                    n("deadline_episodes"), n("liveliness_changes"));
      o << line;
    }
  o << "  (blocked: writes that waited for a full reliable history or timed out; deadline: raw misses,\n"
       "   episodes: silences they belong to; liveness: liveliness changes seen by readers)\n";
  o << "stages:\n";
  if (s.contains("stages"))
    for (auto it = s["stages"].begin(); it != s["stages"].end(); ++it) {
      std::snprintf(line, sizeof line, "  %-8s peak RSS %6.1f MiB   CPU %7.2f s   exit %d\n", it.key().c_str(),
                    num(it.value(), "peak_rss_mib"), num(it.value(), "cpu_s"),
                    static_cast<int>(num(it.value(), "exit_code", -1)));
      o << line;
    }
  return o.str();
}

}  // namespace safescad::launcher
