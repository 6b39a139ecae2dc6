// The dnn analyser's run-time parts: int8 kernels (saturation), the model and regions file
// formats and their errors, the box lookup, the attentiveness model, the analyser itself.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>

#include "safescad/analyse/dnn.hpp"
#include "safescad/result.hpp"

using namespace safescad;
using namespace safescad::analyse;
using namespace safescad::analyse::dnn;

namespace {
/// A tiny hand-made calibrated model: 12 -> 4 -> 8.
Model tiny_model() {
  Model m;
  m.version = "tiny-v1";
  for (int i = 0; i < kInputs; ++i) m.mean[static_cast<size_t>(i)] = 0.0f, m.sd[static_cast<size_t>(i)] = 1.0f;
  Layer a;
  a.w = Mat::Zero(4, kInputs);
  a.b = Vec::Zero(4);
  a.w(0, 0) = 1.0f;   // unit 0 follows input 0
  a.w(1, 0) = -1.0f;  // unit 1 follows -input 0
  a.w(2, 1) = 1.0f;
  a.w(3, 2) = 0.5f;
  Layer b;
  b.w = Mat::Zero(kOutputs, 4);
  b.b = Vec::Zero(kOutputs);
  b.w(1, 0) = 2.0f;  // intention yes grows with input 0
  b.w(0, 1) = 2.0f;  // intention no grows with -input 0
  b.w(2, 2) = 1.0f;
  b.b(3) = 0.5f;
  b.w(7, 3) = 1.0f;
  b.b(6) = 0.25f;
  m.layers = {a, b};
  m.labels.time_lo_s = 2.0, m.labels.time_hi_s = 4.0, m.labels.quality_lo = 0.5, m.labels.quality_hi = 0.7;
  m.labels.time_class_s = {1.8, 2.8, 5.3};
  m.labels.quality_class = {0.3, 0.65, 0.8};
  m.act_range = {2.0f, 2.0f};
  return m;
}

std::string tmp(const std::string& name) { return ::testing::TempDir() + name; }

std::string load_error(const std::string& text) {
  const std::string p = tmp("bad-model.json");
  std::ofstream(p) << text;
  try {
    (void)load_model(p);
  } catch (const StartupError& e) {
    return e.what();
  }
  return "";
}

Decision dec(int i, int t, int q) { return Decision{{i, t, q}}; }
}  // namespace

TEST(DnnInt8, RequantisationSaturatesInsteadOfWrapping) {
  EXPECT_EQ(requantise(1000000, 1.0f, -127), 127);
  EXPECT_EQ(requantise(-1000000, 1.0f, -127), -127);
  EXPECT_EQ(requantise(-5, 1.0f, 0), 0);  // ReLU
  EXPECT_EQ(requantise(300, 0.5f, -127), 127);
  EXPECT_EQ(requantise(101, 0.5f, -127), 51);  // 50.5: half away from zero
  EXPECT_EQ(requantise(-101, 0.5f, -127), -51);
  EXPECT_EQ(requantise(102, 0.5f, -127), 51);
}

TEST(DnnInt8, FollowsTheFloatNetAndSaturatesFarOutsideTheCalibratedRange) {
  const Model m = tiny_model();
  const Int8Model q(m);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> U(-1.5f, 1.5f);
  for (int k = 0; k < 200; ++k) {
    Input x;
    for (int i = 0; i < kInputs; ++i) x(i) = U(rng);
    const Vec zf = m.logits(x);
    float zq[kOutputs];
    q.logits(x, zq);
    for (int o = 0; o < kOutputs; ++o) EXPECT_NEAR(zq[o], zf(o), 0.08) << o;
  }
  // Input 0 at 1000: the int8 input saturates at +127 steps (range 2), the intention-yes
  // logit is large and positive (a wrap-around would make it negative).
  Input big = Input::Zero();
  big(0) = 1000.0f;
  float z[kOutputs];
  q.logits(big, z);
  EXPECT_NEAR(z[1], 4.0f, 0.1f);
  EXPECT_NEAR(z[0], 0.0f, 1e-6f);
  EXPECT_EQ(q.decide(big).cls[kIntention], 1);
  big(0) = -1000.0f;
  EXPECT_EQ(q.decide(big).cls[kIntention], 0);
}

TEST(DnnInt8, RefusesAnUncalibratedModel) {
  Model m = tiny_model();
  m.act_range.clear();
  EXPECT_THROW(Int8Model{m}, StartupError);
}

TEST(DnnInt8, CertifiesOnlyBoxesWhoseDecisionCannotChange) {
  const Int8Model q(tiny_model());
  Input c = Input::Zero();
  c(0) = 1.0f;  // intention yes by a margin of ~4 logits
  c(1) = 1.0f;
  const Decision d = q.decide(c);
  EXPECT_TRUE(q.certify(c - Input::Constant(0.2f), c + Input::Constant(0.2f), d));
  // Input 0 crossing zero flips the intention head.
  EXPECT_FALSE(q.certify(c - Input::Constant(1.2f), c + Input::Constant(1.2f), d));
  // A wrong decision is never certified.
  Decision other = d;
  other.cls[kIntention] ^= 1;
  EXPECT_FALSE(q.certify(c - Input::Constant(0.01f), c + Input::Constant(0.01f), other));
}

TEST(DnnInt8, ExhaustiveGridCheckIsExactAndAgreesWithIbp) {
  const Int8Model q(tiny_model());
  Input c = Input::Zero();
  c(0) = 1.0f, c(1) = 1.0f;
  const Decision d = q.decide(c);
  Input lo = c, hi = c;
  lo(0) = 0.8f, hi(0) = 1.2f;  // only input 0 varies: ~26 grid points
  EXPECT_EQ(q.certify_exhaustive(lo, hi, d, 1000), std::optional<bool>(true));
  EXPECT_TRUE(q.certify(lo, hi, d));
  lo(0) = -0.2f;  // crosses zero: the intention head flips
  EXPECT_EQ(q.certify_exhaustive(lo, hi, d, 1000), std::optional<bool>(false));
  EXPECT_FALSE(q.certify(lo, hi, d));
  EXPECT_FALSE(q.certify_exhaustive(c - Input::Constant(0.5f), c + Input::Constant(0.5f), d, 1000).has_value());
}

TEST(DnnModelFile, RoundTripsAndNamesTheBadField) {
  const Model m = tiny_model();
  const std::string p = tmp("tiny.model.json");
  save_model(m, p);
  const Model r = load_model(p);
  EXPECT_EQ(r.version, "tiny-v1");
  EXPECT_EQ(r.layers.size(), 2u);
  EXPECT_TRUE(r.layers[1].w.isApprox(m.layers[1].w));
  EXPECT_EQ(r.act_range, m.act_range);
  EXPECT_EQ(r.labels.time_class_s, m.labels.time_class_s);

  std::ifstream in(p);
  nlohmann::json j;
  in >> j;
  auto with = [&](const std::function<void(nlohmann::json&)>& f) {
    nlohmann::json k = j;
    f(k);
    return load_error(k.dump());
  };
  EXPECT_NE(with([](auto& k) { k["format_version"] = 7; }).find("field 'format_version': 7"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["layers"][0]["weights"].erase(0); }).find("layers[0].weights"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["features"][3] = "blink"; }).find("features[3]"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["normalisation"]["sd"][2] = 0.0; }).find("sd must be > 0"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k.erase("labels"); }).find("labels.time_lo_s"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["feature_set_version"] = 2; }).find("feature_set_version"), std::string::npos);
  EXPECT_NE(load_error("{nope").find("not JSON"), std::string::npos);
}

TEST(DnnRegions, LookupIsABoxAndTheFileIsChecked) {
  Regions r;
  r.model_version = "tiny-v1";
  Regions::Box b;
  b.centre = Input::Zero();
  b.eps = 0.5f;
  r.boxes.push_back(b);
  Input x = Input::Constant(0.49f);  // a corner: L2 distance 1.7 > eps, still inside the box
  EXPECT_EQ(r.find(x), 0);
  x(11) = 0.51f;
  EXPECT_EQ(r.find(x), -1);
  const std::string p = tmp("tiny.regions.json");
  save_regions(r, p, "test");
  const Regions l = load_regions(p);
  ASSERT_EQ(l.boxes.size(), 1u);
  EXPECT_FLOAT_EQ(l.boxes[0].eps, 0.5f);
  std::ofstream(p) << R"({"format":"safescad-dnn-regions","format_version":1,"model_version":"x","boxes":[{"centre":[0,0,0,0,0,0,0,0,0,0,0,0],"eps":-1,"decision":[1,1,1]}]})";
  try {
    (void)load_regions(p);
    FAIL();
  } catch (const StartupError& e) {
    EXPECT_NE(std::string(e.what()).find("boxes[0].eps"), std::string::npos) << e.what();
  }
}

TEST(DnnAttentiveness, MapsPredictionsSpeedAndRobustnessToALevel) {
  const LabelInfo li = tiny_model().labels;  // time classes 1.8 / 2.8 / 5.3 s, quality 0.3 / 0.65 / 0.8
  AttentivenessThresholds t;  // A: <= 3.5..3.0 s and q >= 0.6; S: <= 6.0..5.0 s and q >= 0.2
  t.semi_max_time_s = {6.0, 5.0};
  t.attentive_min_quality = 0.6;
  t.semi_min_quality = 0.2;
  EXPECT_EQ(attentiveness(dec(0, 0, 2), li, 30, true, t), Level::Inattentive);  // no intention
  EXPECT_EQ(attentiveness(dec(1, 0, 2), li, 60, true, t), Level::Attentive);
  EXPECT_EQ(attentiveness(dec(1, 1, 1), li, 60, true, t), Level::Attentive);
  EXPECT_EQ(attentiveness(dec(1, 1, 0), li, 60, true, t), Level::Semi);         // poor quality
  // A slow take-over (5.3 s) is acceptable as S at 30 km/h but not at 60 km/h.
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 30, true, t), Level::Semi);
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 60, true, t), Level::Inattentive);
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 40, true, t), Level::Semi);         // limit 5.67 s at 40 km/h
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 55, true, t), Level::Inattentive);  // limit 5.17 s
  // Outside every verified region: one level lower.
  EXPECT_EQ(attentiveness(dec(1, 0, 2), li, 60, false, t), Level::Semi);
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 30, false, t), Level::Inattentive);
  EXPECT_EQ(attentiveness(dec(0, 0, 2), li, 30, false, t), Level::Inattentive);
  EXPECT_DOUBLE_EQ(interpolate({3.5, 3.0}, {30, 60}, 45), 3.25);
  EXPECT_DOUBLE_EQ(interpolate({3.5, 3.0}, {30, 60}, 0), 3.5);
  EXPECT_DOUBLE_EQ(interpolate({3.5, 3.0}, {30, 60}, 120), 3.0);
}

TEST(DnnSettings, ValidatesTheSection) {
  auto err = [](const std::string& text) {
    ConfigReader c = ConfigReader::from_string(text, "t.toml");
    try {
      (void)load_dnn_settings(c);
      c.finish();
    } catch (const StartupError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(err(""), "");
  EXPECT_NE(err("speeds_kmh = [30.0]").find("speeds_kmh"), std::string::npos);
  EXPECT_NE(err("attentive_max_time_s = [3.0, 4.0]").find("must not grow with speed"), std::string::npos);
  EXPECT_NE(err("semi_max_time_s = [2.0, 2.0]").find("attentive_max_time_s <= semi_max_time_s"), std::string::npos);
  EXPECT_NE(err("model = \"\"").find("model"), std::string::npos);
  EXPECT_NE(err("modle = \"x\"").find("modle"), std::string::npos);
}

TEST(DnnAnalyserTest, PublishesPredictionsAndGoesUnknownWithoutFeatures) {
  Model m = tiny_model();
  Regions r;
  r.model_version = m.version;
  Regions::Box b;
  b.centre = Input::Zero();
  b.centre(0) = 1.0f, b.centre(1) = 1.0f;
  b.eps = 0.1f;
  r.boxes.push_back(b);
  DnnSettings s;
  s.debounce = 1;
  s.debounce_s = 0.0;
  DnnAnalyser a(m, r, s);
  EXPECT_EQ(a.name(), "dnn");
  EXPECT_EQ(a.model_version(), "tiny-v1");
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  f.value[0] = 1.0, f.value[1] = 1.0;
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 0.0;  // also input 7 = 0
  msg::SensorSample latest{};
  Assessment x = a.assess(f, latest);
  EXPECT_TRUE(x.robust);
  EXPECT_GT(x.intention, 0.85f);  // logits 2 vs 0
  EXPECT_GT(x.takeover_time_s, 0.0f);
  EXPECT_GT(x.takeover_quality, 0.0f);
  EXPECT_NE(x.level, Level::Unknown);
  f.value[0] = 1.5;
  x = a.assess(f, latest);
  EXPECT_FALSE(x.robust);
  f.value[0] = -2.0;  // intention no
  x = a.assess(f, latest);
  EXPECT_EQ(x.level, Level::Inattentive);
  EXPECT_LT(x.intention, 0.1f);
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = i < 3 ? 30 : 0;
  EXPECT_EQ(a.assess(f, latest).level, Level::Unknown);
  r.model_version = "other";
  EXPECT_THROW(DnnAnalyser(m, r, s), StartupError);
}

TEST(DnnAnalyserTest, OutsideTheRegionsTheLevelIsOneLowerUnlessSwitchedOff) {
  const Model m = tiny_model();
  Regions none;
  none.model_version = m.version;  // no certified box at all
  DnnSettings s;
  s.debounce = 1;
  s.debounce_s = 0.0;
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  f.value[0] = 1.0, f.value[1] = 1.0, f.value[2] = 2.0;  // intention yes, time medium, quality high
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 60.0;
  msg::SensorSample latest{};
  const Decision d = Int8Model(m).decide(m.normalise(f));
  const Level raw = attentiveness(d, m.labels, 60.0, true, s.thresholds);
  ASSERT_EQ(raw, Level::Attentive);
  DnnAnalyser lowered(m, none, s);
  EXPECT_EQ(lowered.assess(f, latest).level, Level::Semi);
  s.lower_outside_regions = false;
  DnnAnalyser flag_only(m, none, s);
  const Assessment a = flag_only.assess(f, latest);
  EXPECT_EQ(a.level, Level::Attentive);
  EXPECT_FALSE(a.robust);
}

TEST(DnnAnalyserTest, ShippedModelAndRegionsLoadAndAgree) {
  DnnAnalyser a{DnnSettings{}};
  EXPECT_EQ(a.model_version(), "takeover-v1");
  EXPECT_EQ(a.model().layers.size(), 3u);
  EXPECT_GT(a.regions().boxes.size(), 0u);
  for (const auto& b : a.regions().boxes) EXPECT_EQ(a.int8().decide(b.centre), b.decision);
}
