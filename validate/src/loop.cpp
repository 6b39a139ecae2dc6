#include "safescad/validate/loop.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "safescad/clock.hpp"
#include "safescad/config.hpp"
#include "safescad/execute/config.hpp"
#include "safescad/monitor/config.hpp"
#include "safescad/plan/config.hpp"
#include "safescad/thread_pool.hpp"

namespace safescad::validation {

void LoopDelays::validate() const {
  const std::pair<const char*, double> f[] = {{"monitor_to_analyse_s", monitor_to_analyse_s},
                                              {"analyse_to_plan_s", analyse_to_plan_s},
                                              {"plan_to_execute_s", plan_to_execute_s},
                                              {"execute_to_monitor_s", execute_to_monitor_s}};
  for (const auto& [name, v] : f)
    if (!std::isfinite(v) || v < 0 || v > 3600)
      throw std::invalid_argument(std::string("loop delay ") + name + " = " + std::to_string(v) +
                                  " must be in [0, 3600] journey s");
}

void LoopSetup::validate() const {
  delays.validate();
  if (!(journey_s > 0 && journey_s <= 1e7))
    throw std::invalid_argument("journey length " + std::to_string(journey_s) + " s must be in (0, 1e7]");
  if (!(time_scale > 0)) throw std::invalid_argument("time scale must be > 0");
  if (!make_analyser) throw std::invalid_argument("no analyser factory (make_analyser is empty)");
  if (!(sim.rate_hz > 0)) throw std::invalid_argument("sensor rate must be > 0 Hz");
  if (auto r = validate_for(table, plan.dims); !r)
    throw std::invalid_argument("controller table: " + r.error().message);
  if (!(execute.dims == plan.dims)) throw std::invalid_argument("execute and plan dimensions differ");
  if (sim.rates.alerts() != plan.dims.alerts || sim.rates.speeds() != plan.dims.speeds)
    throw std::invalid_argument("the simulator's driver rates are for m = " + std::to_string(sim.rates.alerts()) +
                                ", q = " + std::to_string(sim.rates.speeds()) + ", the planner serves m = " +
                                std::to_string(plan.dims.alerts) + ", q = " + std::to_string(plan.dims.speeds));
  if (auto r = sim.rates.validate(); !r) throw std::invalid_argument("driver rates: " + r.error().message);
}

LoopSetup load_loop_setup(const std::string& config_dir, const std::string& analyser, ControllerTable table,
                          double journey_s, double time_scale) {
  namespace fs = std::filesystem;
  auto file = [&](const char* stage) {
    if (config_dir.empty()) return std::string();
    const std::string p = config_dir + "/" + stage + ".toml";
    return fs::exists(p) ? p : std::string();  // like safescad-up: a missing file means defaults
  };
  LoopSetup s;
  {
    ConfigReader r = ConfigReader::from_file(file("monitor"));
    monitor::MonitorConfig mc = monitor::load_monitor_config(r);
    mc.journey_s = journey_s;
    monitor::validate_monitor_config(mc);
    if (mc.source != "sim") throw StartupError("monitor.toml: source must be \"sim\" for validation journeys");
    if (!mc.sim.script.empty()) throw StartupError("monitor.toml: driver_script must be empty for validation journeys");
    s.sim = mc.sim;
  }
  {
    static const analyse::AnalyserRegistry registry = analyse::builtin_registry();
    ConfigReader r = ConfigReader::from_file(file("analyse"));
    analyse::LoadedConfig lc = analyse::load_config(r, registry, analyser);
    s.analyse = lc.stage;
    // As safescad-analyse does: real-time floors at high time scales.
    s.analyse.staleness_s = effective_staleness_s(s.analyse.staleness_s, time_scale);
    s.analyse.unknown_period_s = effective_staleness_s(s.analyse.unknown_period_s, time_scale);
    s.make_analyser = lc.analysers.at(s.analyse.analyser).make;
    s.make_analyser();  // loads model files once now, so a bad file fails here, not in a worker thread
  }
  {
    plan::PlanConfig pc = plan::load_plan_config(file("plan"));
    pc.controller.stale_after_s = effective_silence_s(pc.controller.stale_after_s, time_scale);
    pc.controller.startup_grace_s = effective_startup_grace_s(pc.controller.startup_grace_s, time_scale);
    s.plan = pc.controller;
  }
  s.execute = execute::load_execute_config(file("execute"));
  s.table = std::move(table);
  s.journey_s = journey_s;
  s.time_scale = time_scale;
  s.delays = LoopDelays::for_time_scale(time_scale);
  s.validate();
  return s;
}

nlohmann::json JourneyResult::to_json() const {
  return {{"seed", seed},
          {"sim_seconds", sim_seconds},
          {"nuisance", nuisance},
          {"progress_km", progress_km},
          {"risk", risk},
          {"level_changes", level_changes},
          {"time_in_level_s", {{"A", time_in_level_s[0]}, {"S", time_in_level_s[1]}, {"I", time_in_level_s[2]}}},
          {"samples", samples},
          {"plans", {{"level_change", level_wakes}, {"timer", timer_wakes}, {"stale", stale_wakes}}},
          {"commands", commands},
          {"mrms", mrms},
          {"alerts_raised", alerts_raised},
          {"transition_demands", transition_demands},
          {"table_swaps", table_swaps},
          {"host_stalls", host_stalls},
          {"runs", runs}};
}

InProcessLoop::InProcessLoop(const LoopSetup& setup, uint64_t seed)
    : setup_(setup), seed_(seed), end_ns_(seconds_to_ns(setup.journey_s)) {
  setup_.validate();
  setup_.sim.seed = seed;
  src_ = std::make_unique<monitor::SimSource>(setup_.sim);
  cmd_ = setup_.sim.initial;
  pipe_ = std::make_unique<analyse::Pipeline>(setup_.analyse, setup_.make_analyser(), setup_.vehicle, 0);
  ctl_ = std::make_unique<plan::Controller>(setup_.plan, setup_.table, 0);
  ex_ = std::make_unique<execute::Executor>(setup_.execute);
  ex_->count_until(end_ns_);
  r_.seed = seed;
  r_.confusion = Confusion(setup_.plan.dims.speeds);
}

InProcessLoop::~InProcessLoop() = default;

double InProcessLoop::now_s() const noexcept { return ns_to_seconds(now_ns_); }

void InProcessLoop::push(Event e, double delay_s) {
  e.t_ns = now_ns_ + seconds_to_ns(delay_s);
  e.order = order_++;
  q_.push(std::move(e));
}

void InProcessLoop::publish_attentiveness(const msg::Attentiveness& a, int truth, int speed) {
  if (truth >= 0) r_.confusion.add(speed, truth, static_cast<int>(a.level));
  Event e{};
  e.level = static_cast<Level>(a.level);
  e.cause_seq = a.stamp.seq;
  e.kind = Kind::AttAtPlan;
  push(e, setup_.delays.analyse_to_plan_s);
  e.kind = Kind::AttAtExecute;
  push(e, setup_.delays.analyse_to_plan_s);
}

void InProcessLoop::publish_plan(const plan::Decision& d) {
  ++r_.plans;
  (d.wake == plan::WakeReason::Timer   ? r_.timer_wakes
   : d.wake == plan::WakeReason::Stale ? r_.stale_wakes
                                       : r_.level_wakes)++;
  const Dimensions& dims = ctl_->table().dims;
  Event e{};
  e.kind = Kind::PlanAtExecute;
  e.plan = execute::PlanInput{plan_stamper_.next(now_ns_).seq, d.level, combination_alerts(d.combination, dims),
                              combination_speed(d.combination, dims), 0};
  push(e, setup_.delays.plan_to_execute_s);
}

void InProcessLoop::publish_command(const execute::Command& c) {
  ++r_.commands;
  Event e{};
  e.kind = Kind::CommandAtMonitor;
  // What safescad-monitor's command_from_message keeps of an ActuatorCommand (the set-point
  // goes through the message as a float).
  e.cmd =
      monitor::Command{c.alerts, c.speed_level, static_cast<double>(static_cast<float>(c.speed_setpoint_kmh)), c.mrm};
  push(e, setup_.delays.execute_to_monitor_s);
}

void InProcessLoop::dispatch(const Event& e) {
  switch (e.kind) {
    case Kind::SampleAtAnalyse: {
      const int truth = e.sample.truth_valid ? static_cast<int>(e.sample.true_level) : -1;
      if (auto a = pipe_->on_sample(e.sample, now_ns_)) publish_attentiveness(*a, truth, e.speed_at_sample);
      break;
    }
    case Kind::AttAtPlan:
      if (on_classification) on_classification(now_s(), e.level);
      if (auto d = ctl_->on_level(e.level, now_ns_, e.cause_seq)) publish_plan(*d);
      break;
    case Kind::AttAtExecute:
      if (auto c = ex_->on_level(e.level, now_ns_, 0)) publish_command(*c);
      break;
    case Kind::PlanAtExecute:
      if (auto c = ex_->on_plan(e.plan, now_ns_)) publish_command(*c);
      break;
    case Kind::CommandAtMonitor:
      src_->on_command(now_ns_, e.cmd);
      cmd_ = e.cmd;
      if (on_command) on_command(now_s(), e.cmd);
      break;
  }
}

bool InProcessLoop::step(int64_t limit_ns) {
  // Candidates: the message queue, the next sensor sample, and each stage's own timer.
  enum Source { None, Queue, Sample, PlanTimer, PlanStale, ExecDeadline, AnalyseTick } which = None;
  int64_t t = INT64_MAX;
  auto consider = [&](int64_t at, Source s) {
    if (at < t) t = at, which = s;
  };
  if (!q_.empty()) consider(q_.top().t_ns, Queue);
  if (auto n = src_->next_sample_ns(); n && *n < end_ns_) consider(*n, Sample);
  if (auto n = ctl_->next_timer_ns()) consider(*n, PlanTimer);
  consider(ctl_->next_stale_check_ns(), PlanStale);
  if (auto n = ex_->next_deadline_ns()) consider(*n, ExecDeadline);
  consider(now_ns_ + pipe_->time_to_next_tick_ns(now_ns_), AnalyseTick);
  if (which == None || t > limit_ns || t >= end_ns_) return false;
  now_ns_ = std::max(now_ns_, t);
  switch (which) {
    case Queue: {
      const Event e = q_.top();
      q_.pop();
      dispatch(e);
      break;
    }
    case Sample: {
      const monitor::Sample s = src_->take_sample();
      ++r_.samples;
      Event e{};
      e.kind = Kind::SampleAtAnalyse;
      monitor::to_message(s, e.sample);
      copy_bounded(e.sample.vehicle_id, setup_.vehicle);
      e.sample.stamp = sample_stamper_.next(s.t_ns);
      e.speed_at_sample = cmd_.speed_level;
      push(e, setup_.delays.monitor_to_analyse_s);
      break;
    }
    case PlanTimer:
      if (auto d = ctl_->on_timer(now_ns_)) publish_plan(*d);
      break;
    case PlanStale:
      if (auto d = ctl_->on_stale(now_ns_)) publish_plan(*d);
      break;
    case ExecDeadline:
      if (auto c = ex_->on_tick(now_ns_)) publish_command(*c);
      break;
    case AnalyseTick: {
      const int64_t before = pipe_->time_to_next_tick_ns(now_ns_);
      if (auto a = pipe_->on_tick(now_ns_)) {
        publish_attentiveness(*a, -1, cmd_.speed_level);
      } else if (before == 0 && pipe_->time_to_next_tick_ns(now_ns_) == 0) {
        // A tick that is due but does nothing would repeat forever at this instant.
        throw std::logic_error("in-process loop: analyse tick due at " + std::to_string(now_ns_) + " ns does nothing");
      }
      break;
    }
    case None:
      break;
  }
  return true;
}

bool InProcessLoop::run_until(double t_s) {
  if (done_) return false;
  const int64_t limit = std::min(seconds_to_ns(t_s), end_ns_);
  while (step(limit)) {
  }
  now_ns_ = std::max(now_ns_, limit);
  return now_ns_ < end_ns_;
}

JourneyResult InProcessLoop::finish() {
  if (done_) return r_;
  run_until(setup_.journey_s);
  // The journey ends at T: everything in flight after it is not part of the journey.
  src_->finish(end_ns_);
  done_ = true;
  const monitor::JourneyAccount& acc = src_->journey();
  r_.sim_seconds = acc.sim_seconds();
  r_.nuisance = acc.nuisance();
  r_.progress_km = acc.progress_km();
  r_.risk = acc.risk();
  r_.level_changes = acc.level_changes();
  for (int l = 0; l < 3; ++l) r_.time_in_level_s[static_cast<size_t>(l)] = acc.time_in_level_s(static_cast<Level>(l));
  r_.mrms = ex_->mrm_count();
  r_.alerts_raised = ex_->alerts_raised();
  for (const auto& ev : ex_->events())
    r_.transition_demands += ev.kind == execute::Event::TransitionDemand && ev.at_ns <= end_ns_;
  r_.table_swaps = ctl_->swaps();
  return r_;
}

Result<void> InProcessLoop::offer_table(ControllerTable t) {
  auto r = ctl_->offer_table(std::move(t));
  return r;
}

std::vector<JourneyResult> run_journeys(const LoopSetup& setup, int journeys, uint64_t first_seed, int threads) {
  return run_journeys(setup, journeys, first_seed, threads, {});
}

std::vector<JourneyResult> run_journeys(const LoopSetup& setup, int journeys, uint64_t first_seed, int threads,
                                        const std::vector<monitor::DriverRates>& driver_rates) {
  if (journeys < 1) throw std::invalid_argument("journeys must be >= 1");
  setup.validate();
  std::vector<LoopSetup> members;  // one setup per population member
  for (size_t j = 0; j < driver_rates.size(); ++j) {
    members.push_back(setup);
    members.back().sim.rates = driver_rates[j];
    try {
      members.back().validate();  // the member's rates: valid, and for the planner's dimensions
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("population member " + std::to_string(j + 1) + ": " + e.what());
    }
  }
  std::vector<JourneyResult> out(static_cast<size_t>(journeys));
  ThreadPool(std::min(threads, journeys)).run(journeys, [&](int, int i) {
    const LoopSetup& s = members.empty() ? setup : members[static_cast<size_t>(i) % members.size()];
    InProcessLoop loop(s, first_seed + static_cast<uint64_t>(i));
    out[static_cast<size_t>(i)] = loop.finish();
  });
  return out;
}

}  // namespace safescad::validation
