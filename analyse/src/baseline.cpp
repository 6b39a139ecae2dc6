#include "safescad/analyse/baseline.hpp"

#include <cmath>

namespace safescad::analyse {

std::string BaselineSpec::check() const {
  if (!enabled) return "";
  if (updates < 1) return "baseline.updates " + std::to_string(updates) + " (must be >= 1)";
  if (!(period_s > 0.0) || !std::isfinite(period_s)) return "baseline.period_s must be finite and > 0";
  if (!(min_span_s >= 0.0) || !std::isfinite(min_span_s)) return "baseline.min_span_s must be finite and >= 0";
  if (level_feature < 0 || level_feature >= kFeatureCount)
    return "baseline.level_feature " + std::to_string(level_feature) + " is not a feature";
  if (corrected[static_cast<size_t>(level_feature)]) return "baseline: the level feature cannot be corrected";
  for (int l = 0; l < 3; ++l)
    if (!(level_anchors[static_cast<size_t>(l)] > 0.0) || !std::isfinite(level_anchors[static_cast<size_t>(l)]))
      return "baseline.level_anchors must be finite and > 0";
  const bool up = level_anchors[0] < level_anchors[1] && level_anchors[1] < level_anchors[2];
  const bool down = level_anchors[0] > level_anchors[1] && level_anchors[1] > level_anchors[2];
  if (!up && !down) return "baseline.level_anchors must be strictly monotone over A, S, I";
  for (int i = 0; i < kFeatureCount; ++i)
    if (corrected[static_cast<size_t>(i)])
      for (double a : anchors[static_cast<size_t>(i)])
        if (!std::isfinite(a))
          return "baseline.anchors of " + std::string(feature_name(static_cast<Feature>(i))) + " not finite";
  return "";
}

int nearest_level(const BaselineSpec& s, double v) noexcept {
  const double lv = std::log(v > 1e-9 ? v : 1e-9);
  int best = 0;
  double d = std::fabs(lv - std::log(s.level_anchors[0]));
  for (int l = 1; l < 3; ++l) {
    const double e = std::fabs(lv - std::log(s.level_anchors[static_cast<size_t>(l)]));
    if (e < d) d = e, best = l;
  }
  return best;
}

void DriverBaseline::observe(const Features& f, int64_t t_ns) noexcept {
  if (!s_.enabled || frozen()) return;
  if (have_last_ && static_cast<double>(t_ns - last_ns_) < s_.period_s * 1e9) return;
  if (f.span_s < s_.min_span_s) return;
  const size_t lf = static_cast<size_t>(s_.level_feature);
  if (f.support[lf] == 0) return;
  const int level = nearest_level(s_, f.value[lf]);
  for (size_t i = 0; i < static_cast<size_t>(kFeatureCount); ++i) {
    if (!s_.corrected[i] || f.support[i] == 0) continue;
    sum_[i] += f.value[i] - s_.anchors[i][static_cast<size_t>(level)];
    ++count_[i];
  }
  ++n_;
  have_last_ = true;
  last_ns_ = t_ns;
}

double DriverBaseline::offset(int i) const noexcept {
  if (i < 0 || i >= kFeatureCount) return 0.0;
  const size_t k = static_cast<size_t>(i);
  return s_.enabled && s_.corrected[k] && count_[k] > 0 ? sum_[k] / count_[k] : 0.0;
}

void DriverBaseline::apply(Features& f) const noexcept {
  if (!s_.enabled) return;
  for (int i = 0; i < kFeatureCount; ++i)
    if (f.support[static_cast<size_t>(i)] > 0) f.value[static_cast<size_t>(i)] -= offset(i);
}

}  // namespace safescad::analyse
