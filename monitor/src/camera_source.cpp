#include "safescad/monitor/camera_source.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>

#include <opencv2/videoio.hpp>

#include "safescad/result.hpp"

namespace safescad::monitor {

namespace {
class VideoFile final : public FrameReader {
 public:
  explicit VideoFile(const std::string& path) : path_(path) {
    if (!std::filesystem::exists(path)) throw StartupError("video " + path + ": no such file");
    if (!cap_.open(path)) throw StartupError("video " + path + ": OpenCV cannot decode it");
    fps_ = cap_.get(cv::CAP_PROP_FPS);
    if (!(fps_ > 0.1 && fps_ <= 1000))
      throw StartupError("video " + path + ": frame rate " + std::to_string(fps_) + " is not in (0.1, 1000] fps");
    have_ = cap_.grab();
    if (!have_) throw StartupError("video " + path + ": no frames");
  }
  // One frame grabbed ahead (demuxed, not decoded): the end is known before it is due.
  std::optional<int64_t> due_ns() const override {
    if (!have_) return std::nullopt;
    return static_cast<int64_t>(std::llround(static_cast<double>(k_) * 1e9 / fps_));
  }
  std::optional<Frame> next() override {
    const auto t = due_ns();
    if (!t) return std::nullopt;
    Frame f{cv::Mat(), *t};
    const bool ok = cap_.retrieve(f.image) && !f.image.empty();
    ++k_;
    have_ = cap_.grab();
    if (!ok) return next();  // an undecodable frame: the next one
    return f;
  }
  bool skip() override {
    if (!have_) return false;
    ++k_;
    have_ = cap_.grab();
    return true;
  }
  double fps() const noexcept override { return fps_; }
  bool ended() const noexcept override { return !have_; }
  std::string describe() const override { return "video " + path_; }

 private:
  std::string path_;
  cv::VideoCapture cap_;
  double fps_ = 0;
  uint64_t k_ = 0;
  bool have_ = false;
};

class Device final : public FrameReader {
 public:
  Device(int index, int width, int height, std::function<int64_t()> now) : index_(index), now_(std::move(now)) {
    if (!cap_.open(index, cv::CAP_V4L2))
      throw StartupError("camera device " + std::to_string(index) + " (/dev/video" + std::to_string(index) +
                         "): cannot open");
    cap_.set(cv::CAP_PROP_FRAME_WIDTH, width);
    cap_.set(cv::CAP_PROP_FRAME_HEIGHT, height);
    fps_ = cap_.get(cv::CAP_PROP_FPS);
    if (!(fps_ > 0.1 && fps_ <= 1000)) fps_ = 30.0;  // drivers that do not say: the common rate
  }
  std::optional<int64_t> due_ns() const override { return std::nullopt; }
  std::optional<Frame> next() override {
    Frame f{cv::Mat(), 0};
    if (!cap_.read(f.image) || f.image.empty()) return std::nullopt;
    f.t_ns = now_ ? now_() : 0;
    return f;
  }
  bool skip() override { return cap_.grab(); }
  double fps() const noexcept override { return fps_; }
  bool ended() const noexcept override { return false; }
  std::string describe() const override { return "device /dev/video" + std::to_string(index_); }

 private:
  int index_;
  std::function<int64_t()> now_;
  cv::VideoCapture cap_;
  double fps_ = 30;
};

constexpr Field kEyeFields[] = {Field::GazeX, Field::GazeY, Field::FixationMs, Field::PupilMm, Field::EyeClosure};
}  // namespace

std::unique_ptr<FrameReader> open_video(const std::string& path) { return std::make_unique<VideoFile>(path); }
std::unique_ptr<FrameReader> open_device(int index, int width, int height, std::function<int64_t()> now_ns) {
  return std::make_unique<Device>(index, width, height, std::move(now_ns));
}

CameraSource::CameraSource(const CameraParams& p, std::unique_ptr<FrameReader> frames,
                           std::unique_ptr<SensorSource> inner, std::shared_ptr<const LandmarkModel> model,
                           std::function<int64_t()> now_ns)
    : p_(p),
      frames_(std::move(frames)),
      inner_(std::move(inner)),
      face_(p.face, std::move(model)),
      eyes_(p.eyes),
      now_(std::move(now_ns)) {
  period_ns_ = static_cast<int64_t>(std::llround(1e9 / frames_->fps()));
  live_ = !frames_->due_ns() && !frames_->ended();
  if (!p.features_out.empty()) features_.emplace(p.features_out);
}

std::optional<int64_t> CameraSource::next_sample_ns() {
  for (;;) {
    if (ended_) {
      if (p_.stop_at_video_end) return std::nullopt;
      return last_t_ns_ + period_ns_;  // no frames: the camera sees nothing until journey end
    }
    const std::optional<int64_t> due = frames_->due_ns();
    if (!due) {
      if (frames_->ended()) {
        ended_ = true;
        spdlog::warn("camera: {} ended at journey {:.3f} s", frames_->describe(),
                     static_cast<double>(last_t_ns_) / 1e9);
        continue;
      }
      return now_ ? now_() : std::max<int64_t>(0, last_t_ns_ + period_ns_);  // a device: ready when a frame is
    }
    // A file frame more than one period behind the journey clock: dropped (the stage could
    // not keep up), not published late.
    if (now_ && now_() - *due > period_ns_) {
      if (frames_->skip()) ++dropped_;
      continue;
    }
    return due;
  }
}

Sample CameraSource::fuse(int64_t t_ns) {
  while (true) {
    const auto n = inner_->next_sample_ns();
    if (!n || *n > t_ns) break;
    held_ = inner_->take_sample();
  }
  Sample s = held_.value_or(Sample{});
  s.t_ns = t_ns;
  for (Field f : kEyeFields) s.invalidate(f);  // the camera replaces the inner source's eye tracker
  return s;
}

Sample CameraSource::take_sample() {
  std::optional<FrameReader::Frame> f;
  int64_t t = 0;
  if (!ended_) f = frames_->next();
  if (f) {
    t = f->t_ns;
    ++frames_in_;
    // A device's frames we never got (a file's are counted where they are skipped).
    if (live_ && last_t_ns_ >= 0 && period_ns_ > 0 && t - last_t_ns_ > period_ns_ * 3 / 2)
      dropped_ +=
          static_cast<uint64_t>(std::llround(static_cast<double>(t - last_t_ns_) / static_cast<double>(period_ns_))) -
          1;
    const FaceResult r = face_.process(f->image, t);
    verdict_ = r.verdict;
    state_ = eyes_.update(r.eye);
  } else {
    if (!ended_ && frames_->ended()) ended_ = true;
    if (!ended_)
      ++read_failures_;
    else
      ++after_end_;
    t = now_ && !ended_ ? now_() : last_t_ns_ + period_ns_;
    EyeFrame none;
    none.t_ns = t;
    verdict_ = FrameVerdict::NoFace;
    state_ = eyes_.update(none);
  }
  ++verdicts_[static_cast<int>(verdict_)];
  t = std::max(t, last_t_ns_ + 1);  // strictly increasing, as the CSV format needs
  last_t_ns_ = t;
  if (state_.usable) last_usable_ns_ = t;

  Sample s = fuse(t);
  if (state_.eyes_known) s.set(Field::EyeClosure, static_cast<float>(state_.closure));
  if (state_.gaze_known) {
    s.set(Field::GazeX, static_cast<float>(std::clamp(state_.gaze_x_deg, -90.0, 90.0)));
    s.set(Field::GazeY, static_cast<float>(std::clamp(state_.gaze_y_deg, -90.0, 90.0)));
  }
  // No usable face for face_lost_s: the driver is not observed, so no driver-state field
  // (a seat's heart rate may be nobody's); the analyser's features age out and it reports
  // UNKNOWN, on which the planner's and execute's fail-safe act.
  if (static_cast<double>(t - last_usable_ns_) / 1e9 > p_.face_lost_s) {
    for (int i = 0; i < 8; ++i) s.invalidate(static_cast<Field>(i));
    ++withheld_;
  }
  if (features_) features_->write(s);
  return s;
}

void CameraSource::start_at(int64_t t_ns) {
  inner_->start_at(t_ns);
  while (!ended_) {
    const auto due = frames_->due_ns();
    if (!due || *due >= t_ns) break;
    if (!frames_->skip()) break;
    ++skipped_;
  }
  last_usable_ns_ = t_ns;
  last_t_ns_ = t_ns - period_ns_;
}

void CameraSource::finish(int64_t t_ns) {
  inner_->finish(t_ns);
  if (features_) features_->flush();
}

nlohmann::json CameraSource::stats() const {
  nlohmann::json v;
  for (int i = 0; i < 4; ++i) v[verdict_name(static_cast<FrameVerdict>(i))] = verdicts_[i];
  nlohmann::json last = {{"blink_rate_per_min", state_.blink_rate_per_min}, {"mean_blink_s", state_.mean_blink_s}};
  last["perclos"] = state_.perclos ? nlohmann::json(*state_.perclos) : nlohmann::json(nullptr);
  last["gaze_dispersion_deg"] =
      state_.gaze_dispersion_deg ? nlohmann::json(*state_.gaze_dispersion_deg) : nlohmann::json(nullptr);
  return {{"input", frames_->describe()},
          {"fps", frames_->fps()},
          {"frames", frames_in_},
          {"dropped_frames", dropped_},
          {"skipped_frames", skipped_},
          {"read_failures", read_failures_},
          {"samples_after_end", after_end_},
          {"verdicts", v},
          {"withheld_samples", withheld_},
          {"full_searches", face_.full_searches()},
          {"tracked_searches", face_.tracked_searches()},
          {"calibration", eyes_.calibration().to_json()},
          {"eyes", eyes_.totals().to_json()},
          {"last", last},
          {"inner_source", std::string(inner_->name())},
          {"inner", inner_->stats()}};
}

}  // namespace safescad::monitor
