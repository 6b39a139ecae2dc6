// The analyser's perception model of a perception-aware design space (docs/synthesis.md,
// "Perception") and its file formats: the [perception] table of a spec (read and written by
// spec.hpp's parse_spec / spec_to_toml), the safescad-perception JSON file, and
// safescad-validate's counts file (safescad-confusion) converted to a model.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/result.hpp"
#include "safescad/synth/number.hpp"

namespace safescad::synth {

struct Spec;

/// The analyser's perception model (optional in a spec; docs/synthesis.md, "Perception").
/// The driver evolves by the true level, the controller acts on the reported level. The
/// reported level is redrawn from the confusion row of the new true level at every true
/// level change, and redrawn again at `redraw` rate while the true level stays; the
/// controller wakes whenever the reported level changes (as safescad-plan does).
struct Perception {
  std::string analyser;     ///< which analyser the model describes (free text, may be empty)
  std::string description;  ///< free text (how it was measured)
  /// P(reported r | true l) at speed v, as written: confusion[(v * n + l) * n + r]. Every
  /// row sums to 1 within 1e-9 and is normalised to sum 1 when used (probability()).
  std::vector<Number> confusion;
  /// Redraw rate (1/s) of the reported level while the true level stays l at speed v:
  /// redraw[v * n + l] (0: misreports persist until the next true level change).
  std::vector<Number> redraw;
  /// on_change = "hold": a true level change leaves the report as it is (no redraw, no
  /// wake-up); it is redrawn only at the redraw rate, which is then the rate of the
  /// analyser's detection lag (mean lag 1 / redraw). Default ("redraw"): redrawn at once.
  bool hold_on_change = false;
  /// on_change = "step" (implies hold_on_change): as "hold", a true change leaves the
  /// report; each redraw then draws a level x from the true level's row and moves the
  /// report ONE level from r towards x (r +- 1; nothing when x = r). With the identity
  /// matrix the report walks towards the true level one level per redraw, each step a
  /// report change that wakes the controller. With 2 levels it is the same chain as "hold".
  bool step_on_change = false;
  /// Only with on_change = "step" (step_on_change): per speed v, step_fraction[v] in [0, 1].
  /// At a redraw that draws x with |x - r| >= 2 the report moves one level towards x with
  /// probability step_fraction[v] and jumps straight to x with probability 1 - step_fraction[v]
  /// (draws with |x - r| = 1 move one level either way). Empty: 1 for every speed (every
  /// catch-up one level at a time, the step model as it was); all 0: the "hold" chain.
  /// Written as one number or one per speed name (JSON "step_fraction", TOML key in [perception]).
  std::vector<Number> step_fraction;

  /// The normalised probability P(reported r | true l, speed v); n = number of levels.
  double probability(int n, int v, int l, int r) const noexcept {
    const size_t row = static_cast<size_t>((v * n + l) * n);
    double sum = 0;
    for (int j = 0; j < n; ++j) sum += confusion[row + static_cast<size_t>(j)].value;
    return confusion[row + static_cast<size_t>(r)].value / sum;
  }
  double redraw_rate(int n, int v, int l) const noexcept { return redraw[static_cast<size_t>(v * n + l)].value; }
  /// The step fraction at speed v (1 when step_fraction is empty).
  double step_fraction_at(int v) const noexcept {
    return step_fraction.empty() ? 1.0 : step_fraction[static_cast<size_t>(v)].value;
  }
  /// Every row a unit vector on its own level (perfect perception, as a model).
  bool identity(int n) const noexcept;
};

/// Row sums of a confusion matrix may differ from 1 by at most this much (rounding in
/// the file); larger deviations are errors.
inline constexpr double kConfusionRowTolerance = 1e-9;

/// A perception model from the JSON file format (docs/synthesis.md, `--confusion FILE`):
/// {"format": "safescad-perception", "format_version": 1, "levels": [...], "speeds": [...],
///  "confusion": {"<speed>": [[row per true level]...]}, "redraw_rate": ...}. The level
/// and speed names must be the spec's. Throws SpecError naming the file, key and value.
/// Also accepts the counts file of safescad-validate (format "safescad-confusion" v1:
/// "matrices"[v]."counts" rows true A S I, columns reported A S I unknown), converted with
/// perception_from_counts. `redraw_rate`, when given, replaces the file's redraw rate(s)
/// everywhere; a "safescad-confusion" file needs it unless it has its own "redraw_rate".
Perception parse_perception_json(std::string_view text, const std::string& source, const Spec& spec,
                                 std::optional<double> redraw_rate = std::nullopt);
Perception load_perception_file(const std::string& path, const Spec& spec,
                                std::optional<double> redraw_rate = std::nullopt);
/// The same model as JSON text in that format (round-trips through parse_perception_json).
std::string perception_to_json(const Perception& p, const Spec& spec);
/// The one writer of that format, for tools without a Spec (the level and speed names given)
/// or that add members before writing (safescad-analyse-eval appends "measurement").
/// redraw_scalar_when_uniform: a speed whose levels share one redraw rate gets one number
/// instead of one per level (both read back the same).
nlohmann::ordered_json perception_json(const Perception& p, const std::vector<std::string>& level_names,
                                       const std::vector<std::string>& speed_names,
                                       bool redraw_scalar_when_uniform = false);
/// safescad-validate's counts file, format "safescad-confusion" v1 (docs/validation.md): per
/// speed v, counts[v][t][r] = how often true level t was reported as r (the reported levels,
/// then unknown). The one writer and reader of the format: validate's Confusion writes and
/// reads through them, parse_perception_json reads a counts file through the reader.
using ConfusionCounts = std::vector<std::vector<std::vector<uint64_t>>>;
/// The file as JSON: format, format_version, the members of `meta`, true_levels,
/// reported_levels, speeds, unit, matrices [{speed, counts, probabilities}], samples,
/// accuracy (probabilities and accuracy null where there is no sample).
nlohmann::ordered_json confusion_counts_json(const ConfusionCounts& counts, const std::vector<std::string>& true_levels,
                                             const std::vector<std::string>& reported_levels,
                                             const nlohmann::json& meta = nlohmann::json::object());
/// The counts of such a file: format and format_version checked, "speeds" an integer >= 1,
/// "matrices" one per speed (a "speed" member, where given, its index), `true_levels` rows
/// of `min_columns`..`max_columns` non-negative integer counts each. The error names the
/// member and the value ("matrices[1].counts[2][3] = -1 is not a count").
Result<ConfusionCounts> read_confusion_counts(const nlohmann::json& j, int true_levels, int min_columns,
                                              int max_columns);

/// Checks a perception model against the spec's dimensions. Throws SpecError.
void validate_perception(const Perception& p, const Spec& spec, const std::string& source);
/// The identity model (perfect perception written as a perception model), for tests.
Perception identity_perception(const Spec& spec, double redraw_rate);
/// A perception model from measured counts (samples or time): counts[v][l][r] = how often
/// true level l was reported as r at speed v, with n columns, or n + 1 where the last one is
/// UNKNOWN (the planner reads it as the least attentive level, so it is added to column
/// n - 1). Probabilities are written as exact fractions "count/total". A row without any
/// observation is taken as perfectly reported (identity row) and listed in `description`.
/// One redraw rate for every speed and level. Throws SpecError naming the wrong entry.
Perception perception_from_counts(const std::vector<std::vector<std::vector<uint64_t>>>& counts, const Spec& spec,
                                  double redraw_rate, const std::string& analyser = {});

}  // namespace safescad::synth
