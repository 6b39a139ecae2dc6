// The per-driver baseline calibration (analyse/baseline.hpp): the personal offset of a
// corrected feature is recovered whatever levels the driver goes through while it is
// estimated, once per period, from full windows only, then frozen; only corrected,
// available features are shifted; a bad spec is refused by name.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>

#include "safescad/analyse/baseline.hpp"
#include "safescad/analyse/dnn.hpp"
#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/vehicle.hpp"

using namespace safescad;
using namespace safescad::analyse;
namespace dnn = safescad::analyse::dnn;

namespace {
constexpr int kLevelF = static_cast<int>(Feature::GazeSdDeg);
constexpr int kHr = static_cast<int>(Feature::HeartRateMeanBpm);
constexpr int kPupil = static_cast<int>(Feature::PupilMeanMm);
constexpr int kSpeed = static_cast<int>(Feature::SpeedMeanKmh);

BaselineSpec spec() {
  BaselineSpec s;
  s.enabled = true;
  s.updates = 100;
  s.period_s = 1.0;
  s.min_span_s = 2.0;
  s.level_feature = kLevelF;
  s.level_anchors = {4.0, 9.0, 15.0};
  s.corrected[kHr] = true;
  s.anchors[kHr] = {75.0, 70.0, 64.0};
  s.corrected[kPupil] = true;
  s.anchors[kPupil] = {4.0, 3.6, 3.2};
  return s;
}

Features window(int level, double hr_offset, double pupil_offset, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const std::array<double, 3> gaze{4.0, 9.0, 15.0}, hr{75.0, 70.0, 64.0}, pupil{4.0, 3.6, 3.2};
  Features f;
  f.span_s = 3.0;
  auto set = [&](int i, double v) {
    f.value[static_cast<size_t>(i)] = v;
    f.support[static_cast<size_t>(i)] = 30;
  };
  set(kLevelF, gaze[static_cast<size_t>(level)] * (1.0 + 0.1 * n(rng)));
  set(kHr, hr[static_cast<size_t>(level)] + hr_offset + 0.3 * n(rng));
  set(kPupil, pupil[static_cast<size_t>(level)] + pupil_offset + 0.03 * n(rng));
  set(kSpeed, 60.0);
  return f;
}
}  // namespace

TEST(Baseline, NearestLevelOnALogScale) {
  const BaselineSpec s = spec();
  EXPECT_EQ(nearest_level(s, 3.0), 0);
  EXPECT_EQ(nearest_level(s, 5.9), 0);  // log midpoint of 4 and 9 is 6
  EXPECT_EQ(nearest_level(s, 6.1), 1);
  EXPECT_EQ(nearest_level(s, 11.5), 1);  // log midpoint of 9 and 15 is 11.6
  EXPECT_EQ(nearest_level(s, 12.0), 2);
  EXPECT_EQ(nearest_level(s, 0.0), 0);  // no dispersion at all: as steady as it gets
}

// A driver 9 bpm above and 0.3 mm below the population, through every level while the
// baseline is made (A, S, I in turn): the offsets are recovered, the corrected features
// are the population's, and a second driver with other offsets converges to its own.
TEST(Baseline, RecoversThePersonalOffsetsWhateverTheLevels) {
  for (auto [hr, pupil] : {std::pair{9.0, -0.3}, std::pair{-6.0, 0.25}}) {
    DriverBaseline b(spec());
    std::mt19937_64 rng(7);
    for (int k = 0; k < 300; ++k) {
      Features f = window(k / 20 % 3, hr, pupil, rng);
      b.observe(f, static_cast<int64_t>(k) * 1'000'000'000);
    }
    EXPECT_TRUE(b.frozen());
    EXPECT_EQ(b.updates(), 100);
    EXPECT_NEAR(b.offset(kHr), hr, 0.15);
    EXPECT_NEAR(b.offset(kPupil), pupil, 0.02);
    EXPECT_EQ(b.offset(kLevelF), 0.0);
    EXPECT_EQ(b.offset(kSpeed), 0.0);
    Features f = window(1, hr, pupil, rng);
    const double speed = f.value[kSpeed], gaze = f.value[kLevelF];
    b.apply(f);
    EXPECT_NEAR(f.value[kHr], 70.0, 1.5);
    EXPECT_NEAR(f.value[kPupil], 3.6, 0.12);
    EXPECT_EQ(f.value[kSpeed], speed);
    EXPECT_EQ(f.value[kLevelF], gaze);
  }
}

TEST(Baseline, OneUpdatePerPeriodFullWindowsOnlyThenFrozen) {
  DriverBaseline b(spec());
  std::mt19937_64 rng(1);
  // 10 Hz windows: one update per journey second.
  for (int k = 0; k < 50; ++k) b.observe(window(0, 5.0, 0.0, rng), static_cast<int64_t>(k) * 100'000'000);
  EXPECT_EQ(b.updates(), 5);
  // A short window (the journey's first seconds) and one without the level feature do not count.
  Features shortw = window(0, 5.0, 0.0, rng);
  shortw.span_s = 1.0;
  b.observe(shortw, 10'000'000'000);
  EXPECT_EQ(b.updates(), 5);
  Features nogaze = window(0, 5.0, 0.0, rng);
  nogaze.support[kLevelF] = 0;
  b.observe(nogaze, 11'000'000'000);
  EXPECT_EQ(b.updates(), 5);
  for (int k = 0; k < 200; ++k)
    b.observe(window(0, 5.0, 0.0, rng), 12'000'000'000 + static_cast<int64_t>(k) * 1'000'000'000);
  ASSERT_TRUE(b.frozen());
  const double before = b.offset(kHr);
  // Frozen: a later, very different stretch no longer moves the estimate.
  for (int k = 0; k < 50; ++k)
    b.observe(window(0, -20.0, 0.0, rng), 400'000'000'000 + static_cast<int64_t>(k) * 1'000'000'000);
  EXPECT_EQ(b.offset(kHr), before);
}

TEST(Baseline, MissingFeaturesAreNotShiftedAndADisabledSpecDoesNothing) {
  DriverBaseline b(spec());
  std::mt19937_64 rng(2);
  for (int k = 0; k < 100; ++k) b.observe(window(0, 5.0, 0.1, rng), static_cast<int64_t>(k) * 1'000'000'000);
  Features f = window(0, 5.0, 0.1, rng);
  f.support[kHr] = 0;
  f.value[kHr] = 0.0;
  b.apply(f);
  EXPECT_EQ(f.value[kHr], 0.0);
  EXPECT_NEAR(f.value[kPupil], 4.0, 0.12);

  BaselineSpec off = spec();
  off.enabled = false;
  DriverBaseline d(off);
  Features g = window(0, 5.0, 0.1, rng);
  const Features before = g;
  d.observe(g, 0);
  d.apply(g);
  EXPECT_EQ(d.updates(), 0);
  EXPECT_EQ(g.value, before.value);
}

TEST(Baseline, BadSpecsAreRefusedByName) {
  EXPECT_EQ(spec().check(), "");
  auto bad = [](auto change, const std::string& what) {
    BaselineSpec s = spec();
    change(s);
    EXPECT_NE(s.check().find(what), std::string::npos) << s.check();
  };
  bad([](BaselineSpec& s) { s.updates = 0; }, "baseline.updates");
  bad([](BaselineSpec& s) { s.period_s = 0; }, "baseline.period_s");
  bad([](BaselineSpec& s) { s.level_feature = 12; }, "baseline.level_feature");
  bad([](BaselineSpec& s) { s.corrected[kLevelF] = true; }, "level feature cannot be corrected");
  bad([](BaselineSpec& s) { s.level_anchors = {4.0, 3.0, 15.0}; }, "strictly monotone");
  bad([](BaselineSpec& s) { s.level_anchors = {0.0, 9.0, 15.0}; }, "> 0");
  bad([](BaselineSpec& s) { s.anchors[kHr][1] = std::nan(""); }, "heart_rate_mean_bpm");
}

namespace {
// Share of A among the dnn analyser's levels over the last `measure_s` of a drive at one
// level and speed by a driver with these traits (the monitor's signal model, 10 Hz).
double share_read(const std::string& model, const monitor::DriverTraits& traits, Level level, double speed_kmh,
                  double drive_s, double measure_s, Level want) {
  dnn::DnnSettings ds;
  ds.model = "models/" + model + ".model.json";
  ds.regions = "models/" + model + ".regions.json";
  dnn::DnnAnalyser a(ds);
  monitor::SignalModel sig(monitor::SignalParams{}, traits, 11);
  monitor::VehicleParams vp;
  vp.initial_speed_kmh = speed_kmh;
  monitor::VehicleModel car(vp);
  car.set_setpoint(speed_kmh);
  FeatureWindow win;
  int n = 0, hit = 0;
  for (int k = 0; k < static_cast<int>(drive_s * 10); ++k) {
    if (k > 0) car.advance(0.1);
    monitor::Sample s;
    s.t_ns = static_cast<int64_t>(k) * 100'000'000;
    sig.physiology(level, s);
    sig.vehicle(car, k == 0 ? 0.0 : 0.1, s);
    msg::SensorSample m{};
    monitor::to_message(s, m);
    m.stamp.sim_ns = s.t_ns;
    win.push(sanitise(m));
    const Level l = a.assess(win.features(), m).level;
    if (k * 0.1 >= drive_s - measure_s) ++n, hit += l == want;
  }
  return static_cast<double>(hit) / n;
}
}  // namespace

// An attentive driver far from the label model's optimum (heart rate +2.5 sd, skin
// conductance +1.5 sd: arousal a = 2) at 60 km/h: the uncalibrated takeover-v2 reads them S,
// the baseline model takeover-v3 reads them A once calibrated; an average driver is read A by
// both; and a driver at I is still read I by takeover-v3 (the calibration does not erase levels).
TEST(Baseline, ShippedBaselineModelReadsADriverFarFromTheOptimumAsTheyAre) {
  monitor::DriverTraits far;
  far.heart_rate_bpm = 2.5 * 3.0;
  far.skin_conductance_us = 1.5 * 0.4;
  const monitor::DriverTraits mean{};
  const double v2_far = share_read("takeover-v2", far, Level::Attentive, 60, 400, 200, Level::Attentive);
  const double v3_far = share_read("takeover-v3", far, Level::Attentive, 60, 400, 200, Level::Attentive);
  const double v3_mean = share_read("takeover-v3", mean, Level::Attentive, 60, 400, 200, Level::Attentive);
  const double v2_mean = share_read("takeover-v2", mean, Level::Attentive, 60, 400, 200, Level::Attentive);
  const double v3_far_i = share_read("takeover-v3", far, Level::Inattentive, 60, 400, 200, Level::Inattentive);
  std::printf("read A: far driver v2 %.3f v3 %.3f; mean driver v2 %.3f v3 %.3f; far driver at I read I (v3) %.3f\n",
              v2_far, v3_far, v2_mean, v3_mean, v3_far_i);
  EXPECT_LT(v2_far, 0.5);
  EXPECT_GT(v3_far, 0.95);
  EXPECT_GT(v3_mean, 0.95);
  EXPECT_GT(v2_mean, 0.95);
  EXPECT_GT(v3_far_i, 0.95);
}
