// The sub-commands of safescad-synth as library functions, so main.cpp only parses the
// command line and the commands themselves are testable.
#pragma once
#include <cstdint>
#include <ostream>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/synth/population.hpp"
#include "safescad/synth/search.hpp"

namespace safescad::synth {

/// Where the analyser's perception model comes from (docs/synthesis.md, "Perception").
struct PerceptionSource {
  std::string confusion_path;  ///< JSON perception model; replaces the spec's own, if any
  bool perfect = false;        ///< ignore any perception model: the controller sees the true level
  /// Replaces the model's redraw rate(s) everywhere (required for a safescad-validate counts file).
  std::optional<double> redraw_rate;
};
/// The spec with the perception model the options ask for. Throws SpecError.
Spec load_spec_with_perception(const std::string& spec_path, const PerceptionSource& p);
/// JSON description of the perception model in force (null for perfect perception).
std::string perception_summary_json(const Spec& s, const PerceptionSource& p);

/// The take-over window's MRM model from the command line (docs/synthesis.md,
/// "Minimum-risk manoeuvres"): replaces or adds the spec's [mrm] table, or removes it.
struct MrmSource {
  std::optional<double> window;  ///< --mrm-window TAU (s)
  std::optional<int> phases;     ///< --mrm-phases K (needs a window from here or the spec)
  bool off = false;              ///< --no-mrm: no MRM in the chain whatever the spec says
};
/// Applies `m` to `s` (validated). Throws SpecError / std::invalid_argument naming the option.
void apply_mrm_source(Spec& s, const MrmSource& m);
/// JSON description of the MRM model in force (null when there is none).
std::string mrm_summary_json(const Spec& s);

/// A population of drivers from the command line (population.hpp, docs/synthesis.md
/// "Populations"): --population-model PATH and --population-statistic OBJ=STAT (repeatable).
struct PopulationSource {
  std::string path;                     ///< empty: no population (the spec's one driver)
  std::vector<std::string> statistics;  ///< "risk=0.9", "nuisance=mean", ...
};
/// The population read against `base` with the statistics applied (nullopt without a path).
/// Throws SpecError / std::invalid_argument naming the file, member or option.
std::optional<Population> load_population_for(const PopulationSource& p, const Spec& base);
/// JSON description of the population model in force: source, members, statistic per objective.
nlohmann::ordered_json population_summary(const Population& p);

struct EvaluateOptions {
  std::string spec_path;  ///< empty: the default instance
  PerceptionSource perception;
  MrmSource mrm;
  PopulationSource population;  ///< the population's statistics, and every member's values
  std::string controller;       ///< "o1,...,oL"
  Method method = Method::deviation;
  double epsilon = 1e-10;
};
/// The three values, bounds and method as one JSON object (text).
std::string evaluate_command(const EvaluateOptions& o);

/// Local-search budget (paid evaluations) of the search command when none is given: five
/// times the NSGA-II's population x (generations + 1), at most this many (the default
/// 100 x 100 search gets all of it).
inline constexpr long kDefaultLocalSearchBudget = 50000;
long default_local_search_budget(const SearchSettings& s);

struct SearchOptions {
  std::string spec_path;
  PerceptionSource perception;
  MrmSource mrm;
  /// Search on the population's statistics instead of the spec's one driver.
  PopulationSource population;
  std::string out_dir;
  /// The NSGA-II settings; local_search_budget is overridden by `local_search_budget` below.
  SearchSettings search;
  Choice choice;
  bool progress = true;  ///< progress line on stderr when it is a terminal
  /// Structural seeds (complete.hpp: stateless, ladders, weighted-sum optima) before the
  /// first generation. On by default (docs/synthesis.md "Complete fronts").
  bool structural_seeds = true;
  long stateless_limit = 20000;  ///< seed every stateless controller when there are at most this many
  int weight_divisions = 8;      ///< weighted-sum seeds: simplex lattice steps (0: none)
  /// Pareto local search after the generations, paid evaluations (0: none; < 0: the
  /// default_local_search_budget of `search`).
  long local_search_budget = -1;
  /// Controllers of the user's to seed the search with (file: one "o1,...,oL" per line).
  std::string seed_controllers_path;
  /// Enumerate every controller up to chain equivalence instead of searching (small spaces
  /// only: refused above max_controllers, naming the size).
  bool exhaustive = false;
  long max_controllers = 3'000'000;
};
/// Runs the search and writes the outputs; prints a summary on `log`. Returns the process
/// exit code (0; 3 when no front member meets the --max/--min bounds: outputs still written).
int search_command(const SearchOptions& o, std::ostream& log);

/// `dominated`: is a user's controller weakly dominated by a written front?
struct DominatedOptions {
  std::string spec_path;
  PerceptionSource perception;
  MrmSource mrm;
  PopulationSource population;           ///< the front's population, when it was searched for one
  std::string front_dir;                 ///< a search --out directory (its front.json)
  std::vector<std::string> controllers;  ///< "o1,...,oL" each
  std::string controllers_path;          ///< file: one controller per line ('#' comments)
};
/// Prints one verdict per controller on `log`. Returns 0 when every controller is weakly
/// dominated, 4 when some is not (it says how to add it). Throws std::invalid_argument /
/// std::runtime_error naming the file, line or option on bad input.
int dominated_command(const DominatedOptions& o, std::ostream& log);
/// Reads controllers, one "o1,...,oL" per line (blank lines and '#' comments skipped);
/// errors name the file and line.
std::vector<Options> load_controllers_file(const std::string& path, const DesignSpace& ds);

/// `population`: draws a population of drivers (draw_population) and writes its file.
struct PopulationOptions {
  std::string spec_path;
  int members = 50;
  double factor_events = 5;  ///< k of the Gamma(k, k) factor prior (adapt's factor_prior_events)
  uint64_t seed = 1;
  std::string out;  ///< the population file to write
};
void population_command(const PopulationOptions& o, std::ostream& log);

struct ExportOptions {
  std::string spec_path;
  PerceptionSource perception;
  MrmSource mrm;
  std::string controller;  ///< empty: option constants left undefined
  std::string out_dir = ".";
};
/// Writes <out>/design-space.prism and <out>/objectives.props; prints their paths on `log`.
void export_prism_command(const ExportOptions& o, std::ostream& log);

}  // namespace safescad::synth
