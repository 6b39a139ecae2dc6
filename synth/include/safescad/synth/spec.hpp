// The synthesis problem spec: dimensions (n levels, m alerts, q speeds), driver rates per
// (level change, alert combination, speed), controller planning and timer rates, state
// reward rates and the journey length. Loaded from a TOML file (format in
// docs/synthesis.md), validated strictly: every error names the file, the key and the value.
// The perception model and its file formats are in perception.hpp (included here).
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/synth/number.hpp"
#include "safescad/synth/perception.hpp"

namespace safescad::synth {

enum class Objective : int { nuisance = 0, progress = 1, risk = 2 };
inline constexpr std::array<const char*, 3> kObjectiveNames = {"nuisance", "progress", "risk"};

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
