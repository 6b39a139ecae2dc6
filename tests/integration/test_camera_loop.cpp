// Integration test of the camera path (issue 12): a "falling asleep" video generated at
// test time from a real photograph runs through the four processes over DDS (loopback,
// private domain). The monitor reads it with --source camera at the video's own frame
// rate, the rules analyser classifies from the camera's eye fields (plus the simulator's
// physiology, scripted to the same story), and the alerts and the take-over window act:
// alerts once the eyes close, then a transition demand and a minimum-risk manoeuvre.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "camera_scenes.hpp"
#include "loop_harness.hpp"

using namespace safescad;
using safescad::testing::Loop;
namespace cs = safescad::camera_scenes;

namespace {
constexpr double kScale = 2.0;  // 10 fps video: 20 frames per real second
constexpr double kJourney = 48.0;
constexpr double kAsleep = 14.0;  // the eyes start closing here
}  // namespace

TEST(CameraLoop, FallingAsleepVideoGivesAlertsThenTakeOverAndMrm) {
  const auto model = monitor::load_landmark_model(monitor::FaceSettings{}.landmarks);
  cs::FaceScene scene(cs::photo_path("astronaut.png"), *model, {320, 240});
  cs::Script sc;
  sc.fps = 10;
  sc.open(kAsleep, 2.0, 1.0, 3);  // awake: a 0.3 s blink every 2 s (calibration: the first 5 s)
  // Falling asleep: ever longer closures, short reopenings, the head drifting side to side.
  cs::FaceScene::Spec s;
  for (double t = kAsleep, k = 0; t < kJourney + 2; k += 1) {
    const double closed = std::min(1.0 + 0.5 * k, 4.0);
    s.closure = 1.0;
    s.yaw_deg = (static_cast<int>(k) % 2 ? 12.0 : -12.0);
    sc.hold(closed, s);
    s.closure = 0.0;
    sc.hold(0.3, s);
    t += closed + 0.3;
  }
  // Written before the loop exists: the loop's journey clock starts when it is made.
  const auto dir = std::filesystem::temp_directory_path() / ("safescad_camera_loop_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string video = (dir / "asleep.avi").string();
  cs::write_video(scene, sc, video);
  Loop loop(21, kScale, 4.0);  // 4 s start-up: the monitor loads the 99.7 MB landmark model first
  const std::string cfg = loop.dir() + "/monitor.toml";
  std::ofstream(cfg) << "[camera]\ncalibration_s = 5.0\n";

  loop.start("execute", {"--journey", std::to_string(kJourney)});
  loop.start("plan");
  loop.start("analyse", {"--analyser", "rules"});
  loop.observe();
  loop.start("monitor",
             {"--config", cfg, "--source", "camera", "--video", video, "--driver-script",
              "0:A," + std::to_string(kAsleep) + ":I", "--journey", std::to_string(kJourney), "--seed", "3"});
  loop.wait_until_journey(kJourney);
  for (int i = 0; i < 400 && !loop.stage("monitor").poll(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(loop.stage("monitor").poll().value_or(-1), 0) << loop.log_of("monitor");

  const auto cmds = loop.commands();
  ASSERT_FALSE(cmds.empty()) << loop.log_of("execute");
  // What the analyser itself published: A while awake, I once asleep (it also publishes
  // UNKNOWN in the first second and in any stale episode of a loaded machine; the planner's
  // fail-safe alerts on those as designed, so silence while awake is not asserted here).
  ASSERT_EQ(loop.stage("analyse").stop(), 0);  // its stats file is written at exit
  std::ifstream ain(loop.stats_path("analyse"));
  const auto an = nlohmann::json::parse(ain);
  const auto& pub = an["published"];
  // The agreement with the story (the simulator's truth is the video's script), for docs.
  std::printf("camera loop: analyser published %s; against the script %s\n", pub.dump().c_str(),
              an["truth_agreement"].dump().c_str());
  EXPECT_GT(pub["A"].get<int>(), 20)
      << an.dump();  // > 2 s of the ~13 s awake (10 Hz; start-up and calibration eat some)
  EXPECT_GT(pub["I"].get<int>(), 150) << an.dump();  // > 15 s of the ~34 s asleep
  EXPECT_LT(pub["I"].get<int>(), 340) << an.dump();  // not while awake

  const safescad::testing::Received* alert = nullptr;
  const safescad::testing::Received* mrm = nullptr;
  for (const auto& c : cmds) {
    if (!alert && c.t_s >= kAsleep && (c.cmd.acoustic || c.cmd.haptic)) alert = &c;
    if (!mrm && c.cmd.mrm) mrm = &c;
  }
  ASSERT_NE(alert, nullptr) << loop.log_of("analyse");
  EXPECT_LE(alert->t_s, kAsleep + 10.0);  // the 3 s window fills with closed eyes
  ASSERT_NE(mrm, nullptr) << loop.log_of("analyse") << loop.log_of("execute");
  EXPECT_TRUE(mrm->cmd.transition_demand);
  EXPECT_GE(mrm->t_s, kAsleep + 14.0);  // tau = 15 s of I, which starts once the eyes close
  EXPECT_LE(mrm->t_s, kAsleep + 10.0 + 15.0 + 1.5);
  EXPECT_FLOAT_EQ(mrm->cmd.speed_setpoint_kmh, 0.0f);

  std::ifstream in(loop.stats_path("monitor"));
  const auto st = nlohmann::json::parse(in);
  const auto& cam = st["camera"];
  EXPECT_EQ(st["source"], "camera");
  EXPECT_TRUE(cam["calibration"]["informative"].get<bool>()) << cam.dump() << loop.log_of("monitor");
  EXPECT_GE(cam["eyes"]["blinks"].get<int>(), 2) << cam.dump();
  EXPECT_GE(cam["eyes"]["microsleeps"].get<int>(), 5) << cam.dump();
  // Every frame up to the journey end is processed, dropped (behind the journey clock) or
  // skipped (before a late start), and counted; a loaded machine drops some.
  EXPECT_EQ(cam["frames"].get<int>() + cam["dropped_frames"].get<int>() + cam["skipped_frames"].get<int>(),
            static_cast<int>(sc.at(kJourney)))
      << cam.dump();
  EXPECT_LT(cam["dropped_frames"].get<int>(), static_cast<int>(sc.at(kJourney)) / 2) << cam.dump();
  std::filesystem::remove_all(dir);
}
