// Requirement (issue 12, camera source): the eye-state rules on exact numbers: the eye
// aspect ratio, the calibrated open-eye baseline, closure > 0.8 exactly for closed frames,
// blinks and microsleeps counted from closure runs, PERCLOS over its window, and no eye
// state (never "open") without an informative calibration or a usable face.
#include <gtest/gtest.h>

#include "safescad/monitor/eye_state.hpp"

using namespace safescad::monitor;

namespace {
constexpr int64_t kFrameNs = 1'000'000'000 / 30;

EyeFrame frame(int64_t i, double ear, bool face = true) {
  EyeFrame f;
  f.t_ns = i * kFrameNs;
  f.face = face;
  f.ear[0] = f.ear[1] = ear;
  f.quality = 1.0;
  return f;
}

/// 30 fps: open at 0.33, closed frames at 0.10; a blink of `n` frames every `every` frames.
double ear_at(int64_t i, int every, int n) { return every > 0 && i % every < n ? 0.10 : 0.33; }

EyeSettings quick() {
  EyeSettings s;
  s.calibration_s = 4.0;
  s.perclos_window_s = 10.0;
  return s;
}
}  // namespace

TEST(EyeState, AspectRatioOfAKnownContour) {
  Landmarks l{};
  // Image-left eye: corners 4 apart, lids 1 above and below the axis: EAR = (2 + 2) / (2 * 4).
  l[36] = {0, 0}, l[37] = {1, -1}, l[38] = {3, -1}, l[39] = {4, 0}, l[40] = {3, 1}, l[41] = {1, 1};
  EXPECT_DOUBLE_EQ(eye_aspect_ratio(l, EyeSide::ImageLeft), 0.5);
  EXPECT_DOUBLE_EQ(eye_aspect_ratio(l, EyeSide::ImageRight), 0.0);  // coincident corners
}

TEST(EyeState, CalibratesThenCountsBlinksAndPerclos) {
  EyeStateTracker t(quick());
  int64_t i = 0;
  // Calibration: 4 s with a 3-frame blink every 60 frames.
  // 4 s of frame intervals end at frame 120.
  for (; i < 120; ++i) EXPECT_FALSE(t.update(frame(i, ear_at(i, 60, 3))).eyes_known);
  EXPECT_FALSE(t.calibration().done);
  EXPECT_TRUE(t.update(frame(i++, 0.33)).eyes_known);
  ASSERT_TRUE(t.calibration().done);
  ASSERT_TRUE(t.calibration().informative);
  EXPECT_NEAR(t.calibration().baseline_ear, 0.33, 1e-9);
  const uint64_t before = t.totals().blinks;
  EyeState s;
  // 20 s more: 10 blinks of 4 frames (133 ms) every 60 frames; PERCLOS = 4/60.
  for (; i < 720; ++i) {
    s = t.update(frame(i, ear_at(i, 60, 4)));
    ASSERT_TRUE(s.eyes_known);
    EXPECT_EQ(s.closed, ear_at(i, 60, 4) < 0.2);
    EXPECT_EQ(s.closure > 0.8, s.closed);
    EXPECT_EQ(static_cast<float>(s.closure) > 0.8f, s.closed);  // also in the wire type
  }
  EXPECT_EQ(t.totals().blinks - before, 10u);
  EXPECT_EQ(t.totals().microsleeps, 0u);
  ASSERT_TRUE(s.perclos);
  EXPECT_NEAR(*s.perclos, 4.0 / 60.0, 0.005);
  EXPECT_NEAR(s.mean_blink_s, 4.0 / 30.0, 1e-6);
  EXPECT_NEAR(s.blink_rate_per_min, 30.0, 1.0);
}

TEST(EyeState, MicrosleepAtItsConfiguredLength) {
  EyeSettings set = quick();
  set.microsleep_s = 0.5;
  EyeStateTracker t(set);
  int64_t i = 0;
  for (; i < 120; ++i) t.update(frame(i, ear_at(i, 60, 3)));
  for (; i < 150; ++i) t.update(frame(i, 0.33));
  const uint64_t blinks = t.totals().blinks;
  // 14 closed frames = 0.467 s: a blink. 15 frames = 0.5 s: a microsleep, flagged on its 15th frame.
  for (int k = 0; k < 14; ++k) EXPECT_FALSE(t.update(frame(i++, 0.1)).microsleep);
  t.update(frame(i++, 0.33));
  EXPECT_EQ(t.totals().blinks, blinks + 1);
  for (int k = 0; k < 15; ++k) EXPECT_EQ(t.update(frame(i++, 0.1)).microsleep, k == 14);
  EXPECT_EQ(t.totals().microsleeps, 1u);
  for (int k = 0; k < 30; ++k) t.update(frame(i++, 0.1));  // still the same microsleep
  t.update(frame(i++, 0.33));
  EXPECT_EQ(t.totals().microsleeps, 1u);
  EXPECT_EQ(t.totals().blinks, blinks + 1);  // a microsleep is not also a blink
}

TEST(EyeState, FlatRatioNeverCalibratesSoEyesStayUnknown) {
  // Glasses: the ratio barely moves when the lids close (0.31 -> 0.27).
  EyeStateTracker t(quick());
  for (int64_t i = 0; i < 600; ++i) {
    const EyeState s = t.update(frame(i, i % 60 < 4 ? 0.27 : 0.31));
    EXPECT_FALSE(s.eyes_known);
    EXPECT_FALSE(s.perclos.has_value());
    EXPECT_EQ(s.confidence, 0.0);
  }
  EXPECT_TRUE(t.calibration().done);
  EXPECT_FALSE(t.calibration().informative);
}

TEST(EyeState, LostFaceBreaksAClosureAndGivesNoState) {
  EyeStateTracker t(quick());
  int64_t i = 0;
  for (; i < 150; ++i) t.update(frame(i, ear_at(i, 60, 3)));
  const uint64_t blinks = t.totals().blinks;
  for (int k = 0; k < 3; ++k) t.update(frame(i++, 0.1));
  // The face goes: no state, and the interrupted closure is neither blink nor microsleep.
  for (int k = 0; k < 30; ++k) {
    const EyeState s = t.update(frame(i++, 0.0, false));
    EXPECT_FALSE(s.eyes_known);
    EXPECT_FALSE(s.gaze_known);
  }
  for (int k = 0; k < 10; ++k) EXPECT_TRUE(t.update(frame(i++, 0.33)).eyes_known);
  EXPECT_EQ(t.totals().blinks, blinks);
  EXPECT_EQ(t.totals().microsleeps, 0u);
}
