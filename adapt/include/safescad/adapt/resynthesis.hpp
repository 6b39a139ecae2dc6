// Re-synthesis under the estimated driver rates and the swap rule (docs/adaptation.md).
// The synth library's NSGA-II runs on the estimated spec (small budget, cancellable, in a
// background thread if wanted); the running table is evaluated exactly under the same
// estimate; a candidate is eligible only if it meets the user's bounds (those the shipped
// default was chosen by) and, under the estimate, lowers risk by at least
// min_risk_improvement (relative) while nuisance and progress stay within the stated
// tolerances of the running table's (never worse on all objectives). Candidates are
// the search's front plus a local search from the running table; among the eligible ones
// the knee point is chosen, exactly as synth's choose_default does.
#pragma once
#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "safescad/adapt/estimator.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/synth/search.hpp"

namespace safescad::adapt {

struct ResynthConfig {
  int population = 100;   ///< NSGA-II population (>= 2)
  int generations = 100;  ///< NSGA-II generations (>= 1)
  uint64_t seed = 1;
  int threads = 1;  ///< evaluation threads (1..64): the search shares the car's CPU
  /// Steepest-descent steps on risk from the running table over single-option changes that
  /// keep nuisance and progress no worse (0..1000; 0: NSGA-II front only).
  int local_steps = 30;
  /// The user's bounds (NaN: none). The shipped default was chosen with none
  /// (docs/synthesis.md, "The deployed default"), so none by default.
  synth::Choice choice;
  /// Required relative risk reduction under the estimate, in [0, 1).
  double min_risk_improvement = 0.01;
  /// The price the user accepts for that: nuisance may rise by at most this fraction (>= 0;
  /// 0: no worse) and progress fall by at most this fraction ([0, 1); 0: no worse) relative
  /// to the running table under the same estimate. A riskier driver usually needs more alerts,
  /// so the shipped table is often still Pareto-optimal under the estimate and a rule of
  /// "no worse on every objective" would never swap (docs/adaptation.md).
  double max_nuisance_increase = 0.5;
  double max_progress_loss = 0.01;
  /// Extra relative slack on the nuisance cap and progress floor (rounding), in [0, 1e-3].
  double tolerance = 1e-9;
};
void validate(const ResynthConfig& c);

struct Outcome {
  bool accepted = false;
  bool cancelled = false;
  std::string reason;                    ///< why accepted or not, with the numbers
  std::array<double, 3> running{};       ///< running table under the estimate (nuisance, progress, risk)
  std::array<double, 3> candidate{};     ///< chosen candidate under the estimate (if any)
  std::optional<ControllerTable> table;  ///< the new table (accepted only), sealed and validated
  int front_size = 0;
  int eligible = 0;  ///< front members that passed the rule
  long evaluations = 0;
  double seconds = 0;
};

/// Runs the search synchronously. `cancel` (optional) is polled after every generation.
/// The new table has version running.version + 1, id "adapted-v<version>", spec_id the
/// estimated spec's id and objectives its predictions under the estimate. Throws
/// ConfigError for a bad configuration, std::invalid_argument if the running table does
/// not fit the spec.
Outcome resynthesise(const synth::Spec& estimated, const ControllerTable& running, const ResynthConfig& config,
                     const std::atomic<bool>* cancel = nullptr);

/// resynthesise() on its own thread. Destruction cancels and joins.
class BackgroundResynthesis {
 public:
  BackgroundResynthesis(synth::Spec estimated, ControllerTable running, ResynthConfig config);
  ~BackgroundResynthesis();
  BackgroundResynthesis(const BackgroundResynthesis&) = delete;
  BackgroundResynthesis& operator=(const BackgroundResynthesis&) = delete;
  void cancel() noexcept { cancel_ = true; }
  bool done() const noexcept { return done_; }
  /// The outcome once done (an error in the search becomes a rejected outcome saying so).
  std::optional<Outcome> poll();
  Outcome wait();

 private:
  std::atomic<bool> cancel_{false}, done_{false};
  std::mutex m_;
  Outcome out_;
  std::thread th_;
};

}  // namespace safescad::adapt
