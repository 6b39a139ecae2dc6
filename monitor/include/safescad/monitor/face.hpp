// The camera source's per-frame vision: Haar face detection (opencv-data's cascade) searched
// near the last face box and over the whole frame after a miss, dlib's 68-point landmarks
// in the box, head pose by solvePnP on six landmarks against a generic 3-D face, and frame
// checks (dark, frozen). One frame in, one EyeFrame out; no state beyond tracking.
#pragma once
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "safescad/monitor/eye_state.hpp"

namespace safescad::monitor {

enum class FrameVerdict { Face = 0, NoFace, Dark, Frozen };
const char* verdict_name(FrameVerdict v) noexcept;

struct FaceResult {
  FrameVerdict verdict = FrameVerdict::NoFace;
  EyeFrame eye;           // eye.face is true only for FrameVerdict::Face
  cv::Rect box;           // the detected face (Face only)
  Landmarks landmarks{};  // (Face only)
  bool tracked = false;   // found by the search near the last box
};

/// The dlib landmark model, loaded once (99.7 MB from libdlib-data) and shared read-only:
/// several pipelines (tests, bench) need not each hold a copy.
class LandmarkModel;
std::shared_ptr<const LandmarkModel> load_landmark_model(const std::string& path);  // StartupError if unreadable

class FacePipeline {
 public:
  /// Loads the cascade and the landmark model; StartupError naming the file if either fails.
  explicit FacePipeline(const FaceSettings& s);
  FacePipeline(const FaceSettings& s, std::shared_ptr<const LandmarkModel> model);
  ~FacePipeline();
  FacePipeline(const FacePipeline&) = delete;
  FacePipeline& operator=(const FacePipeline&) = delete;

  /// One frame (8-bit BGR or grey, any size) at journey time t_ns.
  FaceResult process(const cv::Mat& frame, int64_t t_ns);
  /// Forget the last box and the last frame (the next frame is searched in full).
  void reset();
  uint64_t full_searches() const noexcept { return full_searches_; }
  uint64_t tracked_searches() const noexcept { return tracked_searches_; }

 private:
  std::optional<cv::Rect> detect(const cv::Mat& grey, bool& tracked);
  FaceSettings s_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::optional<cv::Rect> last_box_;
  cv::Mat last_grey_;
  int identical_ = 0;
  uint64_t full_searches_ = 0, tracked_searches_ = 0;
};

/// Landmarks of the face in `box` of a grey image (for scene generators and tests).
Landmarks fit_landmarks(const LandmarkModel& m, const cv::Mat& grey, const cv::Rect& box);
/// Head pose from landmarks in an image of this size (focal length = image width).
std::optional<HeadPose> head_pose(const Landmarks& l, cv::Size image);

}  // namespace safescad::monitor
