// The in-process closed loop: a discrete-event simulation that drives the SAME stage
// libraries as the four processes (monitor's SimSource, analyse's Pipeline and analysers,
// plan's Controller, execute's Executor) in journey time, without DDS. What DDS adds in
// the real loop is modelled as a fixed journey-time delay per hop (LoopDelays); the stages'
// timers (planner timer and staleness, take-over window, analyse staleness) fire at their
// exact due times. Events at equal times run in causal order (messages first, in the order
// they were sent). docs/validation.md compares it with the real loop.
//
// Reuse: InProcessLoop runs one journey step by step, reports every classification and
// command through hooks, and accepts controller tables at run time through the planner's
// normal validated path (offer_table), so online adaptation can be built on top of it.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <queue>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/execute/executor.hpp"
#include "safescad/monitor/source.hpp"
#include "safescad/plan/controller.hpp"
#include "safescad/result.hpp"
#include "safescad/validate/confusion.hpp"

namespace safescad::validation {

/// Journey seconds each message takes from writer to reader (DDS delivery plus the
/// receiving stage's work). The real loop at time scale X has about X * 60..110 us per hop
/// (docs/performance.md); LoopDelays::for_time_scale gives that.
struct LoopDelays {
  double monitor_to_analyse_s = 0;  ///< SensorSample
  double analyse_to_plan_s = 0;     ///< Attentiveness (to plan and to execute)
  double plan_to_execute_s = 0;     ///< Plan
  double execute_to_monitor_s = 0;  ///< ActuatorCommand (the simulator learns alerts/speed)
  static LoopDelays uniform(double hop_s) noexcept { return {hop_s, hop_s, hop_s, hop_s}; }
  /// The measured median per-hop latency on loopback (75 us of wall time) in journey time.
  static LoopDelays for_time_scale(double time_scale) noexcept { return uniform(kHopWallS * time_scale); }
  static constexpr double kHopWallS = 75e-6;
  /// Throws std::invalid_argument naming the field for a negative or non-finite delay.
  void validate() const;
};

/// Everything that stays the same across the journeys of one validation run.
struct LoopSetup {
  monitor::SimParams sim;          ///< driver rates, signals, vehicle, rewards; seed set per journey
  analyse::StageSettings analyse;  ///< window and staleness; analyse.analyser is the analyser's name
  std::function<std::unique_ptr<analyse::Analyser>()> make_analyser;  ///< a fresh analyser per journey
  plan::ControllerConfig plan;                                        ///< timer, staleness, dimensions
  execute::ExecuteConfig execute;                                     ///< tau, speeds, effectors
  ControllerTable table;                                              ///< the controller under validation
  double journey_s = 14400;                                           ///< T
  LoopDelays delays;                                                  ///< per-hop journey-time delays
  /// The time scale the stages' real-time floors are applied for (staleness and silence
  /// thresholds get a wall-time floor at high scales, common/topics.hpp); 1 = none.
  double time_scale = 1;
  std::string vehicle = "validate";
  /// Throws std::invalid_argument naming what is wrong.
  void validate() const;
};

/// Loads the stages' configuration files from `config_dir` (monitor.toml, analyse.toml,
/// plan.toml, execute.toml; a missing file or an empty dir means that stage's built-in
/// defaults, as for the processes), selects `analyser` (empty: the file's choice) and
/// applies the same command-line-level adjustments the stages make. Throws StartupError.
LoopSetup load_loop_setup(const std::string& config_dir, const std::string& analyser, ControllerTable table,
                          double journey_s, double time_scale);

/// What one journey measured (the monitor's journey account and the other stages' counters).
struct JourneyResult {
  uint64_t seed = 0;
  double sim_seconds = 0;
  double nuisance = 0, progress_km = 0, risk = 0;  ///< as the monitor's journey summary accrues them
  uint64_t level_changes = 0;                      ///< of the true level
  std::array<double, 3> time_in_level_s{};         ///< A, S, I
  uint64_t samples = 0, plans = 0, commands = 0;
  uint64_t timer_wakes = 0, level_wakes = 0, stale_wakes = 0;
  uint64_t mrms = 0, alerts_raised = 0, transition_demands = 0;
  uint64_t table_swaps = 0;
  /// dds mode: times a stage's upstream went silent mid-journey though nothing was injected
  /// (the analyser's input stale before the journey's end, the planner's fail-safe for stale
  /// classifications). On loopback that is the host stalling a process for longer than the
  /// stream deadline (tens of ms, a few s of journey time at 100x), which the in-process
  /// model does not have. 0 in-process.
  uint64_t host_stalls = 0;
  int runs = 1;         ///< dds mode: times the journey was run (DdsOptions::rerun_stalled)
  Confusion confusion;  ///< true level -> published level, per commanded speed
  double value(int objective) const noexcept { return objective == 0 ? nuisance : objective == 1 ? progress_km : risk; }
  nlohmann::json to_json() const;
};

/// One journey of the in-process loop.
class InProcessLoop {
 public:
  /// setup is copied; `seed` drives the simulated driver, its traits and the sensor noise
  /// exactly as safescad-monitor --seed does.
  InProcessLoop(const LoopSetup& setup, uint64_t seed);
  ~InProcessLoop();
  InProcessLoop(const InProcessLoop&) = delete;
  InProcessLoop& operator=(const InProcessLoop&) = delete;

  /// Observers (optional). Classifications as the planner receives them; commands as the
  /// monitor applies them (the alerts/speed the driver is exposed to from then on).
  std::function<void(double t_s, Level level)> on_classification;
  std::function<void(double t_s, const monitor::Command& c)> on_command;

  /// Runs every event due at or before t_s and before the journey end T (the journey is
  /// [0, T): as the sample due at T, a wake-up or command due at T is not part of it).
  /// Returns false once the journey is over.
  bool run_until(double t_s);
  /// Runs to the journey end and returns the result (idempotent).
  JourneyResult finish();
  double now_s() const noexcept;
  bool finished() const noexcept { return done_; }

  /// Offers a table to the planner exactly as a ControllerTable sample would: validated,
  /// swapped only if newer. The error says why it was refused.
  Result<void> offer_table(ControllerTable t);
  const plan::Controller& controller() const noexcept { return *ctl_; }
  const execute::Executor& executor() const noexcept { return *ex_; }
  const monitor::SimSource& source() const noexcept { return *src_; }
  const monitor::Command& applied_command() const noexcept { return cmd_; }

 private:
  enum class Kind { SampleAtAnalyse, AttAtPlan, AttAtExecute, PlanAtExecute, CommandAtMonitor };
  struct Event {
    int64_t t_ns;
    uint64_t order;
    Kind kind;
    msg::SensorSample sample{};
    int speed_at_sample = 0;
    Level level = Level::Unknown;
    uint64_t cause_seq = 0;
    execute::PlanInput plan{};
    monitor::Command cmd{};
  };
  struct Later {
    bool operator()(const Event& a, const Event& b) const noexcept {
      return a.t_ns != b.t_ns ? a.t_ns > b.t_ns : a.order > b.order;
    }
  };
  void push(Event e, double delay_s);
  void dispatch(const Event& e);
  void publish_plan(const plan::Decision& d);
  void publish_command(const execute::Command& c);
  void publish_attentiveness(const msg::Attentiveness& a, int truth, int speed);
  bool step(int64_t limit_ns);

  LoopSetup setup_;
  uint64_t seed_;
  int64_t end_ns_;
  int64_t now_ns_ = 0;
  uint64_t order_ = 0;
  bool done_ = false;
  std::unique_ptr<monitor::SimSource> src_;
  std::unique_ptr<analyse::Pipeline> pipe_;
  std::unique_ptr<plan::Controller> ctl_;
  std::unique_ptr<execute::Executor> ex_;
  std::priority_queue<Event, std::vector<Event>, Later> q_;
  monitor::Command cmd_;
  Stamper sample_stamper_, plan_stamper_;
  JourneyResult r_;
};

/// Runs `journeys` journeys with seeds first_seed, first_seed + 1, ... on `threads`
/// threads (results in seed order, independent of the thread count).
std::vector<JourneyResult> run_journeys(const LoopSetup& setup, int journeys, uint64_t first_seed, int threads = 2);
/// The same with a population of drivers: journey i's simulated driver has the rates
/// `driver_rates[i % size]` (each member's driver, e.g. from a synth population file);
/// everything else as setup. Empty: setup's rates for every journey.
std::vector<JourneyResult> run_journeys(const LoopSetup& setup, int journeys, uint64_t first_seed, int threads,
                                        const std::vector<monitor::DriverRates>& driver_rates);

}  // namespace safescad::validation
