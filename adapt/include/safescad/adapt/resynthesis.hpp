// Re-synthesis under the estimated driver rates and the swap rule (docs/adaptation.md).
// The synth library's NSGA-II runs on the estimated spec (small budget, cancellable, in a
// background thread if wanted); the running table is evaluated exactly under the same
// estimate; a candidate is eligible only if it meets the user's bounds (those the shipped
// default was chosen by) and, under the estimate, is no worse than the running table on any
// objective and better on risk by at least min_risk_improvement (relative). Among eligible
// front members the knee point is chosen, exactly as synth's choose_default does.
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
  int threads = 1;        ///< evaluation threads (1..64): the search shares the car's CPU
  /// The user's bounds (NaN: none). The shipped default was chosen with none
  /// (docs/synthesis.md, "The deployed default"), so none by default.
  synth::Choice choice;
  /// Required relative risk reduction under the estimate, in [0, 1).
  double min_risk_improvement = 0.01;
  /// "No worse" allows each objective to be worse by its certified evaluation bounds plus
  /// this relative slack (rounding), in [0, 1e-3].
  double tolerance = 1e-9;
};
void validate(const ResynthConfig& c);

struct Outcome {
  bool accepted = false;
  bool cancelled = false;
  std::string reason;                 ///< why accepted or not, with the numbers
  std::array<double, 3> running{};    ///< running table under the estimate (nuisance, progress, risk)
  std::array<double, 3> candidate{};  ///< chosen candidate under the estimate (if any)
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
