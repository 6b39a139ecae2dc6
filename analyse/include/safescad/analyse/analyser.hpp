// Analyse stage, step 2: the analyser interface and the registry that picks one by name
// from configuration. An analyser turns the window's features (plus the newest sample)
// into an Assessment; the stage wraps that into an Attentiveness message. New analysers
// (the DNN of issue 4) register here and are selected with `analyser = "<name>"`; nothing
// downstream changes, because the planner only reads Attentiveness.level.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/analyse/features.hpp"
#include "safescad/config.hpp"
#include "safescad/topics.hpp"

namespace safescad::analyse {

struct Assessment {
  Level level = Level::Unknown;
  bool robust = false;             // input inside a verified robustness region (dnn); false otherwise
  float intention = -1.0f;         // predicted take-over intention probability; -1: not predicted
  float takeover_time_s = -1.0f;   // predicted take-over time; -1: not predicted
  float takeover_quality = -1.0f;  // predicted take-over quality; -1: not predicted
  bool from_ground_truth = false;  // level is the simulator's truth
};

class Analyser {
 public:
  virtual ~Analyser() = default;
  virtual std::string_view name() const noexcept = 0;
  /// Identifies the model/parameters, e.g. "rules-v1-k50"; at most 32 characters are published.
  virtual std::string model_version() const = 0;
  /// Called once per received sample (after the window was updated). Must not throw and
  /// must not block: it runs on the stage's event loop at up to 1 kHz.
  virtual Assessment assess(const Features& features, const msg::SensorSample& latest) noexcept = 0;
  /// The sensor stream went stale: forget temporal state (debounce, filters).
  virtual void reset() noexcept {}
};

/// Level debouncing for analysers whose raw decision is noisy: a change between A/S/I
/// needs the new level on `k` consecutive evaluations spanning at least `min_ns` of
/// journey time (so the behaviour does not depend on the sensor rate alone). UNKNOWN
/// (cannot judge) is taken at once: the loop treats it as the least attentive level; out
/// of UNKNOWN, `k` evaluations suffice.
class Debouncer {
 public:
  explicit Debouncer(int k = 1, int64_t min_ns = 0) : k_(k < 1 ? 1 : k), min_ns_(min_ns < 0 ? 0 : min_ns) {}
  /// `t_ns`: journey time of the evaluation (the newest sample's).
  Level update(Level raw, int64_t t_ns = 0) noexcept;
  Level current() const noexcept { return current_; }
  void reset() noexcept { current_ = Level::Unknown, candidate_ = Level::Unknown, run_ = 0; }
  int k() const noexcept { return k_; }

 private:
  int k_;
  int64_t min_ns_;
  Level current_ = Level::Unknown;
  Level candidate_ = Level::Unknown;
  int run_ = 0;
  int64_t run_start_ns_ = 0;
};

/// What an analyser's configure step returns: its validated settings, as a factory that
/// builds the analyser (loading model files only if this analyser is selected) and a
/// one-line description for the effective-configuration log.
struct ConfiguredAnalyser {
  std::function<std::unique_ptr<Analyser>()> make;
  std::string description;
};

class AnalyserRegistry {
 public:
  /// Reads and validates the analyser's own [<name>] section (the caller calls finish()).
  /// Throws StartupError on bad values. Must be cheap: it runs for every registered analyser.
  using Configure = std::function<ConfiguredAnalyser(ConfigReader& section)>;
  void add(std::string name, std::string summary, Configure configure);
  bool contains(std::string_view name) const;
  std::vector<std::string> names() const;
  /// "oracle, rules" for messages.
  std::string names_joined() const;
  std::string summary(std::string_view name) const;
  /// Throws StartupError naming the unknown analyser and listing the known ones.
  const Configure& configure(std::string_view name) const;
  /// Builds an analyser with default settings (empty section); throws on an unknown name.
  std::unique_ptr<Analyser> create_default(std::string_view name) const;

 private:
  struct Entry {
    std::string summary;
    Configure configure;
  };
  std::map<std::string, Entry, std::less<>> entries_;
};

/// The analysers shipped with the stage ("oracle", "rules"). The DNN analyser registers here.
AnalyserRegistry builtin_registry();

}  // namespace safescad::analyse
