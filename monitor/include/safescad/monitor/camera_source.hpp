// The camera sensor source: frames from a V4L2 device or a video file, at the camera's own
// frame rate, through the face pipeline and the eye-state rules into the SensorSample eye
// and gaze fields; every other field (cardiac, skin conductance, vehicle, ground truth,
// the journey account) comes from an inner source (the simulator or a CSV replay) fused by
// journey time: each frame takes the inner source's latest sample at or before the frame.
#pragma once
#include <functional>
#include <memory>
#include <optional>

#include <opencv2/core.hpp>

#include "safescad/monitor/csv.hpp"
#include "safescad/monitor/eye_state.hpp"
#include "safescad/monitor/face.hpp"
#include "safescad/monitor/source.hpp"

namespace safescad::monitor {

/// Where frames come from. next() returns the frame and its journey time, or nullopt at the
/// end (a file) or on a failed read (a device; failed() then tells which).
class FrameReader {
 public:
  virtual ~FrameReader() = default;
  struct Frame {
    cv::Mat image;
    int64_t t_ns;
  };
  /// Journey time of the next frame if known in advance (a file), else nullopt (a device:
  /// the frame's time is when it arrives).
  virtual std::optional<int64_t> due_ns() const = 0;
  virtual std::optional<Frame> next() = 0;
  /// Skips the next frame without decoding it (a file falling behind the journey clock).
  virtual bool skip() = 0;
  virtual double fps() const noexcept = 0;
  virtual bool ended() const noexcept = 0;
  virtual std::string describe() const = 0;
};

/// A video file: frame k at journey time k / fps (its own frame rate).
std::unique_ptr<FrameReader> open_video(const std::string& path);  // StartupError naming the file
/// A V4L2 device: frames stamped with now_ns() when they arrive.
std::unique_ptr<FrameReader> open_device(int index, int width, int height, std::function<int64_t()> now_ns);

class CameraSource final : public SensorSource {
 public:
  /// `now_ns` is the journey clock (frames that fall behind it are dropped, not queued);
  /// empty: never drop (offline conversion, tests).
  CameraSource(const CameraParams& p, std::unique_ptr<FrameReader> frames, std::unique_ptr<SensorSource> inner,
               std::shared_ptr<const LandmarkModel> model, std::function<int64_t()> now_ns = {});
  std::string_view name() const noexcept override { return "camera"; }
  std::optional<int64_t> next_sample_ns() override;
  Sample take_sample() override;
  void on_command(int64_t t_ns, const Command& c) override { inner_->on_command(t_ns, c); }
  void finish(int64_t t_ns) override;
  void start_at(int64_t t_ns) override;
  const JourneyAccount& journey() const noexcept override { return inner_->journey(); }
  nlohmann::json stats() const override;

  /// The last frame's eye state and verdict (tests, logs).
  const EyeState& last_state() const noexcept { return state_; }
  FrameVerdict last_verdict() const noexcept { return verdict_; }
  const EyeStateTracker& tracker() const noexcept { return eyes_; }
  uint64_t dropped_frames() const noexcept { return dropped_; }

 private:
  Sample fuse(int64_t t_ns);
  CameraParams p_;
  std::unique_ptr<FrameReader> frames_;
  std::unique_ptr<SensorSource> inner_;
  FacePipeline face_;
  EyeStateTracker eyes_;
  std::function<int64_t()> now_;
  std::optional<CsvWriter> features_;
  std::optional<Sample> held_;  // the inner source's latest sample
  EyeState state_;
  FrameVerdict verdict_ = FrameVerdict::NoFace;
  int64_t last_usable_ns_ = 0;  // journey time of the last frame with a usable face
  int64_t last_t_ns_ = -1;
  int64_t period_ns_ = 0;
  bool ended_ = false;
  bool live_ = false;  // a device: frame times are arrival times
  uint64_t frames_in_ = 0, dropped_ = 0, skipped_ = 0, withheld_ = 0, read_failures_ = 0, after_end_ = 0;
  uint64_t verdicts_[4] = {0, 0, 0, 0};
};

}  // namespace safescad::monitor
