// A population of drivers as a synthesis model (docs/synthesis.md, "Populations"): a set of
// per-driver models that share one spec's structure (levels, alerts, speeds, rewards, T),
// each with its own driver rates (factors on the spec's rates per level change) and,
// optionally, its own perception model (safescad-validate --calibration-out). A
// controller's objectives over the population are a statistic of its exact objectives for
// every member: the weighted mean, or per objective a weighted quantile (a high quantile
// of nuisance or risk, a low one of progress). The file format "safescad-population" v1,
// its writer, and the draw from the adaptation estimator's prior on the rate factors.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/synth/design_space.hpp"
#include "safescad/synth/evaluate.hpp"

namespace safescad::synth {

struct PopulationMember {
  std::string name;
  double weight = 1;  ///< > 0; the statistics use weight / total weight
  /// Factor on the spec's rate of each level change, for every alert set and speed:
  /// factors[from * n + to] (1 on the diagonal and for changes the file does not name).
  std::vector<double> factors;
  /// Where the member's perception model came from ("" : the base spec's, if any).
  std::string perception_source;
  Spec spec;  ///< the base spec with the factors and the perception applied
};

/// Per objective: kMean, or a quantile level q in (0, 1) (see population_value).
inline constexpr double kMean = -1;

struct Population {
  std::string source;       ///< file or directory it was read from (messages, outputs)
  std::string description;  ///< free text
  std::vector<PopulationMember> members;
  /// Statistic per objective (nuisance, progress, risk): kMean, or q: the weighted
  /// q-quantile of nuisance and risk (the least value v such that members of at least q of
  /// the weight have at most v), and of progress the (1 - q)-quantile from below (the
  /// greatest v such that members of at least q of the weight make at least v km).
  std::array<double, 3> statistic{kMean, kMean, kMean};
  /// "mean" or "q0.9" per objective, for outputs.
  std::string statistic_name(int objective) const;
};

/// Reads a population against `base` (the spec given with --spec, --confusion and the MRM
/// options applied). `path` is either
///  - a "safescad-population" JSON file: {"format": "safescad-population", "format_version": 1,
///    "description": "...", "members": [{"name": "...", "weight": 1, "factors": {"A->S": 1.2,
///    ...}, "perception": "driver-7.json" | {perception object}}, ...]}: a relative
///    perception path is read from the file's directory; or
///  - a directory: every "*.json" in it (by name) is one member's perception model, weight 1,
///    factors 1 (what safescad-validate --calibration-out writes).
/// Throws SpecError naming the file, the member and the key.
Population load_population(const std::string& path, const Spec& base);
/// The same from JSON text (`dir`: where relative perception paths are read from).
Population parse_population_json(const std::string& text, const std::string& source, const std::string& dir,
                                 const Spec& base);
/// The file format (members' factors and perception models written inline); reads back
/// with parse_population_json to the same members.
nlohmann::ordered_json population_json(const Population& p, const Spec& base);

/// `members` drivers whose factor on each level change is drawn independently from
/// Gamma(k, k) (mean 1, coefficient of variation 1 / sqrt(k)): the prior that the
/// adaptation estimator puts on a driver's factors (docs/adaptation.md,
/// `factor_prior_events`, default 5). Deterministic in `seed`.
Population draw_population(const Spec& base, int members, double k, uint64_t seed);

/// Parses "risk=0.9" (or "nuisance=q0.9", "progress=0.1"... see Population::statistic;
/// "risk=mean" resets) into p.statistic. Throws std::invalid_argument naming the text.
void set_population_statistic(Population& p, const std::string& text);

/// The statistic of per-member values `v` (weights `w`) for objective `objective`.
double population_value(const std::vector<double>& v, const std::vector<double>& w, int objective, double statistic);

/// The members' design spaces, built once (they must share the option layout of `layout`:
/// the same dimensions; the factors and perception models may differ).
class PopulationSpace {
 public:
  PopulationSpace(const Population& p, const DesignSpace& layout);
  const Population& population() const noexcept { return pop_; }
  const std::vector<std::unique_ptr<DesignSpace>>& spaces() const noexcept { return spaces_; }
  const std::vector<double>& weights() const noexcept { return weights_; }
  /// Equal for two controllers iff they agree on every option that some member's chain
  /// reaches (about 2^-128 collision probability): the memo key.
  std::array<uint64_t, 2> equivalence_fingerprint(const Options& o) const;

 private:
  Population pop_;
  std::vector<std::unique_ptr<DesignSpace>> spaces_;
  std::vector<double> weights_;
};

/// One thread's evaluator of the population objectives (not thread-safe).
class PopulationEvaluator {
 public:
  explicit PopulationEvaluator(const PopulationSpace& ps);
  /// The population statistic of each objective; bound: the weighted mean of the members'
  /// bounds for a mean, their maximum for a quantile (a quantile moves by at most the
  /// largest error of its arguments). method/remainder of the first member, fallback_used
  /// if any member used it.
  Evaluation evaluate(const Options& o, const EvalSettings& st, std::vector<Evaluation>* members = nullptr);

 private:
  const PopulationSpace& ps_;
  std::vector<std::unique_ptr<Evaluator>> ev_;
  std::array<std::vector<double>, 3> v_;
};

}  // namespace safescad::synth
