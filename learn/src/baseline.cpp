#include "safescad/learn/baseline.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "safescad/result.hpp"

namespace safescad::learn {

namespace {
constexpr int kF = analyse::kFeatureCount;
bool vehicle_feature(int i) {
  using analyse::Feature;
  const auto f = static_cast<Feature>(i);
  return f == Feature::SpeedMeanKmh || f == Feature::SteeringReversalRateHz || f == Feature::LaneOffsetAbsMeanM ||
         f == Feature::ThrottleMean || f == Feature::BrakeMean;
}
}  // namespace

BaselineFit fit_baseline(const std::vector<Row>& train, const BaselineFitSettings& s) {
  BaselineFit fit;
  std::array<std::array<double, 3>, kF> sum{}, n{};
  for (const Row& r : train) {
    if (r.true_level < 0 || r.true_level > 2)
      throw StartupError("baseline calibration needs the true level of every training row (driver " +
                         std::to_string(r.driver) + ", t " + std::to_string(r.t_s) + " s has none)");
    for (int i = 0; i < kF; ++i)
      if (std::isfinite(r.x[static_cast<size_t>(i)]))
        sum[static_cast<size_t>(i)][static_cast<size_t>(r.true_level)] += r.x[static_cast<size_t>(i)],
            n[static_cast<size_t>(i)][static_cast<size_t>(r.true_level)] += 1;
  }
  for (int i = 0; i < kF; ++i)
    for (int l = 0; l < 3; ++l) {
      const size_t a = static_cast<size_t>(i), b = static_cast<size_t>(l);
      if (n[a][b] == 0)
        throw StartupError("baseline calibration: no training row at level " + std::to_string(l) + " has " +
                           std::string(analyse::feature_name(static_cast<analyse::Feature>(i))));
      fit.features[a].anchors[b] = sum[a][b] / n[a][b];
    }
  // Residuals per driver: the driver's mean offset (between) and the spread around it (within).
  std::map<int, std::array<std::pair<double, double>, kF>> per;  // driver -> (sum, count)
  for (const Row& r : train)
    for (int i = 0; i < kF; ++i)
      if (std::isfinite(r.x[static_cast<size_t>(i)])) {
        auto& p = per[r.driver][static_cast<size_t>(i)];
        p.first += r.x[static_cast<size_t>(i)] -
                   fit.features[static_cast<size_t>(i)].anchors[static_cast<size_t>(r.true_level)];
        p.second += 1;
      }
  std::array<double, kF> within_sq{}, within_n{};
  for (const Row& r : train)
    for (int i = 0; i < kF; ++i)
      if (std::isfinite(r.x[static_cast<size_t>(i)])) {
        const auto& p = per[r.driver][static_cast<size_t>(i)];
        const double e = r.x[static_cast<size_t>(i)] -
                         fit.features[static_cast<size_t>(i)].anchors[static_cast<size_t>(r.true_level)] -
                         p.first / p.second;
        within_sq[static_cast<size_t>(i)] += e * e, within_n[static_cast<size_t>(i)] += 1;
      }
  for (int i = 0; i < kF; ++i) {
    std::vector<double> means;
    for (const auto& [d, arr] : per)
      if (arr[static_cast<size_t>(i)].second > 0)
        means.push_back(arr[static_cast<size_t>(i)].first / arr[static_cast<size_t>(i)].second);
    const double m = std::accumulate(means.begin(), means.end(), 0.0) / std::max<size_t>(1, means.size());
    double v = 0;
    for (double x : means) v += (x - m) * (x - m);
    BaselineFeatureReport& fr = fit.features[static_cast<size_t>(i)];
    fr.between_sd = means.size() > 1 ? std::sqrt(v / static_cast<double>(means.size() - 1)) : 0.0;
    fr.within_sd = within_n[static_cast<size_t>(i)] > 1
                       ? std::sqrt(within_sq[static_cast<size_t>(i)] / within_n[static_cast<size_t>(i)])
                       : 0.0;
    fr.corrected = !vehicle_feature(i) && fr.within_sd > 0 && fr.between_sd >= s.min_ratio * fr.within_sd;
  }
  // The level feature: the offset-free driver feature whose nearest-anchor estimate agrees
  // with the true level most often.
  analyse::BaselineSpec& spec = fit.spec;
  spec.enabled = true;
  spec.updates = s.updates;
  spec.period_s = s.period_s;
  double best = -1;
  for (int i = 0; i < kF; ++i) {
    BaselineFeatureReport& fr = fit.features[static_cast<size_t>(i)];
    if (fr.corrected || vehicle_feature(i)) continue;
    const auto& a = fr.anchors;
    if (!(a[0] > 0 && a[1] > 0 && a[2] > 0) || !((a[0] < a[1] && a[1] < a[2]) || (a[0] > a[1] && a[1] > a[2])))
      continue;
    analyse::BaselineSpec probe;
    probe.level_anchors = a;
    size_t right = 0, total = 0;
    std::map<int, std::pair<size_t, size_t>> by_driver;  // right, total
    for (const Row& r : train)
      if (std::isfinite(r.x[static_cast<size_t>(i)])) {
        const bool ok = analyse::nearest_level(probe, r.x[static_cast<size_t>(i)]) == r.true_level;
        right += ok, ++total;
        by_driver[r.driver].first += ok, ++by_driver[r.driver].second;
      }
    fr.level_accuracy = total ? static_cast<double>(right) / static_cast<double>(total) : 0.0;
    fr.worst_driver_level_accuracy = 1.0;
    for (const auto& [d, p] : by_driver)
      fr.worst_driver_level_accuracy =
          std::min(fr.worst_driver_level_accuracy, static_cast<double>(p.first) / static_cast<double>(p.second));
    // Serve every driver: the feature whose worst driver is read best (a feature with a
    // personal offset below the correction threshold still misleads its extreme drivers).
    if (fr.worst_driver_level_accuracy > best)
      best = fr.worst_driver_level_accuracy, spec.level_feature = i, spec.level_anchors = a;
  }
  if (spec.level_feature < 0) throw StartupError("baseline calibration: no offset-free feature separates the levels");
  for (int i = 0; i < kF; ++i) {
    spec.corrected[static_cast<size_t>(i)] = fit.features[static_cast<size_t>(i)].corrected;
    spec.anchors[static_cast<size_t>(i)] = fit.features[static_cast<size_t>(i)].anchors;
  }
  if (const std::string why = spec.check(); !why.empty()) throw StartupError("baseline calibration: " + why);
  return fit;
}

std::vector<Row> apply_baseline(const std::vector<Row>& rows, const analyse::BaselineSpec& spec) {
  std::vector<Row> out = rows;
  if (!spec.enabled) return out;
  std::map<int, std::vector<size_t>> by_driver;
  for (size_t i = 0; i < rows.size(); ++i) by_driver[rows[i].driver].push_back(i);
  for (auto& [d, idx] : by_driver) {
    std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return rows[a].t_s < rows[b].t_s; });
    analyse::DriverBaseline base(spec);
    for (size_t i : idx) {
      analyse::Features f;
      f.span_s = 1e9;  // a row is a full window
      for (int k = 0; k < kF; ++k) {
        const double v = rows[i].x[static_cast<size_t>(k)];
        f.value[static_cast<size_t>(k)] = std::isfinite(v) ? v : 0.0;
        f.support[static_cast<size_t>(k)] = std::isfinite(v) ? 1u : 0u;
      }
      base.observe(f, static_cast<int64_t>(std::llround(rows[i].t_s * 1e9)));
      base.apply(f);
      for (int k = 0; k < kF; ++k)
        if (f.support[static_cast<size_t>(k)] > 0) out[i].x[static_cast<size_t>(k)] = f.value[static_cast<size_t>(k)];
    }
  }
  return out;
}

}  // namespace safescad::learn
