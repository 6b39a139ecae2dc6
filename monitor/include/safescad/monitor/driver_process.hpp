// The hidden attentiveness level of the simulated driver. Two processes behind one
// interface: the exact CTMC of the default instance (exponential holding times whose
// rates depend on the active alerts and speed level; when those change, the remaining
// holding time is re-drawn, which is exact because the exponential is memoryless), and a
// script that forces levels at given journey times (integration tests).
#pragma once
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/result.hpp"
#include "safescad/topics.hpp"

namespace safescad::monitor {

constexpr int kLevels = 3;  // A, S, I: what the signal model knows

/// lambda[l -> l'](a, v) per second, for every alert combination a (m bits) and speed level v.
class DriverRates {
 public:
  DriverRates(int alerts, int speeds);
  /// The default instance's table (independent of the speed level), m = 2, q = 2.
  static DriverRates defaults();
  int alerts() const noexcept { return m_; }
  int speeds() const noexcept { return q_; }
  double rate(uint32_t alert_bits, int speed, int from, int to) const noexcept {
    return r_[index(alert_bits, speed, from, to)];
  }
  void set(uint32_t alert_bits, int speed, int from, int to, double per_s) noexcept {
    r_[index(alert_bits, speed, from, to)] = per_s;
  }
  /// Sum of exit rates of `from`.
  double exit_rate(uint32_t alert_bits, int speed, int from) const noexcept;
  /// Rejects negative or non-finite rates and levels without any exit (names the entry).
  Result<void> validate() const;

 private:
  size_t index(uint32_t a, int v, int from, int to) const noexcept {
    return ((static_cast<size_t>(v) * (1u << m_) + a) * kLevels + static_cast<size_t>(from)) * kLevels +
           static_cast<size_t>(to);
  }
  int m_, q_;
  std::vector<double> r_;
};

/// The hidden level as a piecewise-constant process of journey time (seconds).
class DriverProcess {
 public:
  virtual ~DriverProcess() = default;
  virtual Level level() const noexcept = 0;
  /// Journey time of the next change; +inf when none is pending.
  virtual double next_change_s() const noexcept = 0;
  /// Performs the change due at next_change_s(); returns true if the level differs.
  virtual bool change() = 0;
  /// Alerts or speed level change at t_s (>= the last event time).
  virtual void set_conditions(double t_s, uint32_t alert_bits, int speed_level) = 0;
};

class CtmcDriver final : public DriverProcess {
 public:
  CtmcDriver(DriverRates rates, uint64_t seed, Level initial = Level::Attentive);
  Level level() const noexcept override { return static_cast<Level>(level_); }
  double next_change_s() const noexcept override { return next_; }
  bool change() override;
  void set_conditions(double t_s, uint32_t alert_bits, int speed_level) override;

 private:
  void draw_holding(double from_s);
  DriverRates rates_;
  std::mt19937_64 rng_;
  int level_;
  uint32_t alerts_ = 0;
  int speed_ = 0;
  double next_ = std::numeric_limits<double>::infinity();
};

struct ScriptEntry {
  double t_s;
  Level level;
  bool operator==(const ScriptEntry&) const = default;
};
/// "0:A,10:S,30:I": journey seconds ':' level (A, S or I), comma-separated, strictly
/// increasing, non-negative finite times. Errors name the entry and what is wrong.
Result<std::vector<ScriptEntry>> parse_driver_script(std::string_view text);
std::string to_string(const std::vector<ScriptEntry>& s);

/// Follows the script; attentive before its first entry; holds the last level.
class ScriptedDriver final : public DriverProcess {
 public:
  explicit ScriptedDriver(std::vector<ScriptEntry> script);
  Level level() const noexcept override { return level_; }
  double next_change_s() const noexcept override;
  bool change() override;
  void set_conditions(double, uint32_t, int) override {}

 private:
  std::vector<ScriptEntry> s_;
  size_t next_ = 0;
  Level level_ = Level::Attentive;
};

}  // namespace safescad::monitor
