// Oracle mapping, rules classification on synthetic drivers, hysteresis/debounce, registry.
#include <gtest/gtest.h>

#include <cstring>
#include <type_traits>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/oracle.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/learn/synthetic.hpp"
#include "safescad/result.hpp"

using namespace safescad;
using namespace safescad::analyse;

namespace {
Features at_means(Level l, uint32_t support = 100) {
  const LevelMeans m = level_means(l);
  Features f;
  auto set = [&](Feature x, double v) {
    f.value[static_cast<size_t>(x)] = v;
    f.support[static_cast<size_t>(x)] = support;
  };
  set(Feature::GazeSdDeg, m.gaze_sd_deg);
  set(Feature::FixationMeanMs, m.fixation_ms);
  set(Feature::PupilMeanMm, m.pupil_mm);
  set(Feature::Perclos, m.perclos);
  set(Feature::HeartRateMeanBpm, m.heart_rate_bpm);
  set(Feature::SkinConductanceMeanUs, m.skin_conductance_us);
  return f;
}
const msg::SensorSample kNoSample{};
}  // namespace

TEST(AnalyseOracle, PassesGroundTruthMarkedAsSuch) {
  OracleAnalyser o;
  msg::SensorSample s{};
  s.truth_valid = true;
  for (auto [in, out] :
       {std::pair{safescad_msg_LEVEL_ATTENTIVE, Level::Attentive}, std::pair{safescad_msg_LEVEL_SEMI, Level::Semi},
        std::pair{safescad_msg_LEVEL_INATTENTIVE, Level::Inattentive}}) {
    s.true_level = in;
    const Assessment a = o.assess(Features{}, s);
    EXPECT_EQ(a.level, out);
    EXPECT_TRUE(a.from_ground_truth);
    EXPECT_EQ(a.intention, -1.0f);
    EXPECT_EQ(a.takeover_time_s, -1.0f);
    EXPECT_EQ(a.takeover_quality, -1.0f);
  }
}

TEST(AnalyseOracle, NoTruthMeansUnknown) {
  OracleAnalyser o;
  msg::SensorSample s{};
  s.truth_valid = false;
  s.true_level = safescad_msg_LEVEL_ATTENTIVE;
  EXPECT_EQ(o.assess(Features{}, s).level, Level::Unknown);
  s.truth_valid = true;
  const std::underlying_type_t<safescad_msg_Level> garbage = 7;  // from a foreign writer
  std::memcpy(&s.true_level, &garbage, sizeof garbage);
  EXPECT_EQ(o.assess(Features{}, s).level, Level::Unknown);
}

TEST(AnalyseRules, FeatureScoreInterpolatesBetweenAnchors) {
  const FeatureRule inc{{4, 9, 15}, 1.0, 1};
  EXPECT_DOUBLE_EQ(feature_score(inc, 4, 0.5), 0.0);
  EXPECT_DOUBLE_EQ(feature_score(inc, 6.5, 0.5), 0.5);
  EXPECT_DOUBLE_EQ(feature_score(inc, 12, 0.5), 1.5);
  EXPECT_DOUBLE_EQ(feature_score(inc, 100, 0.5), 2.5);  // clamped
  const FeatureRule dec{{4.0, 3.6, 3.2}, 1.0, 1};
  EXPECT_NEAR(feature_score(dec, 3.8, 0.5), 0.5, 1e-12);
  EXPECT_NEAR(feature_score(dec, 3.4, 0.5), 1.5, 1e-12);
  EXPECT_DOUBLE_EQ(feature_score(dec, 9.0, 0.5), -0.5);
}

TEST(AnalyseRules, ClassifiesFeaturesAtTheLevelMeans) {
  for (Level l : {Level::Attentive, Level::Semi, Level::Inattentive}) {
    RulesSettings s;
    s.debounce = 1;
    s.debounce_s = 0.0;
    s.debounce_s = 0.0;
    RulesAnalyser r(s);
    EXPECT_EQ(r.assess(at_means(l), kNoSample).level, l) << level_name(l);
    EXPECT_FALSE(r.assess(at_means(l), kNoSample).from_ground_truth);
  }
}

TEST(AnalyseRules, TooFewUsableFeaturesIsUnknown) {
  RulesSettings s;
  s.debounce = 1;
  s.debounce_s = 0.0;
  RulesAnalyser r(s);
  EXPECT_EQ(r.assess(at_means(Level::Attentive, 5), kNoSample).level, Level::Unknown);  // support below min 10
  Features f = at_means(Level::Attentive);
  for (auto x : {Feature::GazeSdDeg, Feature::FixationMeanMs, Feature::PupilMeanMm, Feature::Perclos})
    f.support[static_cast<size_t>(x)] = 0;  // 2 of 6 left, min_features 3
  EXPECT_EQ(r.assess(f, kNoSample).level, Level::Unknown);
  EXPECT_EQ(r.last_used(), 2);
}

TEST(AnalyseRules, DebounceNeedsKConsecutiveEvaluations) {
  RulesSettings s;
  s.debounce = 5;
  s.debounce_s = 0.0;
  RulesAnalyser r(s);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(r.assess(at_means(Level::Attentive), kNoSample).level, Level::Unknown);
  EXPECT_EQ(r.assess(at_means(Level::Attentive), kNoSample).level, Level::Attentive);
  // An interrupted run of I does not switch.
  for (int i = 0; i < 4; ++i) EXPECT_EQ(r.assess(at_means(Level::Inattentive), kNoSample).level, Level::Attentive);
  EXPECT_EQ(r.assess(at_means(Level::Attentive), kNoSample).level, Level::Attentive);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(r.assess(at_means(Level::Inattentive), kNoSample).level, Level::Attentive);
  EXPECT_EQ(r.assess(at_means(Level::Inattentive), kNoSample).level, Level::Inattentive);
  // Loss of features is reported at once (fail safe), not debounced.
  EXPECT_EQ(r.assess(Features{}, kNoSample).level, Level::Unknown);
}

TEST(AnalyseRules, HysteresisHoldsTheLevelNearABoundary) {
  RulesSettings s;
  s.debounce = 1;
  s.debounce_s = 0.0;
  s.hysteresis = 0.1;
  RulesAnalyser r(s);
  // Interpolate every feature to a given score: 0.55 is above the 0.5 boundary but inside the margin.
  auto at_score = [&](double score) {
    Features f = at_means(Level::Attentive);
    const LevelMeans a = level_means(Level::Attentive), m = level_means(Level::Semi);
    auto lerp = [&](double x0, double x1) { return x0 + score * (x1 - x0); };
    f.value[0] = lerp(a.gaze_sd_deg, m.gaze_sd_deg);
    f.value[1] = lerp(a.fixation_ms, m.fixation_ms);
    f.value[2] = lerp(a.pupil_mm, m.pupil_mm);
    f.value[3] = lerp(a.perclos, m.perclos);
    f.value[4] = lerp(a.heart_rate_bpm, m.heart_rate_bpm);
    f.value[6] = lerp(a.skin_conductance_us, m.skin_conductance_us);
    return f;
  };
  EXPECT_EQ(r.assess(at_score(0.2), kNoSample).level, Level::Attentive);
  EXPECT_EQ(r.assess(at_score(0.55), kNoSample).level, Level::Attentive);
  EXPECT_NEAR(r.last_score(), 0.55, 1e-9);
  EXPECT_EQ(r.assess(at_score(0.65), kNoSample).level, Level::Semi);
  EXPECT_EQ(r.assess(at_score(0.45), kNoSample).level, Level::Semi);  // leaving S needs < 0.4
  EXPECT_EQ(r.assess(at_score(0.35), kNoSample).level, Level::Attentive);
}

TEST(AnalyseRules, ResetForgetsTheDebouncedLevel) {
  RulesSettings s;
  s.debounce = 3;
  s.debounce_s = 0.0;
  RulesAnalyser r(s);
  for (int i = 0; i < 3; ++i) (void)r.assess(at_means(Level::Semi), kNoSample);
  ASSERT_EQ(r.assess(at_means(Level::Semi), kNoSample).level, Level::Semi);
  r.reset();
  EXPECT_EQ(r.assess(at_means(Level::Semi), kNoSample).level, Level::Unknown);
}

TEST(AnalyseRules, RejectsInconsistentSettings) {
  RulesSettings s;
  s.features[0].anchors = {4, 15, 9};  // not monotone
  EXPECT_THROW(RulesAnalyser{s}, StartupError);
  s = RulesSettings{};
  s.semi_above = 1.6;
  EXPECT_THROW(RulesAnalyser{s}, StartupError);
  s = RulesSettings{};
  for (auto& f : s.features) f.weight = 0.0;
  EXPECT_THROW(RulesAnalyser{s}, StartupError);
  s = RulesSettings{};
  s.min_features = 8;  // only 7 weighted
  EXPECT_THROW(RulesAnalyser{s}, StartupError);
}

TEST(AnalyseDebouncer, NeedsTheJourneyTimeAsWellAsTheCount) {
  Debouncer d(3, 500'000'000);
  const int64_t ms = 1'000'000;
  // Out of UNKNOWN the count suffices.
  EXPECT_EQ(d.update(Level::Attentive, 0), Level::Unknown);
  EXPECT_EQ(d.update(Level::Attentive, 100 * ms), Level::Unknown);
  EXPECT_EQ(d.update(Level::Attentive, 200 * ms), Level::Attentive);
  // 10 Hz: the count is met after 3 samples, the time only after 0.5 s.
  EXPECT_EQ(d.update(Level::Semi, 300 * ms), Level::Attentive);
  EXPECT_EQ(d.update(Level::Semi, 400 * ms), Level::Attentive);
  EXPECT_EQ(d.update(Level::Semi, 500 * ms), Level::Attentive);
  EXPECT_EQ(d.update(Level::Semi, 700 * ms), Level::Attentive);
  EXPECT_EQ(d.update(Level::Semi, 800 * ms), Level::Semi);
  // 1 kHz: the time is met quickly only if the count is too (both needed).
  EXPECT_EQ(d.update(Level::Attentive, 1000 * ms), Level::Semi);
  EXPECT_EQ(d.update(Level::Attentive, 1600 * ms), Level::Semi);  // 2 evaluations only
  EXPECT_EQ(d.update(Level::Attentive, 1601 * ms), Level::Attentive);
}

TEST(AnalyseDebouncer, KOfOneFollowsImmediately) {
  Debouncer d(1);
  EXPECT_EQ(d.update(Level::Semi), Level::Semi);
  EXPECT_EQ(d.update(Level::Attentive), Level::Attentive);
}

TEST(AnalyseRegistry, KnowsTheBuiltinsAndListsThemOnAnUnknownName) {
  const AnalyserRegistry r = builtin_registry();
  EXPECT_TRUE(r.contains("oracle"));
  EXPECT_TRUE(r.contains("rules"));
  EXPECT_TRUE(r.contains("dnn"));
  EXPECT_EQ(r.names_joined(), "dnn, oracle, rules");
  EXPECT_EQ(r.create_default("oracle")->name(), "oracle");
  EXPECT_EQ(r.create_default("dnn")->name(), "dnn");  // the shipped model, found via the compiled-in deploy dir
  EXPECT_EQ(r.create_default("rules")->name(), "rules");
  try {
    (void)r.create_default("dnn-typo");
    FAIL() << "no error";
  } catch (const StartupError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unknown analyser 'dnn-typo'"), std::string::npos) << m;
    EXPECT_NE(m.find("known: dnn, oracle, rules"), std::string::npos) << m;
  }
}

TEST(AnalyseRegistry, RefusesDuplicatesAndBadNames) {
  AnalyserRegistry r = builtin_registry();
  auto cfg = [](ConfigReader&) {
    return ConfiguredAnalyser{[] { return std::unique_ptr<Analyser>(new OracleAnalyser()); }, ""};
  };
  EXPECT_THROW(r.add("oracle", "again", cfg), StartupError);
  EXPECT_THROW(r.add("", "empty", cfg), StartupError);
  EXPECT_THROW(r.add("a-name-longer-than-16", "long", cfg), StartupError);
  r.add("another", "fine", cfg);
  EXPECT_TRUE(r.contains("another"));
}
