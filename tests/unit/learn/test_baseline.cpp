// Design time of the per-driver baseline (learn/baseline.hpp) on the generator's drivers:
// the fit corrects the features that carry a personal offset in the monitor's signal model
// (pupil, heart rate, skin conductance) and no vehicle feature, takes the level from an
// offset-free feature, and the run time's calibration applied to each driver's rows removes
// most of the between-driver spread; a model file carries the spec through save and load.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "safescad/analyse/dnn.hpp"
#include "safescad/learn/baseline.hpp"
#include "safescad/learn/data.hpp"
#include "safescad/learn/dnn_design.hpp"
#include "safescad/learn/train.hpp"
#include "safescad/result.hpp"

using namespace safescad;
using namespace safescad::learn;
using analyse::Feature;

namespace {
const std::vector<Row>& rows() {
  static const std::vector<Row> r = [] {
    GeneratorSettings g;
    g.drivers = 24;
    g.seconds_per_driver = 300;
    g.seed = 5;
    return generate(g);
  }();
  return r;
}
constexpr size_t idx(Feature f) { return static_cast<size_t>(f); }

// sd over drivers of the driver's mean residual from the level anchors, after the first
// `skip` seconds of each driver (the calibration period).
double between_sd(const std::vector<Row>& rs, const BaselineFit& fit, Feature f, double skip) {
  std::map<int, std::pair<double, double>> per;
  for (const Row& r : rs)
    if (r.t_s >= skip && std::isfinite(r.x[idx(f)]))
      per[r.driver].first += r.x[idx(f)] - fit.features[idx(f)].anchors[static_cast<size_t>(r.true_level)],
          per[r.driver].second += 1;
  double s = 0, s2 = 0;
  for (const auto& [d, p] : per) s += p.first / p.second, s2 += (p.first / p.second) * (p.first / p.second);
  const double n = static_cast<double>(per.size());
  return std::sqrt(std::max(0.0, (s2 - s * s / n) / (n - 1)));
}
}  // namespace

TEST(LearnBaseline, CorrectsTheDriversOffsetsNotTheCarsAndEstimatesTheLevelFromAnOffsetFreeFeature) {
  BaselineFitSettings s;
  s.updates = 120;
  const BaselineFit fit = fit_baseline(rows(), s);
  const auto& c = fit.spec.corrected;
  EXPECT_TRUE(c[idx(Feature::PupilMeanMm)]);
  EXPECT_TRUE(c[idx(Feature::HeartRateMeanBpm)]);
  EXPECT_TRUE(c[idx(Feature::SkinConductanceMeanUs)]);
  for (Feature f :
       {Feature::SpeedMeanKmh, Feature::SteeringReversalRateHz, Feature::LaneOffsetAbsMeanM, Feature::ThrottleMean,
        Feature::BrakeMean, Feature::GazeSdDeg, Feature::Perclos, Feature::HrvRmssdMs})
    EXPECT_FALSE(c[idx(f)]) << analyse::feature_name(f);
  // The level from gaze dispersion (no personal offset in the signal model; 4 / 9 / 15 deg).
  EXPECT_EQ(fit.spec.level_feature, static_cast<int>(Feature::GazeSdDeg));
  EXPECT_GT(fit.features[idx(Feature::GazeSdDeg)].level_accuracy, 0.9);
  // Anchors near the signal model's level means (heart rate 75 / 70 / 64 bpm).
  EXPECT_NEAR(fit.spec.anchors[idx(Feature::HeartRateMeanBpm)][0], 75.0, 1.5);
  EXPECT_NEAR(fit.spec.anchors[idx(Feature::HeartRateMeanBpm)][2], 64.0, 1.5);
  EXPECT_EQ(fit.spec.updates, 120);
  EXPECT_EQ(fit.spec.check(), "");

  // After each driver's own calibration the drivers' residual offsets nearly vanish.
  const std::vector<Row> corrected = apply_baseline(rows(), fit.spec);
  ASSERT_EQ(corrected.size(), rows().size());
  for (Feature f : {Feature::PupilMeanMm, Feature::HeartRateMeanBpm, Feature::SkinConductanceMeanUs}) {
    const double before = between_sd(rows(), fit, f, 150), after = between_sd(corrected, fit, f, 150);
    EXPECT_LT(after, 0.35 * before) << analyse::feature_name(f) << ": " << before << " -> " << after;
  }
  // Uncorrected features are unchanged, rows keep their order and labels.
  for (size_t i = 0; i < rows().size(); i += 97) {
    EXPECT_EQ(corrected[i].driver, rows()[i].driver);
    EXPECT_EQ(corrected[i].takeover_time_s, rows()[i].takeover_time_s);
    const double a = corrected[i].x[idx(Feature::SpeedMeanKmh)], b = rows()[i].x[idx(Feature::SpeedMeanKmh)];
    EXPECT_TRUE(a == b || (std::isnan(a) && std::isnan(b)));
  }
}

TEST(LearnBaseline, NeedsTheTrueLevelAndSurvivesTheModelFile) {
  std::vector<Row> r = rows();
  r[10].true_level = -1;
  EXPECT_THROW(fit_baseline(r, {}), StartupError);

  // A small trained model with the spec: save, load, the analyser carries it.
  BaselineFitSettings s;
  s.updates = 60;
  const BaselineFit fit = fit_baseline(rows(), s);
  const Split sp = split_by_driver(apply_baseline(rows(), fit.spec), 0.2, 0.2, 1);
  TrainSettings ts;
  ts.hidden = {8};
  ts.max_epochs = 3;
  ts.version = "baseline-test";
  analyse::dnn::Model m = train(sp.train, sp.validation, ts);
  m.baseline = fit.spec;
  analyse::dnn::calibrate(m, encode(sp.train, m).x);
  const std::string path = ::testing::TempDir() + "baseline-test.model.json";
  analyse::dnn::save_model(m, path);
  const analyse::dnn::Model back = analyse::dnn::load_model(path);
  ASSERT_TRUE(back.baseline.enabled);
  EXPECT_EQ(back.baseline.updates, 60);
  EXPECT_EQ(back.baseline.level_feature, fit.spec.level_feature);
  EXPECT_EQ(back.baseline.corrected, fit.spec.corrected);
  for (int i = 0; i < analyse::kFeatureCount; ++i)
    if (fit.spec.corrected[static_cast<size_t>(i)]) {
      for (int l = 0; l < 3; ++l)
        EXPECT_NEAR(back.baseline.anchors[static_cast<size_t>(i)][static_cast<size_t>(l)],
                    fit.spec.anchors[static_cast<size_t>(i)][static_cast<size_t>(l)], 1e-9);
    }
  std::remove(path.c_str());
}
