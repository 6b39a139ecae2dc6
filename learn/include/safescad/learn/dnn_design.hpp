// Design-time parts of the dnn analyser's model (docs/dnn.md), kept out of the analyse
// stage's runtime library: writing the model file (its reader, load_model, is the stage's),
// int8 calibration, and the exhaustive certifier the robustness verifier uses beside the
// interval and linear bounds that also run in the vehicle (Int8Model::certify*).
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "safescad/analyse/dnn_model.hpp"

namespace safescad::analyse::dnn {

/// Writes the JSON model file that load_model reads (throws StartupError naming the file).
void save_model(const Model& m, const std::string& path);

/// Sets m.act_range from the float activations of `calib` (rows: normalised inputs): per
/// layer input, the `quantile` of the absolute values (1.0: the maximum).
void calibrate(Model& m, const std::vector<Input>& calib, double quantile = 0.999);

/// Complete check: the box [lo, hi] maps to a finite grid of quantised inputs; if it has at
/// most `max_points` points, all are run through q and the answer is exact (true: every
/// input in the box gets `d`). nullopt: the grid is larger than max_points.
std::optional<bool> certify_exhaustive(const Int8Model& q, const Input& lo, const Input& hi, const Decision& d,
                                       long max_points);
/// The same for a product set of decisions: every grid point's decision lies in `allowed`.
std::optional<bool> certify_exhaustive(const Int8Model& q, const Input& lo, const Input& hi, const ClassSets& allowed,
                                       long max_points);

}  // namespace safescad::analyse::dnn
