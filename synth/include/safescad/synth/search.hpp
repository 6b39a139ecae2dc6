// Multi-objective search over the integer option vectors: our own NSGA-II (seeded,
// reproducible for any thread count, memoised on controller equivalence), with an
// O(N log N log F) three-objective non-dominated sort, crowding distance and an
// O(N log N) three-dimensional hypervolume. docs/synthesis.md says why not pagmo2.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "safescad/synth/evaluate.hpp"

namespace safescad::synth {

/// Objectives in minimisation form: nuisance, -progress, risk.
using Point = std::array<double, 3>;

/// Rank (0 = non-dominated) of every point; equal points share a rank.
std::vector<int> nondominated_ranks(const std::vector<Point>& f);
/// The same, also flagging every point equal to an earlier one (by index) in `copies`.
std::vector<int> nondominated_ranks(const std::vector<Point>& f, std::vector<char>& copies);
/// The textbook O(M N^2) reference (tests and benchmarks only).
std::vector<int> nondominated_ranks_naive(const std::vector<Point>& f);
/// Crowding distance of the points `members` (one front); boundary points get infinity.
/// Points equal to an earlier member get 0 (duplicates add no diversity).
std::vector<double> crowding_distance(const std::vector<Point>& f, const std::vector<int>& members);
/// Volume dominated by `points` inside the box below `ref` (minimisation).
double hypervolume3(std::vector<Point> points, const Point& ref);
bool dominates(const Point& a, const Point& b) noexcept;

/// Maps objective values into [0, 1]^3 (0 best) by the spec's own bounds: nuisance / (T max
/// nuisance rate), (T max progress rate - progress) / (T (max - min progress rate)), risk /
/// (T max risk rate). The hypervolume reference point is (1, 1, 1) in these units.
struct Normalisation {
  Point offset{}, scale{};
  static Normalisation from_spec(const Spec& s);
  Point operator()(const std::array<double, 3>& nuisance_progress_risk) const noexcept;
};

struct Individual {
  Options options;
  std::array<double, 3> value{};  ///< nuisance, progress, risk
  std::array<double, 3> bound{};  ///< certified evaluation bound per objective
  Point f() const noexcept { return {value[0], -value[1], value[2]}; }
};

struct SearchProgress {
  int generation = 0, generations = 0;
  long evaluations = 0;         ///< requested (population x generations)
  long unique_evaluations = 0;  ///< paid for (cache misses)
  int front_size = 0;
  double hypervolume = 0;       ///< normalised, of the current first front
  double seconds = 0;
  /// Wall time split: evaluation batches (parallel), selection/sorting, variation.
  double seconds_evaluating = 0, seconds_selecting = 0, seconds_varying = 0;
};

struct SearchSettings {
  int population = 100;             ///< N (rounded up to even)
  int generations = 100;            ///< G (offspring generations after the initial one)
  uint64_t seed = 1;                ///< everything random derives from this
  int threads = 2;                  ///< evaluation threads (results do not depend on it)
  double crossover_probability = 0.9;  ///< uniform crossover per pair
  double mutation_probability = -1;    ///< per gene; < 0 means 1 / option_count
  EvalSettings eval{};              ///< evaluator settings (epsilon, method)
  int hypervolume_every = 10;       ///< progress: recompute the front's hypervolume every k generations
  /// true: the result front is the non-dominated set of every controller evaluated (an
  /// external archive); false: the final population's first front (textbook NSGA-II).
  bool archive = true;
  /// Archive cap: above 1.25 x this many members it is thinned to this many by crowding
  /// distance (extremes kept), so large searches stay fast and write a bounded front.
  int archive_limit = 10000;
  /// Called after every generation from the search thread (progress display).
  std::function<void(const SearchProgress&)> on_generation;
};

struct SearchResult {
  std::vector<Individual> population;  ///< final population
  std::vector<Individual> front;       ///< non-dominated, one per distinct point, by nuisance (see archive)
  SearchProgress stats;
  double max_relative_bound = 0;       ///< over every evaluation made
};

SearchResult nsga2(const DesignSpace& ds, const SearchSettings& settings);

/// Picks the controller to deploy: among front members meeting the bounds (NaN = none), the
/// knee point, i.e. the member closest (Euclidean) to the ideal point after scaling each
/// objective to [0, 1] over the eligible members. Returns -1 if none is eligible.
struct Choice {
  double max_nuisance = std::numeric_limits<double>::quiet_NaN();
  double min_progress = std::numeric_limits<double>::quiet_NaN();
  double max_risk = std::numeric_limits<double>::quiet_NaN();
};
int choose_default(const std::vector<Individual>& front, const Choice& c);

}  // namespace safescad::synth
