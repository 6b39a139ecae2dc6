// Analyse stage, step 1: sensor samples -> validated fields -> a sliding window over journey
// time -> a fixed-order feature vector. Everything here is plain values (no DDS), O(1)
// amortised per sample so the stage keeps up with a 1 kHz sensor stream.
#pragma once
#include <array>
#include <cstdint>
#include <deque>
#include <string_view>

#include "safescad/topics.hpp"

namespace safescad::analyse {

/// SensorSample fields in IDL order; bit i of valid_mask refers to field i.
enum class Field : int {
  GazeX = 0,
  GazeY,
  Fixation,
  Pupil,
  EyeClosure,
  HeartRate,
  Rr,
  SkinConductance,
  Speed,
  Steering,
  LaneOffset,
  Throttle,
  Brake,
};
constexpr int kFieldCount = 13;
constexpr uint32_t field_bit(Field f) noexcept { return 1u << static_cast<int>(f); }
constexpr uint32_t kAllFieldsMask = (1u << kFieldCount) - 1u;
/// Driver-state fields (eye tracking, cardiac, electrodermal): bits 0..7.
constexpr uint32_t kDriverFieldsMask = (1u << 8) - 1u;

std::string_view field_name(Field f) noexcept;  // the IDL member name, e.g. "heart_rate_bpm"

/// Physically plausible range of each field; a value outside it (or NaN/Inf) is rejected.
struct FieldRange {
  float min;
  float max;
};
FieldRange field_range(Field f) noexcept;

/// A sample after validation: values of the fields that are both flagged valid and in range.
struct CleanSample {
  int64_t t_ns = 0;                    // journey time of the sample (SensorSample.stamp.sim_ns)
  std::array<float, kFieldCount> v{};  // meaningful only where the valid bit is set
  uint32_t valid = 0;                  // flagged valid by the source and in range
  uint32_t rejected = 0;               // flagged valid by the source but out of range / not finite
};

/// SensorSample.true_level as the integer on the wire. Read through memcpy: a value outside
/// the enum's range (garbage from a foreign writer) must be checkable without undefined behaviour.
int raw_true_level(const msg::SensorSample& s) noexcept;

/// Never fails: bad fields are cleared and reported in `rejected`; bits above field 12 are ignored.
CleanSample sanitise(const msg::SensorSample& s) noexcept;

/// The feature vector, in a fixed order that the DNN analyser (issue 4) depends on: append
/// new features at the end and bump kFeatureSetVersion, never reorder.
enum class Feature : int {
  GazeSdDeg = 0,           // sample standard deviation of gaze_x over the window
  FixationMeanMs,          // mean of fixation_ms
  PupilMeanMm,             // mean of pupil_mm
  Perclos,                 // fraction of valid eye_closure samples above the closure threshold (0.8)
  HeartRateMeanBpm,        // mean of heart_rate_bpm
  HrvRmssdMs,              // RMSSD of successive inter-beat intervals (rr_ms) in the window
  SkinConductanceMeanUs,   // mean of skin_conductance_us
  SpeedMeanKmh,            // mean of speed_kmh
  SteeringReversalRateHz,  // steering reversals (beyond a dead band) per journey second
  LaneOffsetAbsMeanM,      // mean of |lane_offset_m|
  ThrottleMean,            // mean of throttle
  BrakeMean,               // mean of brake
};
constexpr int kFeatureCount = 12;
constexpr int kFeatureSetVersion = 1;
std::string_view feature_name(Feature f) noexcept;  // snake_case, e.g. "gaze_sd_deg"
/// Inverse of feature_name; -1 if unknown.
int feature_index(std::string_view name) noexcept;

struct Features {
  std::array<double, kFeatureCount> value{};      // 0 where support is 0
  std::array<uint32_t, kFeatureCount> support{};  // how many samples (or beats, reversals' samples) it rests on
  double span_s = 0.0;                            // journey time covered by the window
  uint32_t samples = 0;                           // samples in the window
  double operator[](Feature f) const noexcept { return value[static_cast<int>(f)]; }
  uint32_t support_of(Feature f) const noexcept { return support[static_cast<int>(f)]; }
  bool available(Feature f) const noexcept { return support_of(f) > 0; }
};

struct WindowSettings {
  double length_s = 3.0;          // journey-time length of the sliding window
  double perclos_closure = 0.8;   // eye_closure above this counts as closed (PERCLOS)
  double reversal_gap_deg = 2.0;  // steering dead band: a reversal needs this much travel back
  double beat_gap_s = 2.0;        // successive rr values further apart than this are not successive beats
};

/// Sliding window with running sums. Samples must arrive in (roughly) journey-time order: a
/// sample older than the newest is clamped to the newest time; one older by more than the
/// window length means the source restarted, and the window starts afresh.
class FeatureWindow {
 public:
  explicit FeatureWindow(const WindowSettings& s = {});
  void push(const CleanSample& s);
  Features features() const noexcept;
  void reset() noexcept;
  size_t size() const noexcept { return q_.size(); }
  uint64_t restarts() const noexcept { return restarts_; }
  const WindowSettings& settings() const noexcept { return set_; }

 private:
  struct Record {
    int64_t t_ns;
    std::array<float, kFieldCount> v;  // lane offset stored as |x|
    uint32_t valid;
    bool closed;     // eye closed (PERCLOS)
    bool has_diff;   // this sample starts a new beat with a predecessor beat
    double diff_sq;  // (rr - previous rr)^2
    bool reversal;   // a steering reversal was detected at this sample
  };
  void add(const Record& r, double sign);
  void recompute() noexcept;
  void detect_reversal(float steer, bool& reversal);

  WindowSettings set_;
  int64_t window_ns_;
  std::deque<Record> q_;
  std::array<double, kFieldCount> sum_{};
  std::array<double, kFieldCount> sumsq_{};
  std::array<int64_t, kFieldCount> count_{};
  int64_t closed_ = 0;
  int64_t diffs_ = 0;
  double diff_sq_sum_ = 0.0;
  int64_t reversals_ = 0;
  uint64_t evictions_since_recompute_ = 0;
  uint64_t restarts_ = 0;
  int64_t newest_ns_ = 0;
  // Beat chain (RMSSD) and steering extremum tracking, carried across samples.
  bool have_beat_ = false;
  float last_rr_ = 0.0f;
  int64_t last_rr_ns_ = 0;
  bool have_steer_ = false;
  float steer_ext_ = 0.0f;
  int steer_dir_ = 0;
};

}  // namespace safescad::analyse
