// Sensor sources of the monitor stage behind one interface: the built-in simulator
// (default) and CSV replay. A source produces samples at journey times it chooses, is told
// every actuator command at the journey time it arrived, and keeps the journey account.
// Plain values only, so the whole source is unit-testable without DDS.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>

#include <nlohmann/json.hpp>

#include "safescad/monitor/csv.hpp"
#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/driver_process.hpp"
#include "safescad/monitor/journey.hpp"
#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/vehicle.hpp"

namespace safescad::monitor {

class SensorSource {
 public:
  virtual ~SensorSource() = default;
  virtual std::string_view name() const noexcept = 0;
  /// Journey time of the next sample; nullopt once the source is exhausted.
  virtual std::optional<int64_t> next_sample_ns() = 0;
  /// The sample due at next_sample_ns() (call only when that is not nullopt).
  virtual Sample take_sample() = 0;
  /// A command that arrived at journey time t_ns (never earlier than a previous call).
  virtual void on_command(int64_t t_ns, const Command& c) = 0;
  /// Brings the journey account up to t_ns (journey end).
  virtual void finish(int64_t t_ns) = 0;
  /// A late start (the journey clock is already at t_ns): the state and the account are
  /// brought up to t_ns and samples due before it are skipped, not published in a burst.
  virtual void start_at(int64_t t_ns) = 0;
  virtual const JourneyAccount& journey() const noexcept = 0;
  /// Source-specific counters for the stats file.
  virtual nlohmann::json stats() const { return nlohmann::json::object(); }
};

struct SimParams {
  double rate_hz = 10.0;
  uint64_t seed = 1;
  DriverRates rates = DriverRates::defaults();
  std::vector<ScriptEntry> script;  // non-empty: the level follows it instead of the CTMC
  SignalParams signals;
  VehicleParams vehicle;
  Command initial;  // alerts off, nominal speed until the first command
  Rewards rewards = Rewards::defaults();
};

/// The simulated drive: hidden level, vehicle and journey account advanced together in
/// exact event order (driver changes and command arrivals split the integration).
class SimSource final : public SensorSource {
 public:
  explicit SimSource(const SimParams& p);
  std::string_view name() const noexcept override { return "sim"; }
  std::optional<int64_t> next_sample_ns() override;
  Sample take_sample() override;
  void on_command(int64_t t_ns, const Command& c) override;
  void finish(int64_t t_ns) override { advance_to(ns_to_s(t_ns)); }
  void start_at(int64_t t_ns) override;
  const JourneyAccount& journey() const noexcept override { return account_; }
  nlohmann::json stats() const override;

  Level level() const noexcept { return driver_->level(); }
  const VehicleModel& vehicle() const noexcept { return vehicle_; }
  /// The traits of the driver a SimSource with these parameters (and p.seed) simulates,
  /// without running it.
  static DriverTraits driver_traits(const SimParams& p);
  /// Advances the hidden state and the account to journey time t_s (never backwards).
  void advance_to(double t_s);

 private:
  // Division, not * 1e-9: whole seconds in ns become exact doubles (60e9 ns -> 60.0).
  static double ns_to_s(int64_t ns) noexcept { return static_cast<double>(ns) / 1e9; }
  SimParams p_;
  std::unique_ptr<DriverProcess> driver_;
  SignalModel signals_;
  VehicleModel vehicle_;
  JourneyAccount account_;
  Command cmd_;
  double t_s_ = 0;  // state time
  uint64_t k_ = 0;  // index of the next sample
  double last_sample_s_ = 0;
  uint64_t commands_ = 0;
};

/// Replays a CSV drive at its t_s; rejected rows are logged, counted and skipped. The
/// account integrates the replayed speed (held between rows) and the file's true_level.
class ReplaySource final : public SensorSource {
 public:
  ReplaySource(const std::string& path, Rewards rewards);
  std::string_view name() const noexcept override { return "replay"; }
  std::optional<int64_t> next_sample_ns() override;
  Sample take_sample() override;
  void on_command(int64_t t_ns, const Command& c) override;
  void finish(int64_t t_ns) override { advance_to(t_ns); }
  void start_at(int64_t t_ns) override;
  const JourneyAccount& journey() const noexcept override { return account_; }
  nlohmann::json stats() const override;
  uint64_t rejected_rows() const noexcept { return rejected_; }

 private:
  void advance_to(int64_t t_ns);
  CsvReader reader_;
  JourneyAccount account_;
  std::optional<Sample> pending_;
  bool eof_ = false;
  Command cmd_;
  int64_t t_ns_ = 0;
  double speed_kmh_ = 0;
  std::optional<Level> truth_, last_known_;
  uint64_t rows_ = 0, rejected_ = 0, skipped_ = 0;
};

}  // namespace safescad::monitor
