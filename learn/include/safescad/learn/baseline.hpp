// Design time of the per-driver baseline (analyse/baseline.hpp, docs/dnn.md "Serving every
// driver"): which features carry a personal offset, the population anchors per level, the
// offset-free feature the level is estimated from; and the same running calibration
// applied to the training rows driver by driver, so the network is trained on what the
// stage computes.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "safescad/analyse/baseline.hpp"
#include "safescad/learn/data.hpp"

namespace safescad::learn {

struct BaselineFitSettings {
  int updates = 180;       // windows the run time averages (one per period_s)
  double period_s = 1.0;   // the rows' stride must equal it (the generator's 1 s)
  double min_ratio = 0.5;  // a feature is corrected when its between-driver sd of level residuals is at least
                           // this times its within-driver sd
};

struct BaselineFeatureReport {
  std::array<double, 3> anchors{};         // population mean per true level
  double between_sd = 0;                   // sd over drivers of the driver's mean residual (x - anchor[level])
  double within_sd = 0;                    // pooled sd of the residuals around each driver's own mean
  double level_accuracy = 0;               // nearest-anchor level estimate vs the true level (candidates only)
  double worst_driver_level_accuracy = 0;  // the same for the driver it serves worst: the level feature maximises it
  bool corrected = false;
};

struct BaselineFit {
  analyse::BaselineSpec spec;
  std::array<BaselineFeatureReport, analyse::kFeatureCount> features{};
};

/// Fits on the training rows (they need true_level; throws StartupError otherwise). Vehicle
/// features (speed, steering, lane offset, throttle, brake) describe the car, not the
/// driver, and are never corrected nor used for the level.
BaselineFit fit_baseline(const std::vector<Row>& train, const BaselineFitSettings& s);

/// Runs analyse::DriverBaseline over each driver's rows in time order (observe, then apply,
/// as the stage does per window) and returns the corrected rows in the input order.
std::vector<Row> apply_baseline(const std::vector<Row>& rows, const analyse::BaselineSpec& spec);

}  // namespace safescad::learn
