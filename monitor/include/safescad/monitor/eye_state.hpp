// The camera source's driver-state logic on plain numbers (no OpenCV, no dlib): the eye
// aspect ratio of the 68-point landmarks, the driver's own open-eye baseline, eye closed,
// PERCLOS, blinks, microsleeps, and the head-pose gaze proxy with its dispersion. The face
// pipeline (face.hpp) turns a frame into an EyeFrame; everything after that is here, so it
// is tested on exact numbers. The rules are documented in docs/monitor.md ("Camera source").
#pragma once
#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace safescad::monitor {

struct Point2 {
  float x = 0, y = 0;
};
/// dlib's 68-point layout (iBUG 300-W): 36..41 the image-left eye, 42..47 the image-right.
using Landmarks = std::array<Point2, 68>;

enum class EyeSide { ImageLeft = 0, ImageRight = 1 };
/// (|p2 - p6| + |p3 - p5|) / (2 |p1 - p4|) over the eye's six contour points; 0 if the
/// corners coincide.
double eye_aspect_ratio(const Landmarks& l, EyeSide e) noexcept;

/// Head pose in degrees, camera frame: yaw about the vertical axis, pitch about the
/// horizontal one (a frontal face is 0, 0, 0), roll in the image plane.
struct HeadPose {
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
};

/// What the face pipeline saw in one frame.
struct EyeFrame {
  int64_t t_ns = 0;
  bool face = false;       // a face was found and landmarked
  double ear[2] = {0, 0};  // per EyeSide
  HeadPose pose;
  double quality = 0;  // 0..1: lighting and landmark plausibility of this face
};

struct FaceSettings {
  std::string cascade = "/usr/share/opencv4/haarcascades/haarcascade_frontalface_alt2.xml";
  std::string landmarks = "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";
  double dark_level = 30.0;       // mean grey (0..255) of the frame below this: dark, no search
  double min_face_contrast = 12;  // grey standard deviation of the face box below this: quality 0
  double min_face_frac = 0.12;    // smallest face searched, as a fraction of the frame height
  double track_margin = 0.4;      // tracked search region: last box grown by this fraction per side
  int full_search_width = 320;    // a whole-frame search runs on the frame scaled to this width
  int frozen_frames = 3;          // this many identical frames in a row: frozen (the last ones carry nothing)
};

struct EyeSettings {
  double calibration_s = 10.0;      // usable-face time the open-eye baseline is taken over
  double closed_ratio = 0.65;       // eye closed: EAR below this fraction of the baseline
  double open_ratio = 0.75;         // a closed eye reopens above this fraction (hysteresis against flicker)
  double min_quality = 0.5;         // frames below: eye state unknown
  double min_contrast = 0.45;       // calibration: EAR dip (1 - min / baseline) that proves the ratio sees lids
  int min_calibration_blinks = 2;   // deep closures the calibration must have seen (one can be a landmark glitch)
  double microsleep_s = 0.5;        // a closure at least this long is a microsleep, not a blink
  double perclos_window_s = 60.0;   // rolling window of PERCLOS, blink rate and blink duration
  double min_window_support = 0.5;  // PERCLOS needs known eye state for this fraction of its window
  double gaze_window_s = 3.0;       // rolling window of the gaze dispersion
  double max_gaze_deg = 60.0;       // head pose beyond this from the forward pose: not a usable face
};

/// The camera source as configured ([camera] in monitor.toml, --device / --video).
struct CameraParams {
  std::string video;              // a file OpenCV's FFMPEG backend decodes; or
  int device = -1;                // a V4L2 device index (/dev/videoN)
  int width = 640, height = 480;  // requested from a device
  FaceSettings face;
  EyeSettings eyes;
  double face_lost_s = 2.0;        // without a usable face this long: no driver-state fields at all
  bool stop_at_video_end = false;  // the journey ends with the video (else: no face until journey end)
  std::string features_out;        // write every derived sample here, in the CSV replay format
};

/// One frame's output.
struct EyeState {
  bool usable = false;  // a face fit to measure (found, lit, landmarks plausible, facing the camera)
  bool calibrated = false;
  bool eyes_known = false;  // eye state measured with confidence this frame
  bool closed = false;      // meaningful only if eyes_known
  double closure = 0;       // 0 open .. 1; > 0.8 exactly when closed (the analyser's PERCLOS threshold)
  double ear = 0;           // mean of both eyes
  double confidence = 0;    // 0..1
  bool gaze_known = false;
  double gaze_x_deg = 0, gaze_y_deg = 0;      // head yaw / pitch relative to the driver's forward pose
  std::optional<double> perclos;              // over perclos_window_s, when supported
  std::optional<double> gaze_dispersion_deg;  // RMS angular distance from the window's mean pose
  double blink_rate_per_min = 0;              // blinks in the window per minute of known eye state
  double mean_blink_s = 0;                    // mean duration of the window's blinks (0: none)
  bool microsleep = false;                    // this frame is inside a closure of microsleep_s or longer
};

/// Calibration outcome, for logs and the stats file.
struct EyeCalibration {
  bool done = false;
  bool informative = false;  // the EAR showed closures deep enough: eye state can be trusted
  double baseline_ear = 0;   // median EAR of the calibration frames (open eyes dominate)
  double min_ear = 0;
  int closures = 0;
  double forward_yaw_deg = 0, forward_pitch_deg = 0;
  nlohmann::json to_json() const;
};

/// Counters over the whole run.
struct EyeTotals {
  uint64_t frames = 0, face_frames = 0, known_frames = 0, closed_frames = 0;
  uint64_t blinks = 0, microsleeps = 0;
  double blink_time_s = 0;  // summed blink durations
  nlohmann::json to_json() const;
};

/// Feeds frames in time order; calibrates on the first calibration_s of usable face, then
/// classifies. A closure is a run of closed frames between known-open frames: shorter than
/// microsleep_s a blink, otherwise a microsleep (counted the moment it reaches microsleep_s).
/// A run broken by frames without a known eye state is dropped (neither), never guessed.
class EyeStateTracker {
 public:
  explicit EyeStateTracker(const EyeSettings& s);
  EyeState update(const EyeFrame& f);
  const EyeCalibration& calibration() const noexcept { return cal_; }
  const EyeTotals& totals() const noexcept { return totals_; }
  const EyeSettings& settings() const noexcept { return s_; }

 private:
  struct Mark {
    int64_t t_ns;
    int8_t state;  // -1 unknown, 0 open, 1 closed
  };
  struct Blink {
    int64_t end_ns;
    double duration_s;
  };
  struct Pose {
    int64_t t_ns;
    double x, y;
  };
  void calibrate(const EyeFrame& f);
  void finish_calibration();
  void end_closure(int64_t t_ns, bool open_after);
  double closure_of(double ear) const noexcept;

  EyeSettings s_;
  EyeCalibration cal_;
  EyeTotals totals_;
  std::vector<double> cal_ear_, cal_yaw_, cal_pitch_;
  double cal_usable_s_ = 0;
  std::deque<Mark> marks_;  // eye state per frame over perclos_window_s
  int64_t known_in_window_ = 0, closed_in_window_ = 0;
  std::deque<Blink> blinks_;
  std::deque<Pose> poses_;
  std::optional<int64_t> closure_start_ns_;  // a closure in progress
  bool open_before_ = false;                 // the closure in progress began after an open frame
  bool microsleep_counted_ = false;
  int64_t last_t_ns_ = 0;
  int64_t frame_ns_ = 0;  // the last frame interval, which each frame's state is held for
};

}  // namespace safescad::monitor
