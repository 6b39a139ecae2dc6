// The execute node: Plan + Attentiveness in, ActuatorCommand out, around
// execute::Executor (take-over window, minimum-risk manoeuvre, the planner-lost default).
#include "safescad/execute/node.hpp"

#include <spdlog/spdlog.h>

#include <cstdio>

#include "safescad/execute/config.hpp"
#include "safescad/execute/executor.hpp"
#include "safescad/stage.hpp"
#include "safescad/stage_loop.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

namespace safescad::execute {
namespace {
const char* event_name(execute::Event::Kind k) {
  switch (k) {
    case execute::Event::TransitionDemand:
      return "transition_demand";
    case execute::Event::MrmStarted:
      return "mrm_started";
    case execute::Event::MrmEnded:
      return "mrm_ended";
    case execute::Event::PlannerLost:
      return "planner_lost";
    case execute::Event::PlannerBack:
      return "planner_back";
    case execute::Event::PlannerStopped:
      return "planner_stopped";
  }
  return "?";
}

}  // namespace

int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown) {
  const double journey_s = o.journey_s;
  const execute::ExecuteConfig cfg = execute::load_execute_config(common.config_path);
  std::string speeds, effectors;
  for (double v : cfg.speeds_kmh) speeds += (speeds.empty() ? "" : ",") + std::to_string(v);
  for (const auto& e : cfg.alert_effectors) effectors += (effectors.empty() ? "" : ",") + e;
  spdlog::info(
      "effective configuration: takeover_window_s={} speeds_kmh=[{}] alert_effectors=[{}] planner_stop_grace_s={} "
      "dimensions=(n={}, m={}, q={})",
      cfg.takeover_window_s, speeds, effectors, cfg.planner_stop_grace_s, cfg.dims.levels, cfg.dims.alerts,
      cfg.dims.speeds);
  execute::Executor ex(cfg);
  if (journey_s > 0) ex.count_until(seconds_to_ns(journey_s));
  ex.set_stop_grace_ns(seconds_to_ns(effective_silence_s(cfg.planner_stop_grace_s, common.time_scale)));

  const ScaledClock clock = make_clock(common);
  dds::Participant pp(common.domain);
  dds::Topic<msg::Plan> t_plan(pp);
  dds::Topic<msg::Attentiveness> t_att(pp);
  dds::Topic<msg::ActuatorCommand> t_cmd(pp);
  dds::Reader<msg::Plan> r_plan(pp, t_plan, dds::Qos(dds::TopicTraits<msg::Plan>::profile, event_qos_settings()));
  dds::Reader<msg::Attentiveness> r_att(
      pp, t_att, dds::Qos(dds::TopicTraits<msg::Attentiveness>::profile, stream_qos_settings(common.time_scale)));
  dds::Writer<msg::ActuatorCommand> w_cmd(
      pp, t_cmd, dds::Qos(dds::TopicTraits<msg::ActuatorCommand>::profile, event_qos_settings()));

  StageCounters counters;
  auto& c_plan = counters[t_plan.name()];
  auto& c_att = counters[t_att.name()];
  auto& c_cmd = counters[t_cmd.name()];
  SequenceTracker seq_plan, seq_att;
  WriteAccount cmd_account(t_cmd.name(), c_cmd);
  ReaderHealth plan_health(t_plan.name(), c_plan), att_health(t_att.name(), c_att);
  ReadAccount read_plan(t_plan.name(), c_plan), read_att(t_att.name(), c_att);
  Stamper stamper;
  size_t events_logged = 0;
  int32_t planners_alive = 0;
  uint64_t stop_notices = 0;

  StageLoop loop(pp, shutdown, common.dispatch == "listener");
  loop.listen(r_plan);
  loop.listen(r_att);

  auto publish = [&](const execute::Command& c) {
    msg::ActuatorCommand m{};
    copy_bounded(m.vehicle_id, common.vehicle);
    m.stamp = stamper.next(clock.now_ns(), c.origin_wall_ns);
    m.plan_seq = c.plan_seq;
    m.alerts = c.alerts;
    m.acoustic = c.acoustic;
    m.haptic = c.haptic;
    m.optical = c.optical;
    m.speed_level = static_cast<uint8_t>(c.speed_level);
    m.speed_setpoint_kmh = static_cast<float>(c.speed_setpoint_kmh);
    m.transition_demand = c.transition_demand;
    m.mrm = c.mrm;
    write_counted(w_cmd, m, cmd_account);
  };
  auto log_events = [&] {
    for (; events_logged < ex.events().size(); ++events_logged) {
      const auto& e = ex.events()[events_logged];
      spdlog::warn("event {} at t={:.2f}s", event_name(e.kind), ns_to_seconds(e.at_ns));
    }
  };

  loop.run([&] {
    take_counted(r_att, read_att, [&](const msg::Attentiveness& a, const dds_sample_info_t& info) {
      ++c_att.received;
      seq_att.observe(r_att.writer_id(info), a.stamp.seq, c_att);
      if (a.level < safescad_msg_LEVEL_ATTENTIVE || a.level > safescad_msg_LEVEL_UNKNOWN) {
        ++c_att.rejected;
        return;
      }
      if (auto c = ex.on_level(static_cast<Level>(a.level), clock.now_ns(), a.stamp.origin_wall_ns)) publish(*c);
    });

    take_counted(r_plan, read_plan, [&](const msg::Plan& p, const dds_sample_info_t& info) {
      ++c_plan.received;
      seq_plan.observe(r_plan.writer_id(info), p.stamp.seq, c_plan);
      execute::PlanInput in{p.stamp.seq, static_cast<int>(p.level), p.alerts, p.speed_level, p.stamp.origin_wall_ns};
      if (p.level > safescad_msg_LEVEL_UNKNOWN || p.speed_level >= cfg.dims.speeds ||
          p.alerts >= (1u << cfg.dims.alerts)) {
        ++c_plan.rejected;
        spdlog::error("plan seq {} rejected: level {}, alerts {}, speed level {} outside the configured dimensions",
                      p.stamp.seq, static_cast<int>(p.level), p.alerts, p.speed_level);
        return;
      }
      if (p.wake == safescad_msg_WAKE_STOP) {
        spdlog::info("{}: stop notice from the planner (plan seq {})", t_plan.name(), p.stamp.seq);
        ex.on_stop_notice(clock.now_ns());
        ++stop_notices;
        return;
      }
      if (auto c = ex.on_plan(in, clock.now_ns())) publish(*c);
    });

    if (auto c = ex.on_tick(clock.now_ns())) publish(*c);
    log_events();

    // The planner's writer has manual-by-topic liveliness: it lapses when the planner
    // dies or its loop hangs. Losing every planner writer triggers the safe default.
    const auto evp = take_health(r_plan, plan_health);
    // Before journey time 0 the vehicle is not yet driving under the loop: nothing to make safe.
    if (evp.writers_alive == 0 && planners_alive > 0 && clock.now_ns() >= 0) {
      const auto c = ex.on_planner_gone(clock.now_ns());
      if (ex.planner_stopped())
        spdlog::info("{}: the planner stopped on command (stop notice or journey end): not a fault", t_plan.name());
      else
        spdlog::error("{}: planner liveliness lost: safe default, transition demand", t_plan.name());
      if (c) publish(*c);
    } else if (evp.writers_alive > 0 && planners_alive == 0 && (ex.planner_lost() || ex.planner_stopped())) {
      spdlog::info("{}: planner alive again", t_plan.name());
      ex.on_planner_back(clock.now_ns());
    }
    planners_alive = evp.writers_alive;
    take_health(r_att, att_health);

    int64_t timeout = 1'000'000'000;
    if (auto d = ex.next_deadline_ns())
      timeout = std::clamp<int64_t>(clock.to_real_ns(*d - clock.now_ns()), 0, timeout);
    return timeout;
  });

  nlohmann::json events = nlohmann::json::array();
  uint64_t tds = 0;
  for (const auto& e : ex.events()) {
    events.push_back({{"event", event_name(e.kind)}, {"t_s", ns_to_seconds(e.at_ns)}});
    // Like alerts and MRMs: only within the journey (stopping the stages ends the planner too).
    tds += e.kind == execute::Event::TransitionDemand && (journey_s <= 0 || e.at_ns <= seconds_to_ns(journey_s));
  }
  spdlog::info("stopping: {} commands, {} alerts raised, {} MRMs", c_cmd.sent, ex.alerts_raised(), ex.mrm_count());
  write_stats_file(common.stats_path, "execute", counters,
                   {{"alerts_raised", ex.alerts_raised()},
                    {"transition_demands", tds},
                    {"mrms", ex.mrm_count()},
                    {"mrm_active_at_end", ex.mrm_active()},
                    {"plans",
                     {{"commanded", ex.plan_answers().commanded},
                      {"in_effect", ex.plan_answers().in_effect},
                      {"held_by_mrm", ex.plan_answers().held_by_mrm},
                      {"stop_notices", stop_notices}}},
                    {"events", events},
                    {"steps", loop.steps_json()}});
  log_counters(counters);
  return 0;
}
}  // namespace safescad::execute
