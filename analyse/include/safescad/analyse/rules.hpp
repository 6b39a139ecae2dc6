// The rules analyser: each configured feature is mapped onto a 0 (A) .. 1 (S) .. 2 (I)
// scale by piecewise-linear interpolation between its per-level anchor values (the
// typical value of the feature at each level); the weighted mean of these scores is
// compared with two thresholds, with hysteresis around the current level, and a level
// change must persist for `debounce` consecutive evaluations. See docs/analyse.md.
#pragma once
#include <array>
#include <string>

#include "safescad/analyse/analyser.hpp"
#include "safescad/config.hpp"

namespace safescad::analyse {

struct FeatureRule {
  std::array<double, 3> anchors{0.0, 0.0, 0.0};  // typical value at A, S, I (strictly monotone)
  double weight = 0.0;                           // 0: feature not used
  int min_support = 10;                          // samples the feature must rest on to be used
};

struct RulesSettings {
  std::array<FeatureRule, kFeatureCount> features = default_features();
  int debounce = 3;                // consecutive evaluations a new level needs (1: no debounce)
  double debounce_s = 0.5;         // ... spanning at least this much journey time
  double hysteresis = 0.1;         // score margin to leave the current level (score units)
  int min_features = 3;            // fewer usable features: UNKNOWN
  double semi_above = 0.5;         // combined score >= this: at most semi-attentive
  double inattentive_above = 1.5;  // combined score >= this: inattentive
  double score_clamp = 0.5;        // each feature's score is clamped to [-clamp, 2 + clamp]
  static std::array<FeatureRule, kFeatureCount> default_features();
};

/// Reads a [rules] section (keys: debounce, hysteresis, min_features, semi_above,
/// inattentive_above, score_clamp, debounce_s, and [rules.features.<feature_name>] tables with
/// anchors, weight, min_support); throws StartupError naming the key. Calls finish() on
/// the sub-sections it opens; the caller finishes `section`.
RulesSettings load_rules_settings(ConfigReader& section);
/// Checks cross-field constraints; throws StartupError.
void validate(const RulesSettings& s);
std::string describe(const RulesSettings& s);

/// Per-feature score on the A=0 / S=1 / I=2 scale, clamped (exposed for tests and docs).
double feature_score(const FeatureRule& r, double x, double clamp) noexcept;

class RulesAnalyser final : public Analyser {
 public:
  explicit RulesAnalyser(const RulesSettings& s = {});
  std::string_view name() const noexcept override { return "rules"; }
  std::string model_version() const override;
  Assessment assess(const Features& features, const msg::SensorSample& latest) noexcept override;
  void reset() noexcept override { deb_.reset(); }

  /// The last evaluation's combined score and usable feature count (for logs and tests).
  double last_score() const noexcept { return score_; }
  int last_used() const noexcept { return used_; }
  /// The undebounced level of the last evaluation.
  Level last_raw() const noexcept { return raw_; }

 private:
  RulesSettings s_;
  Debouncer deb_;
  double score_ = 0.0;
  int used_ = 0;
  Level raw_ = Level::Unknown;
};

}  // namespace safescad::analyse
