// Multi-objective search over the integer option vectors: our own NSGA-II (seeded,
// reproducible for any thread count, memoised on controller equivalence), with an
// O(N log N log F) three-objective non-dominated sort, crowding distance and an
// O(N log N) three-dimensional hypervolume. docs/synthesis.md says why not pagmo2.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "safescad/synth/evaluate.hpp"
#include "safescad/synth/population.hpp"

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
  double hypervolume = 0;  ///< normalised, of the current first front
  double seconds = 0;
  /// Wall time split: evaluation batches (parallel), selection/sorting, variation.
  double seconds_evaluating = 0, seconds_selecting = 0, seconds_varying = 0;
};

struct SearchSettings {
  int population = 100;                ///< N (rounded up to even)
  int generations = 100;               ///< G (offspring generations after the initial one)
  uint64_t seed = 1;                   ///< everything random derives from this
  int threads = 2;                     ///< evaluation threads (results do not depend on it)
  double crossover_probability = 0.9;  ///< uniform crossover per pair
  double mutation_probability = -1;    ///< per gene; < 0 means 1 / option_count
  EvalSettings eval{};                 ///< evaluator settings (epsilon, method)
  int hypervolume_every = 10;          ///< progress: recompute the front's hypervolume every k generations
  /// true: the result front is the non-dominated set of every controller evaluated (an
  /// external archive); false: the final population's first front (textbook NSGA-II).
  bool archive = true;
  /// Archive cap: above 1.25 x this many members the archive becomes an epsilon-grid archive
  /// (docs/synthesis.md "Archive"): in the spec-normalised objectives it keeps one member per
  /// box of side epsilon = 2^-j (the finest dyadic grid with at most this many occupied
  /// boxes), the one nearest the box's lower corner, so every member it drops was within
  /// epsilon in every normalised objective of one it keeps. Besides, for every seed that a
  /// member weakly dominates, one such member is always kept (so no seed is left
  /// undominated by the cap). SearchResult::archive_epsilon reports the grid (0: never
  /// thinned, the front is the exact non-dominated set).
  int archive_limit = 10000;
  /// Controllers evaluated before the first generation (exactly, like any member): merged
  /// into the archive and competing for the initial population (environmental selection over
  /// the random population plus the seeds). Empty: the search is the unseeded NSGA-II, bit
  /// for bit. complete.hpp builds the structural seeds.
  std::vector<Options> seeds;
  /// Pareto local search after the last generation (complete.hpp): at most this many paid
  /// evaluations (0: none); `local_search_pairs` adds the selected two-option moves.
  long local_search_budget = 0;
  bool local_search_pairs = true;
  /// Called after every generation from the search thread (progress display).
  std::function<void(const SearchProgress&)> on_generation;
  /// A population of drivers (population.hpp): when set, every member's objectives are the
  /// population's statistics over its members' exact evaluations (the memo key covers every
  /// member's chain); the design space passed to the search then gives the option layout,
  /// the seeds' structure and the normalisation only.
  std::shared_ptr<const PopulationSpace> drivers;
};

/// What the Pareto local search did (complete.hpp).
struct LocalSearchStats {
  long evaluations = 0;         ///< neighbours requested
  long unique_evaluations = 0;  ///< paid for (cache misses)
  int rounds = 0;               ///< batches of members explored
  int explored = 0;             ///< front members whose whole neighbourhood was tried
  int entered = 0;              ///< neighbours that entered the front
  bool converged = false;       ///< every member explored: no neighbour enters the front
  double seconds = 0;
};

struct SearchResult {
  std::vector<Individual> population;  ///< final population
  std::vector<Individual> front;       ///< non-dominated, one per distinct point, by nuisance (see archive)
  SearchProgress stats;
  double max_relative_bound = 0;     ///< over every evaluation made
  double archive_epsilon = 0;        ///< 0: never thinned; else the epsilon grid (normalised units)
  long seed_count = 0;               ///< seeds evaluated (settings.seeds)
  long seed_unique_evaluations = 0;  ///< of them paid (distinct chains)
  double seconds_seeding = 0;        ///< evaluating the seeds (building them: complete.hpp)
  LocalSearchStats local;            ///< the local search, when settings asked for one
};

/// Evaluates batches of controllers on a thread pool with the search's memo (controllers
/// equivalent on the reachable options are evaluated once). Deterministic for any thread
/// count. Used by the search, the exhaustive enumeration and the local search.
class BatchEvaluation {
 public:
  /// With `population`: each controller's values are the population's statistics.
  BatchEvaluation(const DesignSpace& ds, const EvalSettings& eval, int threads,
                  std::shared_ptr<const PopulationSpace> population = nullptr);
  ~BatchEvaluation();
  BatchEvaluation(const BatchEvaluation&) = delete;
  BatchEvaluation& operator=(const BatchEvaluation&) = delete;
  /// Fills value and bound of every member of `batch` from its options.
  void evaluate(std::vector<Individual>& batch);
  long requested() const;
  long unique() const;
  double max_relative_bound() const;
  /// Runs fn(thread, i) for i in [0, n) on the pool.
  void parallel_for(int n, const std::function<void(int, int)>& fn);
  int threads() const;

 private:
  struct Impl;
  Impl* p_;
};

/// The non-dominated members of a and b, one per distinct point, in lexicographic order of
/// (nuisance, -progress, risk); on equal points a's member wins, then the earlier one.
std::vector<Individual> nondominated_union(std::vector<Individual>&& a, const std::vector<Individual>& b);
/// The archive cap's thinning (SearchSettings::archive_limit): when `front` (non-dominated,
/// distinct) has more than `keep` members, keeps one per occupied box of the finest dyadic
/// grid eps = 2^-j >= `eps` with at most `keep` boxes (in `norm`'s units), the member with
/// the least sum of normalised objectives, and sets `eps` to that grid. Every member
/// dropped is within eps in every normalised objective of the member kept in its box.
void epsilon_grid_thin(std::vector<Individual>& front, size_t keep, const Normalisation& norm, double& eps);
/// Hypervolume of a front in the spec's normalisation (reference (1, 1, 1)).
double front_hypervolume(const std::vector<Individual>& front, const Normalisation& norm);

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
