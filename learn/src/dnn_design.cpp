#include "safescad/learn/dnn_design.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "safescad/analyse/features.hpp"
#include "safescad/result.hpp"

namespace safescad::analyse::dnn {

void save_model(const Model& m, const std::string& path) {
  if (std::string p = m.check(); !p.empty()) throw StartupError("refusing to save model to " + path + ": " + p);
  nlohmann::json j;
  j["format"] = "safescad-dnn-model";
  j["format_version"] = kModelFormatVersion;
  j["model_version"] = m.version;
  j["feature_set_version"] = m.feature_set_version;
  j["provenance"] = m.provenance;
  std::vector<std::string> names;
  for (int i = 0; i < kInputs; ++i) names.emplace_back(feature_name(static_cast<Feature>(i)));
  j["features"] = names;
  j["normalisation"] = {{"mean", m.mean}, {"sd", m.sd}};
  j["labels"] = {{"time_lo_s", m.labels.time_lo_s},       {"time_hi_s", m.labels.time_hi_s},
                 {"quality_lo", m.labels.quality_lo},     {"quality_hi", m.labels.quality_hi},
                 {"time_class_s", m.labels.time_class_s}, {"quality_class", m.labels.quality_class}};
  j["heads"] = {{{"name", "intention"}, {"outputs", {0, 1}}, {"classes", {"no", "yes"}}},
                {{"name", "time"}, {"outputs", {2, 3, 4}}, {"classes", {"fast", "medium", "slow"}}},
                {{"name", "quality"}, {"outputs", {5, 6, 7}}, {"classes", {"low", "medium", "high"}}}};
  j["layers"] = nlohmann::json::array();
  for (size_t l = 0; l < m.layers.size(); ++l) {
    const Layer& L = m.layers[l];
    std::vector<float> w(L.w.data(), L.w.data() + L.w.size());
    std::vector<float> b(L.b.data(), L.b.data() + L.b.size());
    j["layers"].push_back({{"in", L.w.cols()},
                           {"out", L.w.rows()},
                           {"activation", l + 1 < m.layers.size() ? "relu" : "none"},
                           {"weights", w},
                           {"bias", b}});
  }
  if (m.baseline.enabled) {
    const BaselineSpec& b = m.baseline;
    nlohmann::json c = nlohmann::json::array();
    for (int i = 0; i < kInputs; ++i)
      if (b.corrected[static_cast<size_t>(i)])
        c.push_back(
            {{"feature", feature_name(static_cast<Feature>(i))}, {"anchors", b.anchors[static_cast<size_t>(i)]}});
    j["baseline"] = {{"updates", b.updates},
                     {"period_s", b.period_s},
                     {"min_span_s", b.min_span_s},
                     {"level_feature", feature_name(static_cast<Feature>(b.level_feature))},
                     {"level_anchors", b.level_anchors},
                     {"corrected", c}};
  }
  if (!m.act_range.empty())
    j["quantisation"] = {{"scheme", "int8-symmetric-per-channel-v1"}, {"activation_range", m.act_range}};
  std::ofstream out(path);
  if (!out) throw StartupError("cannot write model file " + path);
  out << j.dump(1) << "\n";
  if (!out) throw StartupError("writing model file " + path + " failed");
}

void calibrate(Model& m, const std::vector<Input>& calib, double quantile) {
  // Range per layer input: the `quantile` of |activation| over all calibration values; rarer
  // larger values saturate (clamped, never wrapped), which buys a finer step for the rest.
  std::vector<std::vector<float>> seen(m.layers.size());
  for (const Input& x : calib) {
    Vec a = x;
    for (size_t l = 0; l < m.layers.size(); ++l) {
      for (int i = 0; i < a.size(); ++i) seen[l].push_back(std::abs(a(i)));
      Vec z = m.layers[l].w * a + m.layers[l].b;
      a = z.cwiseMax(0.0f);
    }
  }
  m.act_range.assign(m.layers.size(), 1e-6f);
  for (size_t l = 0; l < m.layers.size(); ++l) {
    auto& v = seen[l];
    if (v.empty()) continue;
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(quantile * static_cast<double>(v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    m.act_range[l] = std::max(1e-6f, v[k]);
  }
}

std::optional<bool> certify_exhaustive(const Int8Model& q, const Input& lo, const Input& hi, const Decision& d,
                                       long max_points) {
  return certify_exhaustive(q, lo, hi, only(d), max_points);
}

std::optional<bool> certify_exhaustive(const Int8Model& model, const Input& lo, const Input& hi,
                                       const ClassSets& allowed, long max_points) {
  std::array<int16_t, kInputs> qlo{}, qhi{}, q{};
  long points = 1;
  for (int i = 0; i < kInputs; ++i) {
    qlo[static_cast<size_t>(i)] = model.quantise(lo(i));
    qhi[static_cast<size_t>(i)] = model.quantise(hi(i));
    points *= qhi[static_cast<size_t>(i)] - qlo[static_cast<size_t>(i)] + 1;
    if (points > max_points) return std::nullopt;
  }
  q = qlo;
  float z[kOutputs];
  for (;;) {
    model.logits_quantised(q.data(), z);
    if (!contains(allowed, dnn::decide(z))) return false;
    int i = 0;  // odometer over the grid
    for (; i < kInputs; ++i) {
      if (q[static_cast<size_t>(i)] < qhi[static_cast<size_t>(i)]) {
        ++q[static_cast<size_t>(i)];
        break;
      }
      q[static_cast<size_t>(i)] = qlo[static_cast<size_t>(i)];
    }
    if (i == kInputs) return true;
  }
}

}  // namespace safescad::analyse::dnn
