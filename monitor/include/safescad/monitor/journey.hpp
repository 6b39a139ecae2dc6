// Journey accounting of the monitor, the only stage that knows the driver's true level:
// the default instance's reward rates integrated exactly over journey time (the caller
// splits time into segments on which level, alerts and speed level are constant).
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/topics.hpp"

namespace safescad::monitor {

struct Rewards {
  std::vector<double> nuisance;             // per alert bits value (a1 = MSB); default 00:0 01:2 10:1 11:4
  std::array<std::vector<double>, 3> risk;  // risk[level][speed level]
  /// The default instance (reference/default-instance.md), m = 2, q = 2.
  static Rewards defaults();
};

/// Compensated (Neumaier) sum: a 4-hour journey is ~10^5 segments, and plain summation
/// would leave visible rounding in round numbers such as 14400 s.
class Sum {
 public:
  void add(double x) noexcept {
    const double t = s_ + x;
    c_ += std::abs(s_) >= std::abs(x) ? (s_ - t) + x : (x - t) + s_;
    s_ = t;
  }
  double value() const noexcept { return s_ + c_; }

 private:
  double s_ = 0, c_ = 0;
};

class JourneyAccount {
 public:
  explicit JourneyAccount(Rewards r) : r_(std::move(r)) {}
  /// One segment of dt journey seconds with constant truth, alerts and commanded speed level;
  /// distance_km is what the vehicle travelled in it. An unknown truth accrues no risk.
  void accrue(double dt_s, std::optional<Level> truth, uint32_t alerts, int speed_level, double distance_km) noexcept;
  void count_level_change() noexcept { ++level_changes_; }

  double sim_seconds() const noexcept { return seconds_.value(); }
  double nuisance() const noexcept { return nuisance_.value(); }
  double progress_km() const noexcept { return progress_.value(); }
  double risk() const noexcept { return risk_.value(); }
  uint64_t level_changes() const noexcept { return level_changes_; }
  double time_in_level_s(Level l) const noexcept { return time_in_[static_cast<size_t>(l)].value(); }
  const Rewards& rewards() const noexcept { return r_; }
  /// {"sim_seconds", "nuisance", "progress_km", "risk", "level_changes", "time_in_level_s": {A,S,I}}
  nlohmann::json to_json() const;

 private:
  Rewards r_;
  Sum seconds_, nuisance_, progress_, risk_;
  uint64_t level_changes_ = 0;
  std::array<Sum, 3> time_in_{};
};

}  // namespace safescad::monitor
