#include "safescad/monitor/eye_state.hpp"

#include <algorithm>
#include <cmath>

namespace safescad::monitor {

namespace {
double dist(const Point2& a, const Point2& b) noexcept { return std::hypot(a.x - b.x, a.y - b.y); }

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  return v[m];
}
double s_of(int64_t ns) noexcept { return static_cast<double>(ns) / 1e9; }
int64_t ns_of(double s) noexcept { return static_cast<int64_t>(std::llround(s * 1e9)); }
}  // namespace

double eye_aspect_ratio(const Landmarks& l, EyeSide e) noexcept {
  const size_t b = e == EyeSide::ImageLeft ? 36 : 42;
  const double w = dist(l[b], l[b + 3]);
  if (!(w > 0)) return 0.0;
  return (dist(l[b + 1], l[b + 5]) + dist(l[b + 2], l[b + 4])) / (2.0 * w);
}

nlohmann::json EyeCalibration::to_json() const {
  return {{"done", done},
          {"informative", informative},
          {"baseline_ear", baseline_ear},
          {"min_ear", min_ear},
          {"closures", closures},
          {"forward_yaw_deg", forward_yaw_deg},
          {"forward_pitch_deg", forward_pitch_deg}};
}

nlohmann::json EyeTotals::to_json() const {
  return {{"frames", frames},
          {"face_frames", face_frames},
          {"eye_known_frames", known_frames},
          {"eye_closed_frames", closed_frames},
          {"perclos_all", known_frames ? static_cast<double>(closed_frames) / static_cast<double>(known_frames) : 0.0},
          {"blinks", blinks},
          {"microsleeps", microsleeps},
          {"mean_blink_s", blinks ? blink_time_s / static_cast<double>(blinks) : 0.0}};
}

EyeStateTracker::EyeStateTracker(const EyeSettings& s) : s_(s) {}

double EyeStateTracker::closure_of(double ear) const noexcept {
  // Piecewise linear in the EAR, anchored on the driver's own baseline: 0 at the open
  // baseline, 0.8 at the closed threshold, 1 at an EAR of 0. So "closure > 0.8" (the
  // analyser's PERCLOS rule) holds exactly for the frames classified closed here.
  const double base = cal_.baseline_ear, thr = s_.closed_ratio * base;
  if (ear >= base) return 0.0;
  if (ear >= thr) return 0.8 * (base - ear) / (base - thr);
  const double c = 0.8 + 0.2 * std::clamp((thr - ear) / thr, 0.0, 1.0);
  // In float (the wire type) the value must still compare above 0.8f.
  return std::max(c, static_cast<double>(std::nextafter(0.8f, 1.0f)));
}

void EyeStateTracker::calibrate(const EyeFrame& f) {
  cal_ear_.push_back((f.ear[0] + f.ear[1]) / 2.0);
  cal_yaw_.push_back(f.pose.yaw_deg);
  cal_pitch_.push_back(f.pose.pitch_deg);
  // Usable time: each usable frame counts for its interval, capped so a long gap (face
  // away) is not counted as time spent looking.
  cal_usable_s_ += std::min(s_of(frame_ns_), 0.2);
  if (cal_usable_s_ + 1e-3 >= s_.calibration_s) finish_calibration();  // 1 ms: frame times are whole ns
}

void EyeStateTracker::finish_calibration() {
  const bool first = !cal_.done;
  cal_.baseline_ear = median(cal_ear_);
  const double thr = s_.closed_ratio * cal_.baseline_ear;
  // Closures: runs below the closed threshold; deep ones reach below (1 - min_contrast).
  const double deep = (1.0 - s_.min_contrast) * cal_.baseline_ear;
  int closures = 0;
  bool in = false;
  double run_min = 1e9;
  for (size_t i = 0; i <= cal_ear_.size(); ++i) {
    const bool below = i < cal_ear_.size() && cal_ear_[i] < thr;
    if (below) run_min = std::min(run_min, cal_ear_[i]);
    if (in && !below) {
      closures += run_min < deep;
      run_min = 1e9;
    }
    in = below;
  }
  cal_.closures = closures;
  cal_.min_ear = cal_ear_.empty() ? 0.0 : *std::min_element(cal_ear_.begin(), cal_ear_.end());
  const double contrast = cal_.baseline_ear > 0 ? 1.0 - cal_.min_ear / cal_.baseline_ear : 0.0;
  // The ratio must have shown that it sees the lids: min_calibration_blinks closures that
  // each dip deep enough. Glasses that flatten it (frames, reflections) fail here, and the
  // eye state then stays unknown instead of reading "open" forever; calibration retries.
  cal_.informative = cal_.baseline_ear > 0.05 && closures >= s_.min_calibration_blinks && contrast >= s_.min_contrast;
  if (first) {
    cal_.forward_yaw_deg = median(cal_yaw_);
    cal_.forward_pitch_deg = median(cal_pitch_);
  }
  cal_.done = true;
  cal_ear_.clear();
  cal_yaw_.clear();
  cal_pitch_.clear();
  cal_usable_s_ = 0;
}

void EyeStateTracker::end_closure(int64_t t_ns, bool open_after) {
  if (closure_start_ns_ && open_after && open_before_ && !microsleep_counted_) {
    const double d = s_of(t_ns - *closure_start_ns_);
    ++totals_.blinks;
    totals_.blink_time_s += d;
    blinks_.push_back(Blink{t_ns, d});
  }
  closure_start_ns_.reset();
  microsleep_counted_ = false;
}

EyeState EyeStateTracker::update(const EyeFrame& f) {
  EyeState out;
  ++totals_.frames;
  frame_ns_ = totals_.frames > 1 ? std::max<int64_t>(0, f.t_ns - last_t_ns_) : 0;
  last_t_ns_ = f.t_ns;
  bool usable = f.face && f.quality >= s_.min_quality;
  if (usable) ++totals_.face_frames;

  int8_t state = -1;
  if (usable && (!cal_.done || !cal_.informative)) calibrate(f);
  if (cal_.done && usable) {
    out.gaze_x_deg = f.pose.yaw_deg - cal_.forward_yaw_deg;
    out.gaze_y_deg = f.pose.pitch_deg - cal_.forward_pitch_deg;
    // Turned far away: the landmarks of a profile face do not measure lids.
    if (std::fabs(out.gaze_x_deg) > s_.max_gaze_deg || std::fabs(out.gaze_y_deg) > s_.max_gaze_deg) usable = false;
    out.gaze_known = usable;
  }
  out.usable = usable;
  out.calibrated = cal_.done && cal_.informative;
  if (usable && out.calibrated) {
    out.ear = (f.ear[0] + f.ear[1]) / 2.0;
    const bool was_closed = !marks_.empty() && marks_.back().state == 1;
    out.closed = out.ear < (was_closed ? s_.open_ratio : s_.closed_ratio) * cal_.baseline_ear;
    out.closure = closure_of(out.ear);
    // Held closed by the hysteresis: still above 0.8 on the wire, as the rule promises.
    if (out.closed) out.closure = std::max(out.closure, static_cast<double>(std::nextafter(0.8f, 1.0f)));
    out.confidence = f.quality;
    out.eyes_known = true;
    state = out.closed ? 1 : 0;
    ++totals_.known_frames;
    if (out.closed) ++totals_.closed_frames;
  }

  // Closures: blink or microsleep.
  if (state == 1) {
    if (!closure_start_ns_) {
      closure_start_ns_ = f.t_ns;
      open_before_ = !marks_.empty() && marks_.back().state == 0;
    }
    // The frame's state holds until the next frame: a run of n frames lasts n intervals.
    const int64_t closed_ns = f.t_ns - *closure_start_ns_ + frame_ns_;
    // 1 ms tolerance: 15 frames of 1/30 s are 0.5 s, not 0.499999995 s.
    if (!microsleep_counted_ && closed_ns >= ns_of(s_.microsleep_s) - 1'000'000) {
      microsleep_counted_ = true;
      ++totals_.microsleeps;
    }
    out.microsleep = microsleep_counted_;
  } else if (closure_start_ns_) {
    end_closure(f.t_ns, state == 0);
  }

  // Rolling PERCLOS window.
  marks_.push_back(Mark{f.t_ns, state});
  known_in_window_ += state >= 0;
  closed_in_window_ += state == 1;
  const int64_t win = ns_of(s_.perclos_window_s);
  while (!marks_.empty() && marks_.front().t_ns <= f.t_ns - win) {
    known_in_window_ -= marks_.front().state >= 0;
    closed_in_window_ -= marks_.front().state == 1;
    marks_.pop_front();
  }
  while (!blinks_.empty() && blinks_.front().end_ns <= f.t_ns - win) blinks_.pop_front();
  const double span_s = marks_.size() > 1 ? s_of(marks_.back().t_ns - marks_.front().t_ns) : 0.0;
  const double per_frame_s = marks_.size() > 1 ? span_s / static_cast<double>(marks_.size() - 1) : 0.0;
  const double known_s = static_cast<double>(known_in_window_) * per_frame_s;
  if (known_in_window_ > 0 && known_s + per_frame_s >= s_.min_window_support * s_.perclos_window_s)
    out.perclos = static_cast<double>(closed_in_window_) / static_cast<double>(known_in_window_);
  if (known_s > 0) out.blink_rate_per_min = static_cast<double>(blinks_.size()) * 60.0 / (known_s + per_frame_s);
  if (!blinks_.empty()) {
    double sum = 0;
    for (const Blink& b : blinks_) sum += b.duration_s;
    out.mean_blink_s = sum / static_cast<double>(blinks_.size());
  }

  // Gaze dispersion: RMS distance from the window's mean head direction.
  if (out.gaze_known) poses_.push_back(Pose{f.t_ns, out.gaze_x_deg, out.gaze_y_deg});
  while (!poses_.empty() && poses_.front().t_ns <= f.t_ns - ns_of(s_.gaze_window_s)) poses_.pop_front();
  if (poses_.size() >= 2) {
    double mx = 0, my = 0;
    for (const Pose& p : poses_) mx += p.x, my += p.y;
    mx /= static_cast<double>(poses_.size());
    my /= static_cast<double>(poses_.size());
    double ss = 0;
    for (const Pose& p : poses_) ss += (p.x - mx) * (p.x - mx) + (p.y - my) * (p.y - my);
    out.gaze_dispersion_deg = std::sqrt(ss / static_cast<double>(poses_.size()));
  }
  return out;
}

}  // namespace safescad::monitor
