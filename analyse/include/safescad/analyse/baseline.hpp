// Per-driver baseline calibration of the dnn analyser's features (docs/dnn.md, "Serving
// every driver"). A driver's physiology is shifted from the population's by fixed personal
// offsets (pupil size, heart rate, skin conductance, fixation duration: the monitor's
// inter-driver variability). A network trained on absolute features reads a driver far from
// the population mean one level off in every episode. The baseline estimates the driver's
// own offsets over the first windows of the journey and subtracts them, as the camera source
// calibrates its open-eye baseline on the driver's first seconds.
//
// The estimate does not assume the driver is attentive while it is made: each window's
// level is estimated from a feature without personal offset (the model file names it, e.g.
// gaze dispersion), and the window's offset is its value minus the population's mean at that
// level (the anchors, fitted on the training drivers by learn/). The offsets are the running
// mean over at most `updates` windows, one per `period_s` of journey time, then frozen. The
// same code runs on the training rows (learn::apply_baseline), so training and run time see
// the same inputs.
#pragma once
#include <array>
#include <cstdint>
#include <string>

#include "safescad/analyse/features.hpp"

namespace safescad::analyse {

struct BaselineSpec {
  bool enabled = false;
  int updates = 180;                      // windows averaged, one per period_s of journey time (then frozen)
  double period_s = 1.0;                  // journey time between two updates
  double min_span_s = 2.0;                // a window shorter than this (the journey's first seconds) does not count
  int level_feature = -1;                 // Feature index of the offset-free feature the level is estimated from
  std::array<double, 3> level_anchors{};  // its population mean per level A, S, I (positive, ordered)
  std::array<bool, kFeatureCount> corrected{};  // features whose personal offset is estimated and removed
  std::array<std::array<double, 3>, kFeatureCount> anchors{};  // population mean per level of each corrected feature
  /// "" or the first problem (enabled specs only: updates >= 1, period > 0, a level feature
  /// that is not corrected, positive strictly monotone level anchors, finite anchors).
  std::string check() const;
};

/// The level (0 A, 1 S, 2 I) whose level anchor is nearest to v on a log scale.
int nearest_level(const BaselineSpec& s, double v) noexcept;

class DriverBaseline {
 public:
  DriverBaseline() = default;
  explicit DriverBaseline(const BaselineSpec& s) : s_(s) {}
  /// One update per period_s of journey time (t_ns: the newest sample's), while fewer than
  /// `updates` were made; a window without the level feature does not count.
  void observe(const Features& f, int64_t t_ns) noexcept;
  /// Subtracts the current offsets from the corrected features that are available.
  void apply(Features& f) const noexcept;
  /// The current offset estimate of feature i (0 before any update or if not corrected).
  double offset(int i) const noexcept;
  int updates() const noexcept { return n_; }
  bool frozen() const noexcept { return n_ >= s_.updates; }
  const BaselineSpec& spec() const noexcept { return s_; }

 private:
  BaselineSpec s_;
  int n_ = 0;
  bool have_last_ = false;
  int64_t last_ns_ = 0;
  std::array<double, kFeatureCount> sum_{};
  std::array<int, kFeatureCount> count_{};
};

}  // namespace safescad::analyse
