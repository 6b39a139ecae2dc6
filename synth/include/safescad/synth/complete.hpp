// Completing the Pareto front (docs/synthesis.md, "Complete fronts"): exhaustive
// enumeration of small design spaces (every controller up to chain equivalence), the
// exact front's distance to a searched one, the structural seeds (stateless controllers,
// escalation/de-escalation ladders, weighted-sum optimal stationary controllers of the
// CTMDP), Pareto local search around a front, and the weak-dominance check a reviewer runs
// on a hand-written controller.
#pragma once
#include <array>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "safescad/synth/search.hpp"

namespace safescad::synth {

/// An exhaustive enumeration refused because the design space is too large.
class DesignSpaceTooLarge : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Calls visit(o) once per controller up to chain equivalence (two controllers are
/// equivalent iff they agree on every option their chain reaches, DesignSpace::
/// equivalence_key), with every unreachable option 0, in a fixed order. Stops when visit
/// returns false. Works for every design space (perception- and MRM-aware too).
void enumerate_controllers(const DesignSpace& ds, const std::function<bool(const Options&)>& visit);
/// How many there are, counting stops at limit + 1.
long count_controllers(const DesignSpace& ds, long limit);

struct ExhaustiveSettings {
  long max_controllers = 3'000'000;  ///< refuse (DesignSpaceTooLarge) above this many
  int threads = 2;                   ///< evaluation threads
  EvalSettings eval{};
};
struct ExhaustiveResult {
  std::vector<Individual> front;  ///< the exact front: non-dominated, one per distinct point
  long controllers = 0;           ///< evaluated (equivalence classes)
  double seconds = 0;
  double max_relative_bound = 0;
  double hypervolume = 0;  ///< spec-normalised, as the search reports it
};
/// Throws DesignSpaceTooLarge naming the size when there are more than max_controllers.
ExhaustiveResult exhaustive_front(const DesignSpace& ds, const ExhaustiveSettings& s);

/// A searched front against the exact one.
struct FrontComparison {
  int exact_points = 0;  ///< distinct points of the exact front
  int found_points = 0;  ///< of them, present in the searched front (relative tolerance)
  double fraction = 0;   ///< found / exact
  double hv_ratio = 0;   ///< hypervolume ratio, spec normalisation (reference (1,1,1))
  /// Hypervolume ratio in the exact front's own box: each objective scaled to [0, 1] from
  /// the exact front's best to its worst value, reference point 1.1 (much more sensitive).
  double hv_ratio_front_box = 0;
};
FrontComparison compare_to_exact(const std::vector<Individual>& exact, const std::vector<Individual>& searched,
                                 const Normalisation& norm, double relative_tolerance = 1e-9);

/// Every stateless controller (one option per acting level, the same for every alert/speed
/// state): C^(n-1) of them; empty when that exceeds `limit`.
std::vector<Options> stateless_controllers(const DesignSpace& ds, long limit);
/// The ladder families: for every maximal chain of alert sets 0 = a_0 < a_1 < ... < a_m
/// (one per order of the m alerts) and for every level independently one rule: escalate
/// (next rung), de-escalate (previous rung) or hold (the rung the current alert set starts
/// from), times a speed rule: keep, one step slower, slowest, nominal. An alert set off the
/// chain counts as the highest rung it contains. Duplicates removed.
std::vector<Options> ladder_controllers(const DesignSpace& ds);

/// Weighted-sum optimal stationary controllers of the CTMDP whose action at each active
/// state is the option (docs/synthesis.md says why the long-run average reward is used):
/// policy iteration per weight vector of the simplex lattice with `divisions` steps, in the
/// spec-normalised objectives. Refused (empty, `skipped` says why) for perception- or
/// MRM-aware design spaces: there the controller does not observe the whole state (the true
/// level, the take-over timer's phase), so an MDP policy is not a controller.
struct WeightedSumSeeds {
  std::vector<Options> controllers;  ///< distinct
  int weights = 0;                   ///< weight vectors solved
  int failed = 0;                    ///< weight vectors whose policy evaluation was singular (multichain)
  int iterations = 0;                ///< policy-iteration steps in all
  std::string skipped;               ///< non-empty: why none were computed
};
WeightedSumSeeds weighted_sum_controllers(const DesignSpace& ds, int divisions = 8);

struct SeedSettings {
  long stateless_limit = 20000;  ///< enumerate the stateless controllers up to this many
  bool ladders = true;
  int weight_divisions = 8;  ///< 0: no weighted-sum seeds
};
struct Seeds {
  std::vector<Options> all;  ///< stateless, then ladders, then weighted-sum (duplicates kept out)
  long stateless = 0, ladders = 0, weighted = 0;
  std::string weighted_skipped;
  double seconds = 0;  ///< building them (their evaluation is counted by the search)
};
Seeds structural_seeds(const DesignSpace& ds, const SeedSettings& s = {});

/// Pareto local search: every single-option change (of an option the chain reaches) of
/// every front member, plus the selected two-option moves when `pairs` (a change that makes
/// a new option reachable, combined with every value of the first such option), evaluated in
/// batches and merged, until no neighbour of any member enters the front ("converged") or
/// `budget` paid evaluations (or 20 x budget requested ones) are spent. `cap` is applied
/// to the front after every merge (the archive rule). Deterministic.
LocalSearchStats pareto_local_search(const DesignSpace& ds, std::vector<Individual>& front, BatchEvaluation& be,
                                     long budget, bool pairs,
                                     const std::function<void(std::vector<Individual>&)>& cap = {});

/// Whether `value` (nuisance, progress, risk) is weakly dominated by a member of `front`:
/// at least as good in every objective, where "as good" allows the two evaluations'
/// certified bounds (`bound` of the controller, each member's own). Among the members that
/// do, the one with the largest smallest normalised improvement.
struct DominanceVerdict {
  bool dominated = false;
  bool equal = false;                   ///< the member's values are the same (within the bounds)
  int member = -1;                      ///< index into front
  std::array<double, 3> improvement{};  ///< member better by: nuisance less, progress more, risk less
};
DominanceVerdict weakly_dominated_by(const std::vector<Individual>& front, const std::array<double, 3>& value,
                                     const std::array<double, 3>& bound, const Normalisation& norm);

}  // namespace safescad::synth
