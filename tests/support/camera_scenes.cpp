#include "camera_scenes.hpp"

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/photo.hpp>
#include <opencv2/videoio.hpp>

namespace safescad::camera_scenes {

namespace {
constexpr int kBackground = 96;

cv::Point2f pt(const monitor::Point2& p) { return {p.x, p.y}; }

/// Paints one eye's upper lid down over `f` of the eye: the region between the upper lid
/// contour and that contour moved towards the lower lid is inpainted from the skin around
/// it, and the new lid margin gets a lash line.
void paint_eye(cv::Mat& img, const monitor::Landmarks& l, size_t b, double f) {
  if (f <= 0) return;
  const cv::Point2f p0 = pt(l[b]), p1 = pt(l[b + 1]), p2 = pt(l[b + 2]), p3 = pt(l[b + 3]), p4 = pt(l[b + 4]),
                    p5 = pt(l[b + 5]);
  const float h = static_cast<float>(cv::norm(p1 - p5) + cv::norm(p2 - p4)) / 2.0f;
  // The lid covers from above the landmark contour (lashes, the iris' top) down.
  const cv::Point2f up(0, -0.3f * h);
  const cv::Point2f q1 = p1 + static_cast<float>(f) * (p5 - p1);
  const cv::Point2f q2 = p2 + static_cast<float>(f) * (p4 - p2);
  std::vector<cv::Point> poly = {p0 + cv::Point2f(-0.15f * h, 0), p1 + up, p2 + up,
                                 p3 + cv::Point2f(0.15f * h, 0),  q2,      q1};
  cv::Mat mask = cv::Mat::zeros(img.size(), CV_8U);
  cv::fillConvexPoly(mask, poly, cv::Scalar(255), cv::LINE_AA);
  cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  const cv::Rect roi = cv::boundingRect(mask) + cv::Size(0, 0);
  const cv::Rect big = cv::Rect(roi.x - roi.width, roi.y - roi.height, roi.width * 3, roi.height * 3) &
                       cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat patch;
  cv::inpaint(img(big), mask(big), patch, 7, cv::INPAINT_TELEA);
  patch.copyTo(img(big));
  // Lash line along the new lid margin.
  const std::vector<cv::Point> margin = {p0, q1, q2, p3};
  cv::polylines(img, margin, false, cv::Scalar(40, 35, 35), std::max(1, static_cast<int>(h / 5)), cv::LINE_AA);
}
}  // namespace

std::string photo_path(const std::string& name) {
  const std::filesystem::path p = std::filesystem::path(SAFESCAD_TESTDATA_DIR) / "faces" / name;
  if (!std::filesystem::exists(p))
    throw std::runtime_error("test photo " + p.string() +
                             " missing: scripts/setup.sh extracts it (apt-get download + dpkg-deb -x)");
  return p.string();
}

FaceScene::FaceScene(const std::string& photo, const monitor::LandmarkModel& model, cv::Size frame) : size_(frame) {
  const cv::Mat img = cv::imread(photo, cv::IMREAD_COLOR);
  if (img.empty()) throw std::runtime_error("cannot read photo " + photo);
  // Crop around the face (2.4 face heights) so the face fills ~40 % of the frame height.
  cv::CascadeClassifier cascade(monitor::FaceSettings{}.cascade);
  auto find = [&](const cv::Mat& bgr) {
    cv::Mat g;
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
    std::vector<cv::Rect> faces;
    cascade.detectMultiScale(g, faces, 1.1, 3, 0, cv::Size(g.rows / 8, g.rows / 8));
    if (faces.empty()) throw std::runtime_error("no face found in " + photo);
    return *std::max_element(faces.begin(), faces.end(), [](auto& a, auto& b) { return a.area() < b.area(); });
  };
  const cv::Rect f0 = find(img);
  const int side = std::min({static_cast<int>(f0.height * 2.4), img.rows, img.cols});
  const cv::Point c0(f0.x + f0.width / 2, f0.y + f0.height / 2);
  const cv::Rect crop = cv::Rect(std::clamp(c0.x - side / 2, 0, img.cols - side),
                                 std::clamp(c0.y - side / 2, 0, img.rows - side), side, side);
  const double k = static_cast<double>(frame.height) / side;
  cv::Mat scaled;
  cv::resize(img(crop), scaled, cv::Size(), k, k, cv::INTER_AREA);
  cv::Mat canvas(frame, CV_8UC3, cv::Scalar::all(kBackground));
  const int x0 = (frame.width - scaled.cols) / 2;
  const cv::Rect dst = cv::Rect(x0, 0, scaled.cols, scaled.rows) & cv::Rect(0, 0, frame.width, frame.height);
  scaled(cv::Rect(dst.x - x0, 0, dst.width, dst.height)).copyTo(canvas(dst));
  box_ = find(canvas);
  cv::Mat grey;
  cv::cvtColor(canvas, grey, cv::COLOR_BGR2GRAY);
  lm_ = monitor::fit_landmarks(model, grey, box_);
  for (size_t i = 0; i < painted_.size(); ++i) {
    painted_[i] = canvas.clone();
    const double f = static_cast<double>(i) / 10.0;
    paint_eye(painted_[i], lm_, 36, f);
    paint_eye(painted_[i], lm_, 42, f);
  }
}

cv::Mat FaceScene::render(const Spec& s, cv::RNG& rng, double noise_sd) {
  if (s.freeze && !last_.empty()) return last_.clone();
  const int idx = std::clamp(static_cast<int>(std::lround(s.closure * 10)), 0, 10);
  const cv::Mat& src = painted_[static_cast<size_t>(idx)];
  cv::Mat out;
  if (s.yaw_deg == 0 && s.roll_deg == 0 && s.shift_x == 0) {
    out = src.clone();
  } else {
    const cv::Point2f c(static_cast<float>(box_.x + box_.width / 2.0), static_cast<float>(box_.y + box_.height / 2.0));
    // Yaw: the head as a sphere around the face centre, turned about the vertical axis;
    // points nearer the camera (the nose) move more than the cheeks, as on a real head.
    cv::Mat turned;  // never src itself: remap into it would repaint the cached frame
    if (s.yaw_deg == 0) {
      turned = src;
    } else {
      const double a = s.yaw_deg * CV_PI / 180.0, R = 0.8 * box_.width;
      cv::Mat mx(size_, CV_32F), my(size_, CV_32F);
      for (int v = 0; v < size_.height; ++v)
        for (int u = 0; u < size_.width; ++u) {
          const double y = v - c.y, r2 = R * R - y * y, xo = u - c.x;
          double xs = xo;
          if (r2 > 0 && xo * xo < r2) {
            const double r = std::sqrt(r2), zo = std::sqrt(r2 - xo * xo);
            const double w = std::clamp(2.0 * (1.0 - std::fabs(xo) / r), 0.0, 1.0);  // fade out at the rim
            xs = w * (xo * std::cos(a) - zo * std::sin(a)) + (1 - w) * xo;
          }
          mx.at<float>(v, u) = static_cast<float>(xs + c.x);
          my.at<float>(v, u) = static_cast<float>(v);
        }
      cv::remap(src, turned, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(kBackground));
    }
    cv::Mat Rr = cv::Mat::eye(3, 3, CV_64F);
    cv::getRotationMatrix2D(c, s.roll_deg, 1.0).copyTo(Rr(cv::Rect(0, 0, 3, 2)));
    cv::Mat T = cv::Mat::eye(3, 3, CV_64F);
    T.at<double>(0, 2) = s.shift_x * size_.width;
    const cv::Mat M = T * Rr;
    cv::warpPerspective(turned, out, M, size_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(kBackground));
  }
  if (s.gain != 1) out.convertTo(out, -1, s.gain, 0);
  if (noise_sd > 0) {
    cv::Mat n(out.size(), CV_16SC3);
    rng.fill(n, cv::RNG::NORMAL, 0, noise_sd);
    cv::Mat o16;
    out.convertTo(o16, CV_16SC3);
    o16 += n;
    o16.convertTo(out, CV_8UC3);
  }
  last_ = out.clone();
  return out;
}

namespace {
bool visible(const FaceScene::Spec& s) { return std::fabs(s.shift_x) < 0.3 && s.gain >= 0.5 && !s.freeze; }
}  // namespace

bool Script::closed(size_t i) const { return visible(frames[i]) && frames[i].closure >= 0.8 - 1e-9; }

double Script::perclos(size_t from, size_t to) const {
  size_t n = 0, c = 0;
  for (size_t i = from; i < to && i < frames.size(); ++i) {
    if (!visible(frames[i])) continue;
    ++n;
    c += closed(i);
  }
  return n ? static_cast<double>(c) / static_cast<double>(n) : 0.0;
}

Script& Script::open(double seconds, double every, double first, int blink_frames) {
  const size_t start = frames.size(), n = static_cast<size_t>(std::lround(seconds * fps));
  frames.resize(start + n);
  if (every > 0) {
    for (double t = first; t * fps + blink_frames + 1 < static_cast<double>(n); t += every) {
      const size_t b = start + static_cast<size_t>(std::lround(t * fps));
      for (int k = 0; k < blink_frames; ++k) frames[b + static_cast<size_t>(k)].closure = 1.0;
    }
  }
  return *this;
}

Script& Script::closure(double seconds) {
  FaceScene::Spec shut;
  shut.closure = 1.0;
  frames.insert(frames.end(), static_cast<size_t>(std::lround(seconds * fps)), shut);
  return *this;
}

Script& Script::slow_close(double seconds) {
  const size_t n = static_cast<size_t>(std::lround(seconds * fps));
  for (size_t i = 0; i < n; ++i) {
    FaceScene::Spec s;
    s.closure = static_cast<double>(i + 1) / static_cast<double>(n);
    frames.push_back(s);
  }
  return *this;
}

Script& Script::hold(double seconds, const FaceScene::Spec& s) {
  frames.insert(frames.end(), static_cast<size_t>(std::lround(seconds * fps)), s);
  return *this;
}

void write_video(FaceScene& scene, const Script& script, const std::string& path, uint64_t seed) {
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), script.fps, scene.frame_size(), true);
  if (!w.isOpened()) throw std::runtime_error("cannot write video " + path);
  cv::RNG rng(seed);
  for (const auto& s : script.frames) w.write(scene.render(s, rng));
}

}  // namespace safescad::camera_scenes
