// Requirement (issue 12, camera source) on real faces: videos generated at test time from
// Debian's photographs with known truth. PERCLOS within 0.02 of the truth, blink count
// exact, microsleeps detected, a face with glasses that flatten the eye ratio gives no eye
// state (low confidence) rather than a wrong PERCLOS, a lost face / dark / frozen frames
// give missing fields and, after face_lost_s, no driver-state fields at all; head turns move
// the gaze proxy; the video file path runs at the file's frame rate and --features-out
// writes the replay format.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "camera_scenes.hpp"
#include "safescad/monitor/camera_source.hpp"

using namespace safescad;
using namespace safescad::monitor;
namespace cs = safescad::camera_scenes;

namespace {
const cv::Size kSize(320, 240);  // small frames keep the suite fast; the bench measures 640x480

std::shared_ptr<const LandmarkModel> model() {
  static const auto m = load_landmark_model(FaceSettings{}.landmarks);
  return m;
}

CameraParams params() {
  CameraParams p;
  p.eyes.calibration_s = 4.0;
  p.eyes.perclos_window_s = 20.0;
  p.face_lost_s = 1.0;
  return p;
}

struct Outcome {
  std::vector<EyeState> states;
  std::vector<FrameVerdict> verdicts;
  EyeTotals totals;
  EyeCalibration cal;
};

/// Renders and processes a script frame by frame (no file): the pipeline and rules only.
Outcome run(cs::FaceScene& scene, const cs::Script& sc, const CameraParams& p, uint64_t seed = 7) {
  FacePipeline face(p.face, model());
  EyeStateTracker eyes(p.eyes);
  cv::RNG rng(seed);
  Outcome r;
  for (size_t i = 0; i < sc.frames.size(); ++i) {
    const auto t = static_cast<int64_t>(std::llround(static_cast<double>(i) * 1e9 / sc.fps));
    const FaceResult f = face.process(scene.render(sc.frames[i], rng), t);
    r.verdicts.push_back(f.verdict);
    r.states.push_back(eyes.update(f.eye));
  }
  r.totals = eyes.totals();
  r.cal = eyes.calibration();
  return r;
}

/// Blinks of the script whose frames all lie in [from, to).
int true_blinks(const cs::Script& sc, size_t from, double max_s) {
  int n = 0;
  for (size_t i = from; i < sc.frames.size();) {
    if (!sc.closed(i)) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < sc.frames.size() && sc.closed(j)) ++j;
    if (static_cast<double>(j - i) / sc.fps < max_s && i > from && j < sc.frames.size()) ++n;
    i = j;
  }
  return n;
}

cs::FaceScene& astronaut() {
  static cs::FaceScene s(cs::photo_path("astronaut.png"), *model(), kSize);
  return s;
}
cs::FaceScene& grace() {
  static cs::FaceScene s(cs::photo_path("grace_hopper.jpg"), *model(), kSize);
  return s;
}
}  // namespace

TEST(CameraFaces, PerclosAndBlinksOnARealFace) {
  cs::Script sc;
  sc.open(4.0, 1.5, 0.5).open(20.0, 2.1, 0.7, 3).closure(0.3).open(1.0);
  const Outcome r = run(astronaut(), sc, params());
  ASSERT_TRUE(r.cal.informative) << r.cal.to_json().dump();
  const size_t last = sc.frames.size() - 1;
  ASSERT_TRUE(r.states[last].perclos);
  const size_t from = last + 1 - static_cast<size_t>(20.0 * sc.fps) + 1;
  EXPECT_NEAR(*r.states[last].perclos, sc.perclos(from, last + 1), 0.02);
  const size_t calibrated = sc.at(4.0);
  EXPECT_EQ(static_cast<int>(r.totals.blinks), true_blinks(sc, calibrated, 0.5));
  EXPECT_EQ(r.totals.microsleeps, 0u);
  for (size_t i = calibrated + 1; i < sc.frames.size(); ++i) ASSERT_TRUE(r.states[i].eyes_known) << "frame " << i;
}

TEST(CameraFaces, MicrosleepsAndSlowClosure) {
  cs::Script sc;
  sc.open(4.0, 1.5, 0.5).open(1.0).closure(0.8).open(1.0).slow_close(1.0).closure(0.6).open(1.0).closure(0.2).open(0.5);
  const Outcome r = run(astronaut(), sc, params());
  ASSERT_TRUE(r.cal.informative);
  EXPECT_EQ(r.totals.microsleeps, 2u);  // 0.8 s closed; the slow closure then 0.6 s closed
  EXPECT_EQ(r.totals.blinks, 1u);       // the 0.2 s closure
  // During the slow closure the measured closure rises (more than it falls).
  const size_t a = sc.at(6.0), b = sc.at(7.3);
  EXPECT_LT(r.states[a].closure, 0.5);
  EXPECT_GT(r.states[b].closure, 0.8);
}

TEST(CameraFaces, GlassesThatFlattenTheRatioGiveNoEyeStateNotAWrongPerclos) {
  cs::Script sc;
  sc.fps = 10;
  sc.open(24.0, 2.0, 0.5, 3);
  const Outcome r = run(grace(), sc, params());
  EXPECT_TRUE(r.cal.done);
  EXPECT_FALSE(r.cal.informative) << r.cal.to_json().dump();
  for (const EyeState& s : r.states) {
    EXPECT_FALSE(s.eyes_known);
    EXPECT_EQ(s.confidence, 0.0);
    EXPECT_FALSE(s.perclos.has_value());
  }
  // The face itself is seen: gaze stays known.
  EXPECT_TRUE(r.states.back().gaze_known);
}

TEST(CameraFaces, HeadTurnsMoveTheGazeProxy) {
  cs::Script sc;
  sc.open(4.0, 1.5, 0.5).open(1.0);
  cs::FaceScene::Spec turned;
  turned.yaw_deg = 20;  // a spherical warp of the photo: the nose moves more than the cheeks
  sc.hold(1.0, turned);
  const Outcome r = run(astronaut(), sc, params());
  ASSERT_TRUE(r.cal.done);
  const size_t still = sc.at(5.0) - 1;
  ASSERT_TRUE(r.states[still].gaze_dispersion_deg);
  EXPECT_LT(*r.states[still].gaze_dispersion_deg, 3.0);  // a still head: pose noise only
  std::vector<double> yaw;
  for (size_t i = sc.at(5.0) + 1; i < sc.frames.size(); ++i)
    if (r.states[i].gaze_known) yaw.push_back(r.states[i].gaze_x_deg);
  ASSERT_GE(yaw.size(), (sc.frames.size() - sc.at(5.0)) / 2);  // a 20 degree turn is still a face
  std::nth_element(yaw.begin(), yaw.begin() + static_cast<std::ptrdiff_t>(yaw.size() / 2), yaw.end());
  EXPECT_GT(std::fabs(yaw[yaw.size() / 2]), 8.0);
  // Within the 3 s gaze window the turn shows as dispersion.
  const EyeState& turning = r.states[sc.at(5.5)];
  ASSERT_TRUE(turning.gaze_dispersion_deg);
  EXPECT_GT(*turning.gaze_dispersion_deg, 3.0);
}

TEST(CameraFaces, LostDarkAndFrozenFramesGiveNoEyeState) {
  cs::Script sc;
  sc.open(4.0, 1.5, 0.5).open(1.0);
  cs::FaceScene::Spec away;
  away.shift_x = 0.9;
  cs::FaceScene::Spec dark;
  dark.gain = 0.08;
  cs::FaceScene::Spec frozen;
  frozen.freeze = true;
  sc.hold(1.0, away).open(1.0).hold(1.0, dark).open(1.0).hold(1.0, frozen).open(1.0);
  const Outcome r = run(astronaut(), sc, params());
  ASSERT_TRUE(r.cal.informative);
  auto check = [&](double from, double to, FrameVerdict v) {
    for (size_t i = sc.at(from) + 1; i < sc.at(to); ++i) {
      EXPECT_EQ(r.verdicts[i], v) << "frame " << i;
      EXPECT_FALSE(r.states[i].eyes_known) << "frame " << i;
      EXPECT_FALSE(r.states[i].gaze_known) << "frame " << i;
    }
  };
  check(5.0, 6.0, FrameVerdict::NoFace);
  check(7.0, 8.0, FrameVerdict::Dark);
  check(9.0, 10.0, FrameVerdict::Frozen);
  EXPECT_TRUE(r.states.back().eyes_known);  // and it comes back
}

TEST(CameraSource, VideoFileFusedWithTheSimulatorAndFeaturesOut) {
  const auto dir = std::filesystem::temp_directory_path() / ("safescad_camera_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string video = (dir / "drive.avi").string(), csv = (dir / "features.csv").string();
  cs::Script sc;
  sc.fps = 10;
  cs::FaceScene::Spec away;
  away.shift_x = 0.9;
  sc.open(4.0, 1.5, 0.5).open(1.0).hold(2.5, away).open(1.5);
  cs::write_video(astronaut(), sc, video);
  CameraParams p = params();
  p.features_out = csv;
  p.stop_at_video_end = true;
  SimParams sim;
  sim.rate_hz = 4;
  sim.signals.vehicle_dropout = 0;
  CameraSource src(p, open_video(video), std::make_unique<SimSource>(sim), model());
  std::vector<Sample> out;
  while (auto t = src.next_sample_ns()) {
    out.push_back(src.take_sample());
    EXPECT_EQ(out.back().t_ns, *t);
  }
  src.finish(out.back().t_ns);
  ASSERT_TRUE(src.tracker().calibration().informative) << src.stats().dump();
  ASSERT_EQ(out.size(), sc.frames.size());
  for (size_t i = 0; i < out.size(); ++i) {
    const Sample& s = out[i];
    EXPECT_EQ(s.t_ns, static_cast<int64_t>(i) * 100'000'000) << i;  // the file's own 10 fps
    EXPECT_FALSE(s.valid(Field::PupilMm));                          // never measured by the camera
    EXPECT_FALSE(s.valid(Field::FixationMs));
    EXPECT_TRUE(s.valid(Field::SpeedKmh));  // the simulator's vehicle, every frame
    EXPECT_TRUE(s.truth.has_value());
    const double t = static_cast<double>(s.t_ns) / 1e9;
    if (t > 4.05 && t < 4.95) {
      EXPECT_TRUE(s.valid(Field::EyeClosure)) << t;
      EXPECT_TRUE(s.valid(Field::GazeX)) << t;
      EXPECT_TRUE(s.valid(Field::HeartRate)) << t;
    }
    if (t > 5.05 && t < 7.45) {
      EXPECT_FALSE(s.valid(Field::EyeClosure)) << t;  // face gone: never "eyes open"
      EXPECT_FALSE(s.valid(Field::GazeX)) << t;
    }
    // More than face_lost_s (1 s) without a face: no driver-state field at all.
    if (t > 6.15 && t < 7.45) {
      EXPECT_EQ(s.valid_mask & 0xffu, 0u) << t;
    }
    if (t > 5.05 && t < 5.95) {
      EXPECT_TRUE(s.valid(Field::HeartRate)) << t;
    }
    if (t > 7.65) {  // back
      EXPECT_TRUE(s.valid(Field::EyeClosure)) << t;
    }
  }
  const auto st = src.stats();
  EXPECT_EQ(st["frames"], sc.frames.size());
  EXPECT_EQ(st["dropped_frames"], 0u);
  EXPECT_GT(st["verdicts"]["no_face"].get<int>(), 20);
  // --features-out: the replay format, read back by the one reader, equal to what was produced.
  CsvReader reader(csv);
  size_t n = 0;
  while (auto row = reader.next()) {
    ASSERT_TRUE(*row) << row->error().message;
    ASSERT_LT(n, out.size());
    EXPECT_EQ((*row)->t_ns, out[n].t_ns);
    EXPECT_EQ((*row)->valid_mask, out[n].valid_mask);
    for (int f = 0; f < kFieldCount; ++f)
      if (out[n].valid(static_cast<Field>(f))) {
        EXPECT_EQ((*row)->value[static_cast<size_t>(f)], out[n].value[static_cast<size_t>(f)]);
      }
    ++n;
  }
  EXPECT_EQ(n, out.size());
  std::filesystem::remove_all(dir);
}

TEST(CameraSource, BadInputIsRefusedByName) {
  EXPECT_THROW(open_video("/nonexistent/drive.avi"), StartupError);
  try {
    load_landmark_model("/nonexistent/model.dat");
    FAIL();
  } catch (const StartupError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.dat"), std::string::npos);
  }
  FaceSettings f;
  f.cascade = "/nonexistent/cascade.xml";
  try {
    FacePipeline p(f, model());
    FAIL();
  } catch (const StartupError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/cascade.xml"), std::string::npos);
  }
}
