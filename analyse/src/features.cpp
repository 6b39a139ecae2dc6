#include "safescad/analyse/features.hpp"

#include <cmath>
#include <cstring>
#include <type_traits>

namespace safescad::analyse {

namespace {
constexpr std::array<std::string_view, kFieldCount> kFieldNames = {
    "gaze_x_deg",          "gaze_y_deg", "fixation_ms",  "pupil_mm",      "eye_closure", "heart_rate_bpm", "rr_ms",
    "skin_conductance_us", "speed_kmh",  "steering_deg", "lane_offset_m", "throttle",    "brake"};
// Plausibility limits: wide enough for any real driver or vehicle, narrow enough to catch
// unit mistakes, sign errors and garbage. Speed: the ALKS runs 0..60 km/h, but the field
// describes the vehicle, so anything a road car can do is accepted.
constexpr std::array<FieldRange, kFieldCount> kRanges = {{
    {-90.0f, 90.0f},    // gaze_x_deg
    {-90.0f, 90.0f},    // gaze_y_deg
    {0.0f, 10000.0f},   // fixation_ms
    {1.0f, 10.0f},      // pupil_mm
    {0.0f, 1.0f},       // eye_closure
    {20.0f, 250.0f},    // heart_rate_bpm
    {200.0f, 3000.0f},  // rr_ms
    {0.0f, 100.0f},     // skin_conductance_us
    {0.0f, 300.0f},     // speed_kmh
    {-900.0f, 900.0f},  // steering_deg (steering-wheel angle)
    {-10.0f, 10.0f},    // lane_offset_m
    {0.0f, 1.0f},       // throttle
    {0.0f, 1.0f},       // brake
}};
constexpr std::array<std::string_view, kFeatureCount> kFeatureNames = {"gaze_sd_deg",
                                                                       "fixation_mean_ms",
                                                                       "pupil_mean_mm",
                                                                       "perclos",
                                                                       "heart_rate_mean_bpm",
                                                                       "hrv_rmssd_ms",
                                                                       "skin_conductance_mean_us",
                                                                       "speed_mean_kmh",
                                                                       "steering_reversal_rate_hz",
                                                                       "lane_offset_abs_mean_m",
                                                                       "throttle_mean",
                                                                       "brake_mean"};
constexpr uint64_t kRecomputeEvery = 1u << 14;  // bounds floating-point drift of the running sums
}  // namespace

std::string_view field_name(Field f) noexcept { return kFieldNames[static_cast<size_t>(f)]; }
FieldRange field_range(Field f) noexcept { return kRanges[static_cast<size_t>(f)]; }
std::string_view feature_name(Feature f) noexcept { return kFeatureNames[static_cast<size_t>(f)]; }
int feature_index(std::string_view name) noexcept {
  for (int i = 0; i < kFeatureCount; ++i)
    if (kFeatureNames[static_cast<size_t>(i)] == name) return i;
  return -1;
}

int raw_true_level(const msg::SensorSample& s) noexcept {
  std::underlying_type_t<safescad_msg_Level> v{};
  static_assert(sizeof v == sizeof s.true_level);
  std::memcpy(&v, &s.true_level, sizeof v);
  return static_cast<int>(v);
}

CleanSample sanitise(const msg::SensorSample& s) noexcept {
  CleanSample c;
  c.t_ns = s.stamp.sim_ns;
  c.v = {s.gaze_x_deg,          s.gaze_y_deg, s.fixation_ms,  s.pupil_mm,      s.eye_closure, s.heart_rate_bpm, s.rr_ms,
         s.skin_conductance_us, s.speed_kmh,  s.steering_deg, s.lane_offset_m, s.throttle,    s.brake};
  const uint32_t flagged = s.valid_mask & kAllFieldsMask;
  for (int i = 0; i < kFieldCount; ++i) {
    const uint32_t bit = 1u << i;
    if (!(flagged & bit)) continue;
    const float x = c.v[static_cast<size_t>(i)];
    const FieldRange r = kRanges[static_cast<size_t>(i)];
    // Written so that NaN fails the test.
    if (std::isfinite(x) && x >= r.min && x <= r.max)
      c.valid |= bit;
    else
      c.rejected |= bit;
  }
  return c;
}

FeatureWindow::FeatureWindow(const WindowSettings& s) : set_(s), window_ns_(static_cast<int64_t>(s.length_s * 1e9)) {}

void FeatureWindow::reset() noexcept {
  q_.clear();
  sum_.fill(0.0);
  sumsq_.fill(0.0);
  count_.fill(0);
  closed_ = diffs_ = reversals_ = 0;
  diff_sq_sum_ = 0.0;
  evictions_since_recompute_ = 0;
  newest_ns_ = 0;
  have_beat_ = false;
  have_steer_ = false;
  steer_dir_ = 0;
}

void FeatureWindow::add(const Record& r, double sign) {
  for (int i = 0; i < kFieldCount; ++i) {
    if (!(r.valid & (1u << i))) continue;
    const double x = r.v[static_cast<size_t>(i)];
    sum_[static_cast<size_t>(i)] += sign * x;
    sumsq_[static_cast<size_t>(i)] += sign * x * x;
    count_[static_cast<size_t>(i)] += sign > 0 ? 1 : -1;
  }
  const int64_t d = sign > 0 ? 1 : -1;
  if (r.closed) closed_ += d;
  if (r.has_diff) {
    diffs_ += d;
    diff_sq_sum_ += sign * r.diff_sq;
  }
  if (r.reversal) reversals_ += d;
}

void FeatureWindow::recompute() noexcept {
  sum_.fill(0.0);
  sumsq_.fill(0.0);
  count_.fill(0);
  closed_ = diffs_ = reversals_ = 0;
  diff_sq_sum_ = 0.0;
  for (const Record& r : q_) add(r, +1.0);
  evictions_since_recompute_ = 0;
}

void FeatureWindow::detect_reversal(float s, bool& reversal) {
  const float gap = static_cast<float>(set_.reversal_gap_deg);
  if (!have_steer_) {
    have_steer_ = true;
    steer_ext_ = s;
    steer_dir_ = 0;
    return;
  }
  if (steer_dir_ == 0) {
    if (s >= steer_ext_ + gap)
      steer_dir_ = +1, steer_ext_ = s;
    else if (s <= steer_ext_ - gap)
      steer_dir_ = -1, steer_ext_ = s;
  } else if (steer_dir_ > 0) {
    if (s > steer_ext_)
      steer_ext_ = s;
    else if (s <= steer_ext_ - gap)
      reversal = true, steer_dir_ = -1, steer_ext_ = s;
  } else {
    if (s < steer_ext_)
      steer_ext_ = s;
    else if (s >= steer_ext_ + gap)
      reversal = true, steer_dir_ = +1, steer_ext_ = s;
  }
}

void FeatureWindow::push(const CleanSample& s) {
  int64_t t = s.t_ns;
  if (!q_.empty() && t < newest_ns_) {
    if (newest_ns_ - t > window_ns_) {
      reset();
      ++restarts_;
    } else {
      t = newest_ns_;  // slight reordering: keep the window monotonic
    }
  }
  Record r{};
  r.t_ns = t;
  r.v = s.v;
  r.valid = s.valid & kAllFieldsMask;
  auto valid = [&](Field f) { return (r.valid & field_bit(f)) != 0; };
  auto val = [&](Field f) { return r.v[static_cast<size_t>(f)]; };
  if (valid(Field::LaneOffset)) r.v[static_cast<size_t>(Field::LaneOffset)] = std::fabs(val(Field::LaneOffset));
  // Compared in float, the field's own precision: 0.8f itself is not "above 0.8".
  r.closed = valid(Field::EyeClosure) && val(Field::EyeClosure) > static_cast<float>(set_.perclos_closure);

  // rr_ms holds the last inter-beat interval, repeated until the next beat: a changed
  // value is a new beat. A dropout or a long silence breaks the chain of successive beats.
  if (valid(Field::Rr)) {
    const float rr = val(Field::Rr);
    const bool chained = have_beat_ && (t - last_rr_ns_) <= static_cast<int64_t>(set_.beat_gap_s * 1e9);
    if (!chained) {
      have_beat_ = true;
      last_rr_ = rr;
    } else if (rr != last_rr_) {
      const double d = static_cast<double>(rr) - static_cast<double>(last_rr_);
      r.has_diff = true;
      r.diff_sq = d * d;
      last_rr_ = rr;
    }
    last_rr_ns_ = t;
  } else {
    have_beat_ = false;
  }
  if (valid(Field::Steering))
    detect_reversal(val(Field::Steering), r.reversal);
  else
    have_steer_ = false;

  newest_ns_ = t;
  q_.push_back(r);
  add(r, +1.0);
  while (!q_.empty() && q_.front().t_ns < newest_ns_ - window_ns_) {
    add(q_.front(), -1.0);
    q_.pop_front();
    ++evictions_since_recompute_;
  }
  if (evictions_since_recompute_ >= kRecomputeEvery) recompute();
}

Features FeatureWindow::features() const noexcept {
  Features f;
  f.samples = static_cast<uint32_t>(q_.size());
  if (q_.empty()) return f;
  f.span_s = static_cast<double>(q_.back().t_ns - q_.front().t_ns) * 1e-9;
  auto n = [&](Field x) { return count_[static_cast<size_t>(x)]; };
  auto mean = [&](Field x) { return n(x) > 0 ? sum_[static_cast<size_t>(x)] / static_cast<double>(n(x)) : 0.0; };
  auto set = [&](Feature out, double v, int64_t support) {
    f.value[static_cast<size_t>(out)] = support > 0 ? v : 0.0;
    f.support[static_cast<size_t>(out)] = support > 0 ? static_cast<uint32_t>(support) : 0u;
  };
  {
    const int64_t k = n(Field::GazeX);
    double sd = 0.0;
    if (k >= 2) {
      const double m = mean(Field::GazeX);
      const double var = (sumsq_[0] - static_cast<double>(k) * m * m) / static_cast<double>(k - 1);
      sd = var > 0.0 ? std::sqrt(var) : 0.0;
    }
    set(Feature::GazeSdDeg, sd, k >= 2 ? k : 0);
  }
  set(Feature::FixationMeanMs, mean(Field::Fixation), n(Field::Fixation));
  set(Feature::PupilMeanMm, mean(Field::Pupil), n(Field::Pupil));
  set(Feature::Perclos,
      n(Field::EyeClosure) > 0 ? static_cast<double>(closed_) / static_cast<double>(n(Field::EyeClosure)) : 0.0,
      n(Field::EyeClosure));
  set(Feature::HeartRateMeanBpm, mean(Field::HeartRate), n(Field::HeartRate));
  set(Feature::HrvRmssdMs, diffs_ > 0 ? std::sqrt(std::max(0.0, diff_sq_sum_) / static_cast<double>(diffs_)) : 0.0,
      diffs_);
  set(Feature::SkinConductanceMeanUs, mean(Field::SkinConductance), n(Field::SkinConductance));
  set(Feature::SpeedMeanKmh, mean(Field::Speed), n(Field::Speed));
  // A rate needs a time base: at least two steering samples spanning a positive time.
  set(Feature::SteeringReversalRateHz, f.span_s > 0.0 ? static_cast<double>(reversals_) / f.span_s : 0.0,
      f.span_s > 0.0 && n(Field::Steering) >= 2 ? n(Field::Steering) : 0);
  set(Feature::LaneOffsetAbsMeanM, mean(Field::LaneOffset), n(Field::LaneOffset));
  set(Feature::ThrottleMean, mean(Field::Throttle), n(Field::Throttle));
  set(Feature::BrakeMean, mean(Field::Brake), n(Field::Brake));
  return f;
}

}  // namespace safescad::analyse
