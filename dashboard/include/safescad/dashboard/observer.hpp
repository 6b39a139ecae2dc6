// safescad-dashboard's view of the loop: what it has seen on the topics, per vehicle, as
// plain values and JSON. Fed with the IDL message structs (plain C values), so unit tests
// drive it without DDS; the process (src/main.cpp) feeds it from its readers. Thread-safe:
// the DDS loop writes while the HTTP threads read.
#pragma once
#include <array>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/controller_table.hpp"
#include "safescad/dds.hpp"
#include "safescad/stats.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

namespace safescad::dashboard {

struct ObserverOptions {
  double takeover_window_s = 15;              // execute's tau: the countdown starts when the level turns I
  double horizon_s = 14400;                   // T of the objectives the tables were synthesised for
  double journey_s = 0;                       // > 0: the journey's end. Messages after it are counted on
                                              // their topics only: no alert, demand, MRM or objective (as
                                              // execute and the simulator count), and the state shown
                                              // stays that at the end (not the shutdown's unknowns)
  size_t max_points = 20000;                  // per series and vehicle; older points are dropped
  double objectives_step_s = 1.0;             // journey seconds between two points of the objectives series
  size_t max_vehicles = 64;                   // further vehicle ids are counted, not tracked
  std::vector<ControllerTable> known_tables;  // tables to take objectives from when they are not on the topic
};

/// The loop's topics, in the order the page shows them, with the stage that writes each.
enum class Topic : int { Sensor = 0, Attentiveness, Plan, Command, Table, Estimate };
constexpr int kTopicCount = 6;
const char* topic_name(Topic t) noexcept;
const char* topic_writer(Topic t) noexcept;

/// Timelines kept per vehicle; the page receives what was appended since its last update.
/// Objectives: [t, nuisance, progress km, risk] accrued so far, every objectives_step_s.
enum class Series : int { Level = 0, Truth, Command, Plan, Objectives };
constexpr int kSeriesCount = 5;

/// Where a client's copy of each vehicle ends: the vehicle's revision and each timeline's
/// absolute point number.
struct VehicleCursor {
  uint64_t revision = 0;
  std::array<uint64_t, kSeriesCount> end{};
};
using Cursor = std::map<std::string, VehicleCursor>;

class Observer {
 public:
  explicit Observer(ObserverOptions o = {});

  // One received sample each; `writer` is a stable id of the sample's writer (for loss
  // counting by sequence gaps). Never throw.
  void on_sample(const msg::SensorSample& s, uint64_t writer) noexcept;
  void on_attentiveness(const msg::Attentiveness& a, uint64_t writer) noexcept;
  void on_plan(const msg::Plan& p, uint64_t writer) noexcept;
  void on_command(const msg::ActuatorCommand& c, uint64_t writer) noexcept;
  void on_table(const msg::ControllerTable& t, uint64_t writer) noexcept;
  void on_estimate(const msg::RateEstimate& e, uint64_t writer) noexcept;
  /// The middleware's statuses of the dashboard's reader of `t` since the last call.
  void on_events(Topic t, const dds::ReaderEvents& ev) noexcept;

  /// Everything: {"config", "vehicles": {id: {...}}, "health", "cursor"}; `cursor` (if
  /// given) is set to where this snapshot's timelines end.
  nlohmann::json snapshot(Cursor* cursor = nullptr) const;
  /// Changes since `cursor` (advanced): current values of the vehicles that changed and
  /// the points appended; null when nothing changed.
  nlohmann::json delta(Cursor& cursor) const;
  /// delta(cursor) and, taken at the same instant, snapshot() into `snap`: a page that
  /// starts from `snap` and then receives the deltas after this one misses nothing and
  /// sees nothing twice.
  nlohmann::json delta_and_snapshot(Cursor& cursor, nlohmann::json& snap) const;
  /// Number of updates so far (any topic), for change detection.
  uint64_t revision() const;

 private:
  // (a microsecond's tolerance: a stamp of exactly the end, in whole nanoseconds, reads back
  // a little above it in seconds)
  bool after_end(double t) const { return o_.journey_s > 0 && t > o_.journey_s + 1e-6; }
  struct SeriesData {
    uint64_t base = 0;  // absolute number of points[0]
    std::deque<nlohmann::json> points;
    uint64_t end() const { return base + points.size(); }
  };
  struct TableSeen {
    ControllerTable table;
    std::string key_id;  // empty: unsigned
    bool on_topic = false;
    double seen_t = 0;
  };
  struct Vehicle {
    uint64_t revision = 0;
    std::array<SeriesData, kSeriesCount> series;
    std::array<TopicCounters, kTopicCount> counters{};
    std::array<SequenceTracker, kTopicCount> seq;
    double now_t = 0;                           // newest journey time seen from this vehicle
    int64_t last_wall_ns = 0;                   // wall stamp of the newest sample (for latency on the page)
    mutable int64_t oldest_unsent_wall_ns = 0;  // of the oldest sample not yet in a delta
    std::optional<msg::Attentiveness> att;
    double level_since_t = 0;
    int last_level = -1, last_truth = -1;
    std::optional<msg::SensorSample> sample;
    std::optional<msg::Plan> plan;
    double plan_t = 0;
    std::optional<msg::ActuatorCommand> cmd;
    double cmd_t = 0;
    uint64_t alerts_raised = 0, transition_demands = 0, mrms = 0;
    std::optional<double> td_since_t;  // transition demand active since
    std::optional<double> mrm_since_t;
    std::vector<TableSeen> tables;
    std::optional<nlohmann::json> estimate;
    // objectives accrued from the samples (default-instance rewards)
    double acc_t = 0, nuisance = 0, progress_km = 0, risk = 0;
    std::optional<double> prev_sample_t;
    std::optional<double> objectives_point_t;  // journey time of the newest objectives point
  };
  Vehicle* vehicle(const char* id, size_t n) noexcept;
  void append(Vehicle& v, Series s, nlohmann::json point);
  nlohmann::json health_json() const;
  nlohmann::json snapshot_locked(Cursor* cursor) const;
  nlohmann::json delta_locked(Cursor& cursor) const;
  nlohmann::json vehicle_json(const std::string& id, const Vehicle& v) const;
  const TableSeen* find_table(const Vehicle& v, const std::string& id, uint32_t version) const;

  ObserverOptions o_;
  mutable std::mutex mu_;
  std::map<std::string, Vehicle> vehicles_;
  uint64_t dropped_vehicles_ = 0;
  // The dashboard's own readers: received counts, deadline misses and episodes, liveliness.
  std::array<TopicCounters, kTopicCount> reader_counters_{};
  std::vector<ReaderHealth> reader_health_;
  std::array<dds::ReaderEvents, kTopicCount> reader_last_{};
  uint64_t revision_ = 0;
};

}  // namespace safescad::dashboard
