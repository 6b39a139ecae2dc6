// Journey clocks shared by all stages. A journey's time ("sim time", ns since journey
// start) runs `scale` times faster than the wall clock, so every stage that is given the
// same epoch and scale agrees on the journey time without exchanging messages.
// ManualClock drives unit tests deterministically.
#pragma once
#include <cstdint>
#include <ctime>

namespace safescad {

inline int64_t wall_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}

class Clock {
 public:
  virtual ~Clock() = default;
  /// Journey time in ns.
  virtual int64_t now_ns() const noexcept = 0;
  /// Wall-clock duration (ns) that a journey-time duration takes; used for waits.
  virtual int64_t to_real_ns(int64_t sim_duration_ns) const noexcept = 0;
  double now_s() const noexcept { return static_cast<double>(now_ns()) * 1e-9; }
};

/// Journey time = (wall - epoch) * scale. scale = 1 is real time.
class ScaledClock final : public Clock {
 public:
  ScaledClock(int64_t epoch_wall_ns, double scale) noexcept : epoch_(epoch_wall_ns), scale_(scale) {}
  int64_t now_ns() const noexcept override {
    return static_cast<int64_t>(static_cast<double>(wall_now_ns() - epoch_) * scale_);
  }
  int64_t to_real_ns(int64_t sim_duration_ns) const noexcept override {
    return static_cast<int64_t>(static_cast<double>(sim_duration_ns) / scale_);
  }
  double scale() const noexcept { return scale_; }
  int64_t epoch_wall_ns() const noexcept { return epoch_; }

 private:
  int64_t epoch_;
  double scale_;
};

/// Time only moves when a test says so.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(int64_t start_ns = 0) noexcept : t_(start_ns) {}
  int64_t now_ns() const noexcept override { return t_; }
  int64_t to_real_ns(int64_t sim_duration_ns) const noexcept override { return sim_duration_ns; }
  void set_ns(int64_t t) noexcept { t_ = t; }
  void advance_ns(int64_t d) noexcept { t_ += d; }

 private:
  int64_t t_;
};

constexpr int64_t seconds_to_ns(double s) noexcept { return static_cast<int64_t>(s * 1e9); }
constexpr double ns_to_seconds(int64_t ns) noexcept { return static_cast<double>(ns) * 1e-9; }

}  // namespace safescad
