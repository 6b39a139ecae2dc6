// The validation report: per objective the measured mean and confidence interval of the
// per-journey values beside the synthesiser's exact prediction, plus the loop's event
// counts, the analyser's confusion matrix and timing; as a text table, JSON and an SVG
// picture (prediction vs measured, with intervals). docs/validation.md describes the format.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/validate/confusion.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/prediction.hpp"
#include "safescad/validate/stats.hpp"

namespace safescad::validation {

struct ReportInfo {
  std::string mode;             ///< "in-process" or "dds"
  std::string controller;       ///< table id and version
  std::string controller_file;  ///< empty: built-in default
  std::string spec_file;
  std::string analyser;
  uint64_t first_seed = 1;
  double time_scale = 1;          ///< dds mode: the loop's time scale (in-process: the one modelled)
  double wall_s = 0;              ///< wall time of all journeys
  int threads = 1;                ///< in-process: worker threads; dds: concurrent loops
  double takeover_window_s = 15;  ///< tau the execute stage ran with
  std::string perception;  ///< perception model file of a perception-aware prediction (empty: perfect perception)
};

struct ObjectiveResult {
  Summary measured;
  double predicted = 0;
  double predicted_bound = 0;
  /// predicted inside [lo, hi] (widened by the prediction's certified bound)
  bool inside = false;
  /// (measured mean - predicted) / predicted (NaN for a zero prediction)
  double relative_difference = 0;
};

/// Journey-by-journey comparison with per-journey predictions (the per-driver
/// perception-aware prediction, driver_perception.hpp): per objective the differences
/// measured_i - predicted_i, whose interval must contain 0.
struct PairedComparison {
  std::vector<std::array<double, 3>> predicted;  ///< per journey, in journey order
  std::array<double, 3> max_bound{};             ///< largest certified bound of a per-journey prediction
  std::array<Summary, 3> difference;             ///< measured - predicted over the journeys
  std::string model;                             ///< how the per-journey models were obtained
  nlohmann::json per_journey_models;             ///< what each journey's model was measured from
};

struct Report {
  ReportInfo info;
  Prediction prediction;  ///< the one compared with
  /// The spec's own prediction, when `prediction` is of a modified model (planning rate).
  std::optional<Prediction> spec_prediction;
  std::array<ObjectiveResult, 3> objectives;
  std::vector<std::string> instance_mismatches;  ///< loop vs spec (should be empty)
  std::vector<JourneyResult> journeys;
  Confusion confusion;  ///< summed over the journeys
  /// Set by set_paired: then `prediction` holds the mean of the per-journey predictions (the
  /// objectives, and the MRMs per journey when every prediction has them) and
  /// each objective's `inside` is whether 0 lies in the interval of the differences.
  std::optional<PairedComparison> paired;
  bool all_inside() const noexcept;
};

/// Summaries at `confidence` (two-sided, per objective) and the comparison with `p`.
Report make_report(const ReportInfo& info, const Prediction& p, std::vector<JourneyResult> journeys, double confidence,
                   std::vector<std::string> mismatches = {});

/// Replaces the comparison by the paired one: per_journey[i] is journey i's prediction
/// (same order as r.journeys). Throws std::invalid_argument on a size mismatch.
void set_paired(Report& r, const std::vector<Prediction>& per_journey, std::string model,
                nlohmann::json per_journey_models = nullptr);
std::string format_table(const Report& r);
/// Everything, including the per-journey values and the confusion matrix (Confusion::to_json format).
nlohmann::json to_json(const Report& r);
/// Three panels (nuisance, progress, risk): measured mean with its interval, the prediction as a line.
std::string to_svg(const Report& r);

}  // namespace safescad::validation
