// The adaptation loop in one object (docs/adaptation.md): feed it the observed level and
// combination; poll it periodically; it tests for deviation from the reference rates (the
// shipped ones at first), starts a background re-synthesis when they deviate, and hands
// back a new controller table when the swap rule accepts one. Every decision is logged with
// its reason. After a re-synthesis (accepted or not) the estimate it used becomes the
// reference, so the same evidence does not trigger again; a new trigger needs the driver to
// deviate from that estimate.
#pragma once
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "safescad/adapt/estimator.hpp"
#include "safescad/adapt/resynthesis.hpp"

namespace safescad::adapt {

struct AdapterConfig {
  EstimatorConfig estimator;
  DeviationConfig deviation;
  ResynthConfig resynth;
  double check_interval_s = 60;  ///< deviation test at most this often (> 0)
  /// true: poll() runs the re-synthesis to completion on the caller's thread (simulations,
  /// where simulated time must not move on while it runs); false: in the background.
  bool synchronous = false;
};
void validate(const AdapterConfig& c);

struct LogEntry {
  double t = 0;
  std::string what;  ///< "deviation", "resynthesis", "swap", "keep", "cancelled"
  std::string reason;
};

class Adapter {
 public:
  Adapter(const synth::Spec& shipped, ControllerTable running, const AdapterConfig& config);
  ~Adapter();
  void observe(double t, int level, int combination) { est_.observe(t, level, combination); }
  /// No observations from t until the next observe() (journey ended, input lost).
  void interrupt(double t) { est_.interrupt(t); }
  /// At time t: maybe test, maybe start or collect a re-synthesis. Returns a new table to
  /// hot-swap (the caller sends it through the normal table path, then calls swapped()).
  std::optional<ControllerTable> poll(double t);
  /// The caller installed `t` (poll()'s table): it becomes the running table.
  void swapped(const ControllerTable& t) { running_ = t; }
  /// A restart: the persisted counts, the reference rates (same dimensions as the shipped
  /// spec) and the number of re-syntheses so far (the suffix of the next estimated spec's
  /// id). Throws std::invalid_argument when they do not fit; nothing changes then. Not
  /// while a re-synthesis runs.
  void restore(const EstimatorCounts& counts, const synth::Spec& reference, int resyntheses);
  /// The caller learnt of another running table (e.g. an operator's, from the topic). A
  /// re-synthesis in progress is cancelled (it started from the old table).
  void replace_running(double now, const ControllerTable& t);
  int resyntheses() const noexcept { return resyntheses_; }
  RateEstimator& estimator() noexcept { return est_; }
  const RateEstimator& estimator() const noexcept { return est_; }
  const ControllerTable& running() const noexcept { return running_; }
  const synth::Spec& reference() const noexcept { return reference_; }
  const std::vector<LogEntry>& log() const noexcept { return log_; }
  /// Deviations found by the last test that triggered a re-synthesis.
  const std::vector<Deviation>& last_deviations() const noexcept { return last_; }
  std::optional<Outcome> last_outcome() const { return outcome_; }
  bool busy() const noexcept { return bg_ != nullptr; }

 private:
  std::optional<ControllerTable> finish(double t, Outcome o);
  AdapterConfig config_;
  RateEstimator est_;
  ControllerTable running_;
  synth::Spec reference_, pending_;
  double next_check_ = 0;
  int resyntheses_ = 0;
  std::unique_ptr<BackgroundResynthesis> bg_;
  std::vector<LogEntry> log_;
  std::vector<Deviation> last_;
  std::optional<Outcome> outcome_;
};

}  // namespace safescad::adapt
