// Analyse stage, the whole per-sample path as plain values: validate the sample, update
// the window, ask the analyser, build the Attentiveness message; and the fail-safe side:
// when no fresh valid sample arrived for `staleness_s` of journey time, publish UNKNOWN
// (repeatedly, every `unknown_period_s`) instead of repeating the last good level. When
// data resumes after a gap longer than the window, window and analyser start afresh.
// main.cpp only moves messages between DDS and this class.
#pragma once
#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/features.hpp"
#include "safescad/config.hpp"
#include "safescad/topics.hpp"

namespace safescad::analyse {

/// The stage's configuration file (deploy/config/analyse.toml).
struct StageSettings {
  std::string analyser = "dnn";        // registered analyser name (--analyser overrides)
  WindowSettings window;               // [window]: length_s, perclos_closure, reversal_gap_deg, beat_gap_s
  double staleness_s = 0.5;            // journey s without a fresh valid sample before UNKNOWN
  double unknown_period_s = 0.25;      // journey s between repeated UNKNOWNs while stale (< the 1 s stream deadline)
  int sensor_queue_depth = 64;         // SensorSample reader history (keep-last) per vehicle
  double reject_log_interval_s = 5.0;  // wall s between log lines about rejected fields (per field)
};

struct LoadedConfig {
  StageSettings stage;
  std::map<std::string, ConfiguredAnalyser> analysers;  // every registered analyser, validated
};

/// Reads the whole file: top-level keys, [window], and one [<analyser>] section per
/// registered analyser (all validated, so a typo in an unused section is still an error).
/// `analyser_override` (from --analyser) replaces the file's choice when not empty.
/// Throws StartupError (unknown keys, bad values, unknown analyser listing the known ones).
LoadedConfig load_config(ConfigReader& cfg, const AnalyserRegistry& registry,
                         const std::string& analyser_override = "");
void validate(const StageSettings& s, const AnalyserRegistry& registry);
std::string describe(const StageSettings& s);

/// Distribution of per-sample processing times (ns), in fixed 100 ns buckets up to 1 ms.
class LatencyHistogram {
 public:
  void add(int64_t ns) noexcept;
  void merge(const LatencyHistogram& o) noexcept;
  uint64_t count() const noexcept { return n_; }
  int64_t quantile(double q) const noexcept;  // upper edge of the bucket holding the q-quantile
  int64_t max() const noexcept { return max_; }
  double mean() const noexcept { return n_ ? static_cast<double>(sum_) / static_cast<double>(n_) : 0.0; }
  nlohmann::json to_json() const;

 private:
  static constexpr int64_t kBucketNs = 100;
  static constexpr size_t kBuckets = 10000;
  std::array<uint64_t, kBuckets + 1> b_{};
  uint64_t n_ = 0;
  int64_t sum_ = 0;
  int64_t max_ = 0;
};

struct PipelineStats {
  uint64_t samples = 0;                                 // samples for this vehicle
  uint64_t other_vehicle = 0;                           // samples for other vehicles (ignored)
  uint64_t samples_with_rejects = 0;                    // samples with at least one out-of-range field
  std::array<uint64_t, kFieldCount> rejected_fields{};  // per field
  uint64_t samples_without_valid = 0;                   // samples with no valid field at all
  uint64_t window_restarts = 0;                         // source time went back by more than the window
  std::array<uint64_t, 4> published{};                  // per Level (A, S, I, unknown)
  uint64_t level_changes = 0;                           // between consecutive published messages
  uint64_t stale_unknowns = 0;                          // UNKNOWNs published because the stream went stale
  uint64_t stale_episodes = 0;                          // times the stream went stale
  LatencyHistogram processing;                          // per-sample processing time
  /// Samples with ground truth (simulator): [true level][published level], for validating analysers.
  std::array<std::array<uint64_t, 4>, 4> truth_confusion{};
  /// Journey time (s) at which each of the first kMaxStaleStarts episodes began: an episode
  /// before the journey's end means the samples stopped mid-journey (a stalled source or
  /// host), one after it is the end of the stream.
  std::vector<double> stale_episode_starts_s;
  static constexpr size_t kMaxStaleStarts = 64;
  nlohmann::json to_json() const;
};

class Pipeline {
 public:
  /// `now_ns` is the journey time at construction: staleness counts from there (or from
  /// journey time 0 if the stage starts before the journey).
  Pipeline(const StageSettings& s, std::unique_ptr<Analyser> analyser, std::string vehicle_id, int64_t now_ns);

  /// One Attentiveness per sample of our vehicle (nullopt: another vehicle's sample).
  /// The message's stamp is complete: origin_wall_ns is the sample's stamp.wall_ns.
  std::optional<msg::Attentiveness> on_sample(const msg::SensorSample& s, int64_t now_ns) noexcept;
  /// Call on every wake-up (including waitset timeouts): an UNKNOWN when the stream is
  /// stale and the repeat period has passed, otherwise nullopt.
  std::optional<msg::Attentiveness> on_tick(int64_t now_ns) noexcept;
  /// Journey ns from now until on_tick may have something to publish (>= 0).
  int64_t time_to_next_tick_ns(int64_t now_ns) const noexcept;

  bool stale(int64_t now_ns) const noexcept { return now_ns - last_fresh_ns_ > staleness_ns_; }
  const PipelineStats& stats() const noexcept { return stats_; }
  const Analyser& analyser() const noexcept { return *analyser_; }
  const FeatureWindow& window() const noexcept { return window_; }
  const Features& last_features() const noexcept { return features_; }

 private:
  msg::Attentiveness make(const Assessment& a, uint64_t source_seq, int64_t origin_wall_ns, int64_t now_ns,
                          int64_t processing_ns) noexcept;
  void enter_stale(int64_t now_ns) noexcept;
  void log_rejects(const msg::SensorSample& s, uint32_t rejected) noexcept;

  StageSettings s_;
  std::unique_ptr<Analyser> analyser_;
  std::string vehicle_;
  std::string model_version_;
  FeatureWindow window_;
  Features features_;
  Stamper stamper_;
  int64_t staleness_ns_;
  int64_t unknown_period_ns_;
  int64_t last_fresh_ns_;
  int64_t last_unknown_ns_ = 0;
  bool in_stale_ = false;
  bool have_published_ = false;
  Level last_level_ = Level::Unknown;
  uint64_t last_seq_ = 0;
  std::array<std::chrono::steady_clock::time_point, kFieldCount> last_reject_log_{};
  std::array<uint64_t, kFieldCount> suppressed_{};
  PipelineStats stats_;
};

}  // namespace safescad::analyse
