// Window features on hand-computable inputs; validation of sensor values.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "safescad/analyse/features.hpp"
#include "safescad/clock.hpp"

using namespace safescad;
using namespace safescad::analyse;

namespace {
msg::SensorSample sample(int64_t t_ns, uint32_t mask = kAllFieldsMask) {
  msg::SensorSample s{};
  copy_bounded(s.vehicle_id, "vehicle-1");
  s.stamp.sim_ns = t_ns;
  s.pupil_mm = 4.0f;
  s.heart_rate_bpm = 70.0f;
  s.rr_ms = 800.0f;
  s.speed_kmh = 50.0f;
  s.valid_mask = mask;
  return s;
}
constexpr int64_t kMs = 1'000'000;
}  // namespace

TEST(AnalyseSanitise, RejectsNonFiniteAndOutOfRangeFields) {
  msg::SensorSample s = sample(0);
  s.heart_rate_bpm = -5.0f;
  s.speed_kmh = 301.0f;
  s.eye_closure = 1.5f;
  s.gaze_x_deg = std::numeric_limits<float>::quiet_NaN();
  s.pupil_mm = std::numeric_limits<float>::infinity();
  const CleanSample c = sanitise(s);
  const uint32_t bad = field_bit(Field::HeartRate) | field_bit(Field::Speed) | field_bit(Field::EyeClosure) |
                       field_bit(Field::GazeX) | field_bit(Field::Pupil);
  EXPECT_EQ(c.rejected, bad);
  EXPECT_EQ(c.valid, kAllFieldsMask & ~bad);
}

TEST(AnalyseSanitise, FieldsFlaggedInvalidAreNeitherValidNorRejected) {
  msg::SensorSample s = sample(0, field_bit(Field::Speed) | (1u << 20));  // bit 20: beyond the fields
  s.heart_rate_bpm = -5.0f;  // garbage in an invalid field is not a rejection
  const CleanSample c = sanitise(s);
  EXPECT_EQ(c.valid, field_bit(Field::Speed));
  EXPECT_EQ(c.rejected, 0u);
}

TEST(AnalyseSanitise, AcceptsRangeEdges) {
  msg::SensorSample s = sample(0);
  s.eye_closure = 1.0f;
  s.speed_kmh = 300.0f;
  s.throttle = 0.0f;
  EXPECT_EQ(sanitise(s).rejected, 0u);
}

TEST(AnalyseFeatureWindow, MeansAndSampleStandardDeviation) {
  FeatureWindow w;
  const float gx[] = {1, 2, 3, 4};  // mean 2.5, sample variance 5/3
  for (int i = 0; i < 4; ++i) {
    msg::SensorSample s = sample(i * 10 * kMs);
    s.gaze_x_deg = gx[i];
    s.pupil_mm = 3.0f + static_cast<float>(i);  // 3 4 5 6 -> 4.5
    s.lane_offset_m = (i % 2) ? -0.5f : 0.25f;  // |.| mean 0.375
    s.throttle = 0.5f;
    w.push(sanitise(s));
  }
  const Features f = w.features();
  EXPECT_NEAR(f[Feature::GazeSdDeg], std::sqrt(5.0 / 3.0), 1e-9);
  EXPECT_NEAR(f[Feature::PupilMeanMm], 4.5, 1e-9);
  EXPECT_NEAR(f[Feature::LaneOffsetAbsMeanM], 0.375, 1e-9);
  EXPECT_NEAR(f[Feature::ThrottleMean], 0.5, 1e-9);
  EXPECT_NEAR(f[Feature::SpeedMeanKmh], 50.0, 1e-9);
  EXPECT_EQ(f.support_of(Feature::GazeSdDeg), 4u);
  EXPECT_EQ(f.samples, 4u);
  EXPECT_NEAR(f.span_s, 0.03, 1e-12);
}

TEST(AnalyseFeatureWindow, Perclos) {
  FeatureWindow w;
  const float closure[] = {0.1f, 0.9f, 0.8f, 0.95f, 0.0f};  // 0.8 is not above the threshold: 2 of 5
  for (int i = 0; i < 5; ++i) {
    msg::SensorSample s = sample(i * kMs);
    s.eye_closure = closure[i];
    w.push(sanitise(s));
  }
  EXPECT_NEAR(w.features()[Feature::Perclos], 0.4, 1e-12);
}

TEST(AnalyseFeatureWindow, RmssdOverDistinctBeats) {
  FeatureWindow w;
  // rr repeats until the next beat: beats 800, 820, 790, 790(same value: not a new beat), 830.
  const float rr[] = {800, 800, 820, 820, 790, 790, 830};
  for (int i = 0; i < 7; ++i) {
    msg::SensorSample s = sample(i * 100 * kMs);
    s.rr_ms = rr[i];
    w.push(sanitise(s));
  }
  // diffs 20, -30, 40 -> sqrt((400 + 900 + 1600) / 3)
  const Features f = w.features();
  EXPECT_NEAR(f[Feature::HrvRmssdMs], std::sqrt(2900.0 / 3.0), 1e-9);
  EXPECT_EQ(f.support_of(Feature::HrvRmssdMs), 3u);
}

TEST(AnalyseFeatureWindow, InvalidFieldsAreIgnored) {
  FeatureWindow w;
  for (int i = 0; i < 10; ++i) {
    msg::SensorSample s = sample(i * kMs);
    s.heart_rate_bpm = 60.0f;
    if (i % 2) {
      s.heart_rate_bpm = 100.0f;
      s.valid_mask &= ~field_bit(Field::HeartRate);  // flagged invalid: must not count
    }
    if (i == 3) s.heart_rate_bpm = -1.0f;  // out of range: must not count
    if (i == 3) s.valid_mask |= field_bit(Field::HeartRate);
    w.push(sanitise(s));
  }
  const Features f = w.features();
  EXPECT_NEAR(f[Feature::HeartRateMeanBpm], 60.0, 1e-9);
  EXPECT_EQ(f.support_of(Feature::HeartRateMeanBpm), 5u);
  EXPECT_EQ(f.support_of(Feature::GazeSdDeg), 10u);
}

TEST(AnalyseFeatureWindow, UnavailableFeaturesHaveNoSupport) {
  FeatureWindow w;
  w.push(sanitise(sample(0, field_bit(Field::Speed))));
  const Features f = w.features();
  EXPECT_FALSE(f.available(Feature::PupilMeanMm));
  EXPECT_FALSE(f.available(Feature::GazeSdDeg));
  EXPECT_EQ(f[Feature::PupilMeanMm], 0.0);
  EXPECT_TRUE(f.available(Feature::SpeedMeanKmh));
}

TEST(AnalyseFeatureWindow, EvictsSamplesOlderThanTheWindow) {
  WindowSettings ws;
  ws.length_s = 1.0;
  FeatureWindow w(ws);
  for (int i = 0; i <= 30; ++i) {  // 3 s at 10 Hz; pupil = i
    msg::SensorSample s = sample(i * 100 * kMs);
    s.pupil_mm = 1.0f + static_cast<float>(i) * 0.1f;
    w.push(sanitise(s));
  }
  // Window [2.0 s, 3.0 s]: i = 20..30, pupil mean 1 + 2.5
  EXPECT_EQ(w.size(), 11u);
  EXPECT_NEAR(w.features()[Feature::PupilMeanMm], 3.5, 1e-6);
}

TEST(AnalyseFeatureWindow, SteeringReversalRate) {
  WindowSettings ws;
  ws.reversal_gap_deg = 2.0;
  FeatureWindow w(ws);
  // 0 -> 5 (rising), back to 1 (reversal 1), up to 4 (reversal 2), wiggle by 1 (below the gap), down to 0 (reversal 3)
  const float steer[] = {0, 5, 1, 4, 3, 4, 0};
  for (int i = 0; i < 7; ++i) {
    msg::SensorSample s = sample(i * 500 * kMs);
    s.steering_deg = steer[i];
    w.push(sanitise(s));
  }
  EXPECT_NEAR(w.features()[Feature::SteeringReversalRateHz], 3.0 / 3.0, 1e-9);  // 3 reversals over 3 s
}

TEST(AnalyseFeatureWindow, SourceRestartStartsAfresh) {
  FeatureWindow w;
  for (int i = 0; i < 5; ++i) w.push(sanitise(sample(int64_t{100} * 1'000'000'000 + i * kMs)));
  w.push(sanitise(sample(0)));
  EXPECT_EQ(w.size(), 1u);
  EXPECT_EQ(w.restarts(), 1u);
}

TEST(AnalyseFeatureWindow, RunningSumsStayExactOverLongRuns) {
  WindowSettings ws;
  ws.length_s = 0.05;
  FeatureWindow w(ws);
  int64_t t = 0;
  for (int i = 0; i < 100000; ++i, t += kMs) {  // crosses several recomputations
    msg::SensorSample s = sample(t);
    s.gaze_x_deg = static_cast<float>((i * 7919) % 61) - 30.0f;
    w.push(sanitise(s));
  }
  // Reference over the same 51 samples.
  double sum = 0, sq = 0;
  int n = 0;
  for (int i = 100000 - 51; i < 100000; ++i) {
    const double x = static_cast<double>((i * 7919) % 61) - 30.0;
    sum += x, sq += x * x, ++n;
  }
  const double m = sum / n;
  EXPECT_EQ(w.size(), 51u);
  EXPECT_NEAR(w.features()[Feature::GazeSdDeg], std::sqrt((sq - n * m * m) / (n - 1)), 1e-6);
}

TEST(AnalyseFeatures, NamesRoundTrip) {
  for (int i = 0; i < kFeatureCount; ++i) EXPECT_EQ(feature_index(feature_name(static_cast<Feature>(i))), i);
  EXPECT_EQ(feature_index("no_such_feature"), -1);
  EXPECT_EQ(field_name(Field::Brake), "brake");
}
