// The synthesiser's exact prediction for a controller: R{nuisance}, R{progress},
// R{risk}[C<=T] of the design-space CTMC (synth library, deviation method, certified bound),
// with the spec's journey length replaced by the validated journey length T. And the check
// that the simulated loop and the spec describe the same instance (driver rates, rewards,
// speeds), so a prediction is never compared with journeys of another driver by accident.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/synth/evaluate.hpp"
#include "safescad/synth/spec.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/stats.hpp"

namespace safescad::validation {

inline constexpr std::array<const char*, 3> kObjectives = {"nuisance", "progress", "risk"};

struct Prediction {
  std::array<double, 3> value{};  ///< nuisance, progress (km), risk over [0, T]
  std::array<double, 3> bound{};  ///< certified bound on |value - exact|
  double journey_s = 0;
  std::string spec_id;
  std::string method;
  int states = 0;
  double planning_rate = 0;  ///< mu of the model evaluated (1/s)
  /// With an MRM model in the spec (with_mrm: the run's take-over window): the expected
  /// number of MRMs per journey and its certified bound; `value[2]` is then the risk WITHOUT
  /// the risk_mrm impulses (the loop's journey account has none), `risk_with_impulses` the
  /// synthesiser's risk objective.
  std::optional<double> mrms;
  double mrms_bound = 0;
  double risk_with_impulses = 0;
  double takeover_window_s = 0;  ///< tau of the MRM model (0: none)
  int mrm_phases = 0;            ///< Erlang phases of the MRM model
};

/// MRMs per journey: the prediction against the journeys' counts.
struct MrmComparison {
  double predicted = 0, bound = 0;
  double takeover_window_s = 0;
  int phases = 0;
  Summary measured;    ///< per-journey MRM counts, Student-t interval
  uint64_t total = 0;  ///< MRMs over all journeys
  bool inside() const noexcept { return measured.lo <= predicted + bound && predicted - bound <= measured.hi; }
  nlohmann::json to_json() const;
  std::string line() const;  ///< one line for the table
};
/// Throws std::invalid_argument when the prediction has no MRM model.
MrmComparison compare_mrms(const Prediction& p, const std::vector<JourneyResult>& journeys, double confidence);

/// `spec` with journey_length = journey_s (validated). Throws synth::SpecError.
synth::Spec with_journey_length(synth::Spec spec, double journey_s);
/// `spec` with planning_rate = mu (validated): the loop-matched model, whose controller
/// reacts as fast as the loop does (docs/validation.md, "Systematic differences").
synth::Spec with_planning_rate(synth::Spec spec, double mu);
/// `spec` with the MRM model of take-over window tau (s) and `phases` Erlang phases
/// (docs/synthesis.md, "Minimum-risk manoeuvres"), validated: predict() then also gives the
/// MRMs per journey and the risk as the loop accrues it. Throws synth::SpecError.
synth::Spec with_mrm(synth::Spec spec, double tau, int phases = synth::kDefaultMrmPhases);
/// The planning rate matching the loop's reaction: 1 / (journey seconds from a sample to
/// the command it causes, four hops), capped at 1000 /s for a loop without delays.
double loop_planning_rate(const LoopDelays& d) noexcept;
/// Evaluates `table` on `spec` over [0, journey_s]. Throws std::invalid_argument when the
/// table's dimensions are not the spec's.
Prediction predict(const synth::Spec& spec, const ControllerTable& table, double journey_s, double epsilon = 1e-10);

/// Differences between what the loop simulates and what the spec models (driver rates,
/// reward rates, progress per speed vs the execute stage's set-points, dimensions), one
/// line each; empty when they agree to a relative 1e-9.
std::vector<std::string> instance_mismatches(const synth::Spec& spec, const LoopSetup& setup);

/// The simulator's driver with the spec's driver rates (a population member's driver in the
/// loop). Throws std::invalid_argument when the spec's levels are not the simulator's three.
monitor::DriverRates driver_rates_of(const synth::Spec& spec);

}  // namespace safescad::validation
