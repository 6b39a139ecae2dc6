// The synthesis problem spec: dimensions (n levels, m alerts, q speeds), driver rates per
// (level change, alert combination, speed), controller planning and timer rates, state
// reward rates and the journey length. Loaded from a TOML file (format in
// docs/synthesis.md), validated strictly: every error names the file, the key and the value.
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/controller_table.hpp"

namespace safescad::synth {

/// A spec file that cannot be read or does not validate.
class SpecError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Objective : int { nuisance = 0, progress = 1, risk = 2 };
inline constexpr std::array<const char*, 3> kObjectiveNames = {"nuisance", "progress", "risk"};

/// A number as written in the spec: its value and its source text ("1/900" or "0.2"), so
/// the PRISM export can reproduce it exactly.
struct Number {
  double value = 0;
  std::string text;
};
/// A computed value as a Number: its text is the shortest that reads back to it exactly.
Number number(double value);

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

/// The execute stage's take-over window in the chain (optional in a spec; docs/synthesis.md,
/// "Minimum-risk manoeuvres"). While the level execute acts on is the least attentive one
/// (n - 1, I for the default instance) a timer runs; when it reaches tau a minimum-risk
/// manoeuvre (MRM) starts: all alerts on, the lowest speed's conditions, progress 0; it ends
/// when the level is attentive again. The deterministic window is approximated by an Erlang
/// distribution of `phases` exponential phases of rate phases / tau (mean tau, relative
/// standard deviation 1 / sqrt(phases)).
struct Mrm {
  Number window;   ///< tau (s), > 0 and finite
  int phases = 0;  ///< k, 1 .. kMaxMrmPhases
};
inline constexpr int kMaxMrmPhases = 1000;
/// Phases used when a spec or the command line gives a window but no phase count.
inline constexpr int kDefaultMrmPhases = 30;

struct Spec {
  std::string id;                        ///< goes into controller tables as spec_id
  std::string description;               ///< free text
  std::string source;                    ///< file the spec came from (for messages)
  std::vector<std::string> level_names;  ///< n names; level 0 is attentive
  std::vector<std::string> alert_names;  ///< m names; alert_names[0] is a1 (most significant bit)
  std::vector<std::string> speed_names;  ///< q names; speed 0 is nominal
  Dimensions dims;
  Number journey_length;  ///< T, seconds
  Number planning_rate;   ///< mu, 1/s: controller decision (and attentive reset) rate
  Number timer_rate;      ///< theta, 1/s: controller wake-up while not attentive
  /// driver[((from * n + to) * 2^m + alert_bits) * q + speed]; from == to entries are 0.
  std::vector<Number> driver;
  std::vector<Number> nuisance;  ///< per alert_bits (2^m)
  std::vector<Number> progress;  ///< per speed (q)
  std::vector<Number> risk;      ///< per level * q + speed
  /// Risk of one minimum-risk manoeuvre: an impulse per MRM started (used only with `mrm`).
  Number risk_mrm;
  /// The analyser's perception model; empty: perfect perception (the controller acts on
  /// the true level), the design space of default-instance.md.
  std::optional<Perception> perception;
  /// The take-over window and its MRM; empty: no MRM in the chain (default-instance.md's
  /// design space, the same chain bit for bit).
  std::optional<Mrm> mrm;

  int alert_sets() const noexcept { return 1 << dims.alerts; }
  double driver_rate(int from, int to, int combination) const noexcept {
    const int a = combination / dims.speeds, v = combination % dims.speeds;
    return driver[static_cast<size_t>(((from * dims.levels + to) * alert_sets() + a) * dims.speeds + v)].value;
  }
  /// State reward rate of objective `o` in level `level` at alert/speed `combination`.
  double reward(Objective o, int level, int combination) const noexcept {
    const int a = combination / dims.speeds, v = combination % dims.speeds;
    switch (o) {
      case Objective::nuisance:
        return nuisance[static_cast<size_t>(a)].value;
      case Objective::progress:
        return progress[static_cast<size_t>(v)].value;
      case Objective::risk:
        return risk[static_cast<size_t>(level * dims.speeds + v)].value;
    }
    return 0;
  }
  /// "A", "S", ... or the alert bit string "10" for combination names in output.
  std::string combination_name(int combination) const;
};

/// Parses spec text; `source` names the file in errors. Throws SpecError.
Spec parse_spec(std::string_view text, const std::string& source);
Spec load_spec_file(const std::string& path);
/// Re-checks a Spec built in code (tests, generated instances). Throws SpecError.
void validate_spec(const Spec& s);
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

/// Checks an MRM model (window finite and > 0, phases 1..kMaxMrmPhases); `source` names the
/// origin in the error ("spec FILE", "--mrm-window"). Throws SpecError naming key and value.
void validate_mrm(const Mrm& m, const std::string& source);

/// Writes the spec back as TOML in the documented format (round-trips through parse_spec).
std::string spec_to_toml(const Spec& s);
/// Where the default instance's spec lives in the source tree (compiled in).
std::string default_spec_path();

/// A synthetic instance of any (n, m, q), used by the scaling benchmark and tests: the
/// default instance's pattern extended (more alerts help more and annoy more, lower
/// speeds reduce risk and progress). Documented in docs/synthesis.md.
Spec make_scaled_spec(int n, int m, int q);

}  // namespace safescad::synth
