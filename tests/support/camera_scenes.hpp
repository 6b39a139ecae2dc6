// Test-time driver videos with known ground truth, made from real face photographs that
// Debian packages ship (python3-skimage's astronaut.png, python-matplotlib-data's
// grace_hopper.jpg; scripts/setup.sh extracts them into <build>/testdata/faces): eyelids
// painted closed over the landmark contour by inpainting, head turns and rolls by warps, the
// face leaving the frame by a shift, dark frames by dimming, sensor noise on every frame.
// Used by the unit tests, the integration test and the benchmark; never by the runtime.
#pragma once
#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "safescad/monitor/face.hpp"

namespace safescad::camera_scenes {

/// <build>/testdata/faces/<name>; throws with the setup hint if the photo is absent.
std::string photo_path(const std::string& name);

/// A photo placed in the output frame with its face, landmarks and eyelids painted at
/// closure 0, 0.1, ..., 1 (fraction of the eye's height covered from the upper lid down).
class FaceScene {
 public:
  FaceScene(const std::string& photo, const monitor::LandmarkModel& model, cv::Size frame = {640, 480});
  struct Spec {
    double closure = 0;   // 0 open .. 1 closed (rounded to tenths)
    double yaw_deg = 0;   // head turn, by a spherical warp of the face
    double roll_deg = 0;  // in-plane rotation about the face centre
    double shift_x = 0;   // horizontal shift, in frame widths (>= ~0.8: the face has left)
    double gain = 1;      // brightness (0.05: a dark frame)
    bool freeze = false;  // repeat the previous frame exactly (a stuck capture)
  };
  /// Renders one frame; noise_sd > 0 adds the sensor noise that makes frames differ.
  cv::Mat render(const Spec& s, cv::RNG& rng, double noise_sd = 2.0);
  const cv::Rect& face_box() const noexcept { return box_; }
  const monitor::Landmarks& landmarks() const noexcept { return lm_; }
  cv::Size frame_size() const noexcept { return size_; }

 private:
  cv::Size size_;
  cv::Rect box_;
  monitor::Landmarks lm_{};
  std::array<cv::Mat, 11> painted_;  // frame-sized, closure k / 10
  cv::Mat last_;
};

/// A frame-by-frame script with its truth.
struct Script {
  double fps = 15;
  std::vector<FaceScene::Spec> frames;
  /// Truth of frame i: the eye is closed (P80: at least 0.8 of it covered) and visible.
  bool closed(size_t i) const;
  /// PERCLOS of frames [from, to): closed frames / frames with the face visible and eyes shown.
  double perclos(size_t from, size_t to) const;
  double duration_s() const { return static_cast<double>(frames.size()) / fps; }
  size_t at(double t_s) const { return static_cast<size_t>(t_s * fps + 0.5); }
  /// Appends `seconds` of open eyes, with blinks (closure 1, `blink_frames` long) every
  /// `blink_every_s` starting at `first_blink_s`.
  Script& open(double seconds, double blink_every_s = 0, double first_blink_s = 1.0, int blink_frames = 3);
  /// Appends a closure of `seconds` (closed).
  Script& closure(double seconds);
  /// Appends a slow closure: the lid goes from 0 to 1 over `seconds`.
  Script& slow_close(double seconds);
  /// Appends frames of one spec.
  Script& hold(double seconds, const FaceScene::Spec& s);
};

/// Writes the script as an MJPG AVI (OpenCV's own writer; no codec library needed).
void write_video(FaceScene& scene, const Script& script, const std::string& path, uint64_t seed = 1);

}  // namespace safescad::camera_scenes
