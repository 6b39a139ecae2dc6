#include "safescad/monitor/face.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <dlib/image_processing/shape_predictor.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>

#include "safescad/result.hpp"

namespace safescad::monitor {

class LandmarkModel {
 public:
  dlib::shape_predictor sp;
};

std::shared_ptr<const LandmarkModel> load_landmark_model(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw StartupError("landmark model " + path + ": cannot open (libdlib-data ships it)");
  auto m = std::make_shared<LandmarkModel>();
  try {
    dlib::deserialize(m->sp, in);
  } catch (const std::exception& e) {
    throw StartupError("landmark model " + path + ": not a dlib shape predictor (" + e.what() + ")");
  }
  if (m->sp.num_parts() != 68)
    throw StartupError("landmark model " + path + ": " + std::to_string(m->sp.num_parts()) +
                       " landmarks, the camera source needs the 68-point layout");
  return m;
}

const char* verdict_name(FrameVerdict v) noexcept {
  switch (v) {
    case FrameVerdict::Face:
      return "face";
    case FrameVerdict::NoFace:
      return "no_face";
    case FrameVerdict::Dark:
      return "dark";
    case FrameVerdict::Frozen:
      return "frozen";
  }
  return "?";
}

struct FacePipeline::Impl {
  cv::CascadeClassifier cascade;
  std::shared_ptr<const LandmarkModel> model;
};

FacePipeline::FacePipeline(const FaceSettings& s) : FacePipeline(s, load_landmark_model(s.landmarks)) {}

FacePipeline::FacePipeline(const FaceSettings& s, std::shared_ptr<const LandmarkModel> model)
    : s_(s), impl_(std::make_unique<Impl>()) {
  if (!std::filesystem::exists(s.cascade))
    throw StartupError("face cascade " + s.cascade + ": no such file (opencv-data ships the Haar cascades)");
  if (!impl_->cascade.load(s.cascade))
    throw StartupError("face cascade " + s.cascade + ": not a cascade OpenCV can load");
  if (!model) throw StartupError("face pipeline: no landmark model");
  impl_->model = std::move(model);
}

FacePipeline::~FacePipeline() = default;

void FacePipeline::reset() {
  last_box_.reset();
  last_grey_.release();
  identical_ = 0;
}

namespace {
cv::Rect largest(const std::vector<cv::Rect>& v) {
  return *std::max_element(v.begin(), v.end(),
                           [](const cv::Rect& a, const cv::Rect& b) { return a.area() < b.area(); });
}
}  // namespace

std::optional<cv::Rect> FacePipeline::detect(const cv::Mat& grey, bool& tracked) {
  tracked = false;
  std::vector<cv::Rect> found;
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  if (last_box_) {
    // Near the last box, at the last size: a few scales over a small region (~2 ms).
    ++tracked_searches_;
    const cv::Rect b = *last_box_;
    const int mx = static_cast<int>(b.width * s_.track_margin), my = static_cast<int>(b.height * s_.track_margin);
    const cv::Rect roi = cv::Rect(b.x - mx, b.y - my, b.width + 2 * mx, b.height + 2 * my) & frame;
    const cv::Size min_size(static_cast<int>(b.width * 0.7), static_cast<int>(b.height * 0.7));
    const cv::Size max_size(static_cast<int>(b.width * 1.4), static_cast<int>(b.height * 1.4));
    impl_->cascade.detectMultiScale(grey(roi), found, 1.08, 3, 0, min_size, max_size);
    if (!found.empty()) {
      tracked = true;
      cv::Rect f = largest(found);
      f.x += roi.x;
      f.y += roi.y;
      return f;
    }
  }
  // The whole frame, scaled down (the cascade's cost grows with the pixel count).
  ++full_searches_;
  const double k = grey.cols > s_.full_search_width ? static_cast<double>(s_.full_search_width) / grey.cols : 1.0;
  cv::Mat small;
  if (k < 1.0)
    cv::resize(grey, small, cv::Size(), k, k, cv::INTER_AREA);
  else
    small = grey;
  const int min_px = std::max(24, static_cast<int>(s_.min_face_frac * small.rows));
  impl_->cascade.detectMultiScale(small, found, 1.1, 3, 0, cv::Size(min_px, min_px));
  if (found.empty()) return std::nullopt;
  const cv::Rect f = largest(found);
  const cv::Rect back(static_cast<int>(f.x / k), static_cast<int>(f.y / k), static_cast<int>(f.width / k),
                      static_cast<int>(f.height / k));
  return back & frame;
}

Landmarks fit_landmarks(const LandmarkModel& m, const cv::Mat& grey, const cv::Rect& box) {
  // The 68-point model was trained on dlib's HOG boxes, which sit lower and tighter than
  // the Haar cascade's: shift and shrink the box to match.
  const cv::Rect r(box.x + box.width / 14, box.y + box.height / 7, box.width * 6 / 7, box.height * 6 / 7);
  dlib::cv_image<unsigned char> img(grey);
  const dlib::full_object_detection d = m.sp(img, dlib::rectangle(r.x, r.y, r.x + r.width - 1, r.y + r.height - 1));
  Landmarks l{};
  for (unsigned i = 0; i < 68 && i < d.num_parts(); ++i)
    l[i] = Point2{static_cast<float>(d.part(i).x()), static_cast<float>(d.part(i).y())};
  return l;
}

std::optional<HeadPose> head_pose(const Landmarks& l, cv::Size image) {
  // A generic face (mm), in camera axes (x right, y down, z away from the camera), so a
  // frontal face has the identity rotation: the usual y-up model gives pitch near 180 deg.
  static const std::vector<cv::Point3d> model = {
      {0.0, 0.0, 0.0},          // 30 nose tip
      {0.0, 330.0, 65.0},       // 8 chin
      {-225.0, -170.0, 135.0},  // 36 image-left eye, outer corner
      {225.0, -170.0, 135.0},   // 45 image-right eye, outer corner
      {-150.0, 150.0, 125.0},   // 48 mouth, image-left corner
      {150.0, 150.0, 125.0},    // 54 mouth, image-right corner
  };
  const int idx[6] = {30, 8, 36, 45, 48, 54};
  std::vector<cv::Point2d> pts;
  for (int i : idx) pts.emplace_back(l[static_cast<size_t>(i)].x, l[static_cast<size_t>(i)].y);
  const double f = image.width;
  const cv::Matx33d K(f, 0, image.width / 2.0, 0, f, image.height / 2.0, 0, 0, 1);
  cv::Vec3d rvec, tvec;
  if (!cv::solvePnP(model, pts, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_ITERATIVE)) return std::nullopt;
  if (!(tvec[2] > 0)) return std::nullopt;  // behind the camera: a degenerate fit
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  cv::Matx33d Rq, Qq;
  const cv::Vec3d e = cv::RQDecomp3x3(R, Rq, Qq);
  HeadPose p;
  p.pitch_deg = e[0];
  p.yaw_deg = e[1];
  p.roll_deg = e[2];
  if (!std::isfinite(p.yaw_deg) || !std::isfinite(p.pitch_deg) || !std::isfinite(p.roll_deg)) return std::nullopt;
  return p;
}

FaceResult FacePipeline::process(const cv::Mat& frame, int64_t t_ns) {
  FaceResult r;
  r.eye.t_ns = t_ns;
  cv::Mat grey;
  if (frame.channels() == 3)
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
  else if (frame.channels() == 4)
    cv::cvtColor(frame, grey, cv::COLOR_BGRA2GRAY);
  else
    grey = frame;
  if (grey.empty() || grey.depth() != CV_8U) {
    r.verdict = FrameVerdict::NoFace;
    return r;
  }
  // Frozen: a real sensor's noise makes consecutive frames differ; identical frames in a
  // row are a stuck capture (or a still picture), whose later frames carry nothing new.
  if (!last_grey_.empty() && last_grey_.size() == grey.size() && cv::norm(last_grey_, grey, cv::NORM_INF) == 0)
    ++identical_;
  else
    identical_ = 0;
  grey.copyTo(last_grey_);
  if (identical_ + 1 >= s_.frozen_frames) {
    r.verdict = FrameVerdict::Frozen;
    return r;
  }
  if (cv::mean(grey)[0] < s_.dark_level) {
    r.verdict = FrameVerdict::Dark;
    last_box_.reset();
    return r;
  }
  bool tracked = false;
  const std::optional<cv::Rect> box = detect(grey, tracked);
  if (!box || box->area() == 0) {
    r.verdict = FrameVerdict::NoFace;
    last_box_.reset();
    return r;
  }
  last_box_ = box;
  r.verdict = FrameVerdict::Face;
  r.box = *box;
  r.tracked = tracked;
  r.landmarks = fit_landmarks(*impl_->model, grey, *box);
  r.eye.face = true;
  r.eye.ear[0] = eye_aspect_ratio(r.landmarks, EyeSide::ImageLeft);
  r.eye.ear[1] = eye_aspect_ratio(r.landmarks, EyeSide::ImageRight);
  // Quality: enough contrast in the face to see lids, eye corners a plausible distance
  // apart for the box, both ratios in the range an eye can have.
  cv::Scalar mean, sd;
  cv::meanStdDev(grey(*box), mean, sd);
  const auto& L = r.landmarks;
  const double eye_span = std::hypot(L[45].x - L[36].x, L[45].y - L[36].y) / box->width;
  bool ok = sd[0] >= s_.min_face_contrast && eye_span > 0.25 && eye_span < 0.8;
  for (double e : r.eye.ear) ok = ok && e > 0.02 && e < 0.7;
  const auto pose = head_pose(r.landmarks, grey.size());
  if (pose) r.eye.pose = *pose;
  r.eye.quality = ok && pose ? 1.0 : 0.0;
  return r;
}

}  // namespace safescad::monitor
