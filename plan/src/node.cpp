// The planner node: Attentiveness + ControllerTable (+ ActuatorCommand for the resume)
// in, Plan out, around plan::Controller.
#include "safescad/plan/node.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <optional>
#include <thread>

#include "safescad/plan/config.hpp"
#include "safescad/plan/controller.hpp"
#include "safescad/stage.hpp"
#include "safescad/stage_loop.hpp"
#include "safescad/table_message.hpp"
#include "safescad/table_trust.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

namespace safescad::plan {
namespace {
const char* wake_name(plan::WakeReason w) {
  switch (w) {
    case plan::WakeReason::Timer:
      return "timer";
    case plan::WakeReason::Stale:
      return "stale-escalation";
    case plan::WakeReason::LevelChange:
      return "level-change";
  }
  return "?";
}

std::string describe(const ControllerTable& t) {
  return "'" + t.id + "' v" + std::to_string(t.version) + " (sha256 " + t.sha256.substr(0, 12) + ")";
}

}  // namespace

int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown) {
  const double hang_at_s = o.hang_at_s;
  plan::PlanConfig cfg = plan::load_plan_config(common.config_path);
  if (!o.table_file.empty()) cfg.table_file = o.table_file;
  if (!o.state_dir.empty()) cfg.state_dir = o.state_dir;
  const TableTrust trust(cfg.table_public_key);
  ControllerTable initial = cfg.table_file.empty() ? default_table() : trust.load(cfg.table_file).value_or_throw();
  std::string initial_from = cfg.table_file.empty() ? "built-in" : cfg.table_file;
  // A table swapped in at run time survives a restart: it is persisted in the state
  // directory (with its signature) and preferred when newer than the configured one.
  if (!cfg.state_dir.empty())
    if (auto saved = trust.resume(cfg.state_dir)) {
      if (!*saved)
        spdlog::error("ignoring persisted table: {}", saved->error().message);
      else if ((*saved)->version > initial.version && validate_for(**saved, cfg.controller.dims)) {
        initial = std::move(**saved);
        initial_from = TableTrust::persisted_path(cfg.state_dir);
      }
    }
  cfg.controller.stale_after_s = effective_silence_s(cfg.controller.stale_after_s, common.time_scale);
  cfg.controller.startup_grace_s = effective_startup_grace_s(cfg.controller.startup_grace_s, common.time_scale);
  const ScaledClock start_clock = make_clock(common);
  plan::Controller ctl(cfg.controller, initial, start_clock.now_ns());
  spdlog::info(
      "effective configuration: timer_period_s={} stale_after_s={} startup_grace_s={} dimensions=(n={}, m={}, q={}) "
      "state_dir='{}' table_public_key='{}' (key-id {}) table {} from {}",
      cfg.controller.timer_period_s, cfg.controller.stale_after_s, cfg.controller.startup_grace_s,
      cfg.controller.dims.levels, cfg.controller.dims.alerts, cfg.controller.dims.speeds, cfg.state_dir,
      trust.public_key(), trust.key_description(), describe(ctl.table()), initial_from);
  if (!trust.checks_signatures())
    spdlog::warn(
        "table_public_key is not set: controller tables are accepted without a signature (rely on DDS "
        "Security's grants, or set it: docs/deploy.md)");

  const ScaledClock clock = make_clock(common);
  dds::Participant pp(common.domain);
  dds::Topic<msg::Attentiveness> t_att(pp);
  dds::Topic<msg::ControllerTable> t_tab(pp);
  dds::Topic<msg::Plan> t_plan(pp);
  dds::Topic<msg::ActuatorCommand> t_cmd(pp);
  const auto stream = stream_qos_settings(common.time_scale);
  dds::Reader<msg::Attentiveness> r_att(pp, t_att, dds::Qos(dds::TopicTraits<msg::Attentiveness>::profile, stream));
  dds::Reader<msg::ControllerTable> r_tab(
      pp, t_tab, dds::Qos(dds::TopicTraits<msg::ControllerTable>::profile, event_qos_settings()));
  // Manual-by-topic liveliness: the plan writer is alive only while this loop asserts it,
  // so the execute stage notices a hung planner, not only a dead one.
  dds::QosSettings plan_qos = event_qos_settings();
  plan_qos.manual_liveliness = true;
  dds::Writer<msg::Plan> w_plan(pp, t_plan, dds::Qos(dds::TopicTraits<msg::Plan>::profile, plan_qos));
  // Commands are transient-local: after a restart the newest one tells which combination
  // the effectors run, so the table lookup resumes where the previous planner left off.
  // Deleted once the resume is over: every command would otherwise be sent to it too.
  std::optional<dds::Reader<msg::ActuatorCommand>> r_cmd;
  r_cmd.emplace(pp, t_cmd, dds::Qos(dds::TopicTraits<msg::ActuatorCommand>::profile, event_qos_settings()));
  spdlog::info("QoS {}: {}", t_att.name(),
               dds::to_string(dds::describe(dds::TopicTraits<msg::Attentiveness>::profile, stream)));
  spdlog::info("QoS {}: {}", t_plan.name(),
               dds::to_string(dds::describe(dds::TopicTraits<msg::Plan>::profile, plan_qos)));
  // Asserted twenty times per lease, so that even at 50 % packet loss a lapse means a
  // failure (20 assertions in a row lost: about once in 14 h of 50 ms periods).
  const int64_t assert_every_ns = plan_qos.lease_ns / 20;

  StageCounters counters;
  auto& c_att = counters[t_att.name()];
  auto& c_tab = counters[t_tab.name()];
  auto& c_plan = counters[t_plan.name()];
  SequenceTracker seq_att, seq_tab;
  WriteAccount plan_account(t_plan.name(), c_plan);
  ReaderHealth att_health(t_att.name(), c_att), tab_health(t_tab.name(), c_tab);
  // The command reader only serves the resume; it is not one of the stage's reported topics.
  TopicCounters c_cmd;
  ReadAccount read_att(t_att.name(), c_att), read_tab(t_tab.name(), c_tab), read_cmd(t_cmd.name(), c_cmd);
  Stamper stamper;
  uint64_t level_wakes = 0, timer_wakes = 0, stale_wakes = 0, tables_rejected = 0;
  bool resumed = false, have_decided = false;

  StageLoop loop(pp, shutdown, common.dispatch == "listener");
  loop.listen(r_att);
  loop.attach(r_tab);
  loop.attach(*r_cmd);

  auto make_plan = [&](const plan::Decision& d, int64_t origin_wall_ns, safescad_msg_Wake wake) {
    msg::Plan p{};
    copy_bounded(p.vehicle_id, common.vehicle);
    p.stamp = stamper.next(clock.now_ns(), origin_wall_ns);
    p.level = static_cast<safescad_msg_Level>(d.level);
    p.wake = wake;
    const Dimensions& dims = ctl.table().dims;
    p.combination = static_cast<uint16_t>(d.combination);
    p.alerts = combination_alerts(d.combination, dims);
    p.speed_level = static_cast<uint8_t>(combination_speed(d.combination, dims));
    copy_bounded(p.table_id, ctl.table().id);
    p.table_version = ctl.table().version;
    p.cause_seq = d.cause_seq;
    return p;
  };
  auto publish = [&](const plan::Decision& d, int64_t origin_wall_ns) {
    const msg::Plan p =
        make_plan(d, origin_wall_ns,
                  d.wake == plan::WakeReason::Timer ? safescad_msg_WAKE_TIMER : safescad_msg_WAKE_LEVEL_CHANGE);
    write_counted(w_plan, p, plan_account);
    have_decided = true;
    (d.wake == plan::WakeReason::Timer ? timer_wakes : d.wake == plan::WakeReason::Stale ? stale_wakes : level_wakes)++;
    if (d.wake == plan::WakeReason::Stale)
      spdlog::warn("no classification for {:.2f} journey s: taking the driver as level {} (fail-safe)",
                   cfg.controller.stale_after_s, d.level);
    spdlog::debug("plan seq {} t={:.2f}s {} level {} -> combination {} (table v{})", p.stamp.seq,
                  ns_to_seconds(p.stamp.sim_ns), wake_name(d.wake), d.level, d.combination, p.table_version);
  };

  int64_t last_assert = 0;
  bool hung = false;
  const int64_t resume_until = wall_now_ns() + 500'000'000;
  auto next_wake = [&] {
    int64_t timeout = assert_every_ns;
    const int64_t now0 = clock.now_ns();
    auto until = [&](int64_t t) { timeout = std::clamp<int64_t>(clock.to_real_ns(t - now0), 0, timeout); };
    if (auto t = ctl.next_timer_ns()) until(*t);
    until(ctl.next_stale_check_ns());
    return timeout;
  };
  loop.run([&]() -> int64_t {
    if (!hung && hang_at_s >= 0 && clock.now_s() >= hang_at_s) {
      spdlog::warn("fault injection: planner loop hangs now (t={:.2f}s)", clock.now_s());
      hung = true;
    }
    if (hung) {
      // Fault injection for tests: the loop stops (the process and the middleware's
      // threads stay alive), like a deadlocked planner thread. Unread samples and statuses
      // keep the waitset triggered, hence the sleep on the stage's thread. It holds the
      // loop's lock meanwhile, so a step on arrival waits for it and then returns here.
      if (loop.on_stage_thread()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      return 0;
    }
    if (const int64_t w = wall_now_ns(); w - last_assert >= assert_every_ns) {
      w_plan.assert_liveliness();
      last_assert = w;
    }

    // Before the first decision: adopt the effectors' combination from the newest command
    // (transient-local, so a restarted planner gets it). Classifications wait in their
    // reader for up to 0.5 s after start-up (resume_until), so the history can arrive first.
    const bool resuming = !resumed && !have_decided && wall_now_ns() < resume_until;
    if (r_cmd) {
      std::optional<msg::ActuatorCommand> newest;
      take_counted(*r_cmd, read_cmd, [&](const msg::ActuatorCommand& c, const dds_sample_info_t&) {
        if (!newest || c.stamp.seq > newest->stamp.seq) newest = c;
      });
      if (newest && !have_decided && !resumed) {
        const Dimensions& d = ctl.table().dims;
        if (!newest->mrm && newest->speed_level < d.speeds && newest->alerts < (1u << d.alerts)) {
          ctl.resume_combination(combination_index(newest->alerts, newest->speed_level, d));
          resumed = true;
          spdlog::info("resuming from the effectors' state: combination {} (command seq {})", ctl.combination(),
                       newest->stamp.seq);
        }
      }
      (void)r_cmd->take_events();
      // The resume is over either way. The loop deletes the reader after this step, outside
      // its lock: deleting it here, inside a listener or while one waits for the lock, deadlocks.
      if (!resuming) {
        loop.retire(std::move(*r_cmd));
        r_cmd.reset();
      }
    }

    // Tables first: a table that arrived with a classification applies to that wake-up.
    take_counted(r_tab, read_tab, [&](const msg::ControllerTable& m, const dds_sample_info_t& info) {
      ++c_tab.received;
      seq_tab.observe(r_tab.writer_id(info), m.stamp.seq, c_tab);
      auto t = trust.receive(m);
      Result<void> ok = t ? ctl.offer_table(t->table) : Result<void>(t.error());
      if (ok) {
        spdlog::info("controller table swapped: now {}{}", describe(ctl.table()),
                     t->signature ? " (signature verified, key-id " + t->signature->key_id + ")" : std::string());
        if (!cfg.state_dir.empty())
          if (auto saved = trust.persist(cfg.state_dir, *t); !saved)
            spdlog::error("cannot persist the active table: {}", saved.error().message);
      } else {
        ++c_tab.rejected;
        ++tables_rejected;
        spdlog::warn("controller table '{}' v{} rejected: {}; keeping {}", from_bounded(m.table_id), m.version,
                     ok.error().message, describe(ctl.table()));
      }
    });

    // Classifications stay unread until the resume is over; look again in 10 ms. Unread
    // samples keep the waitset triggered, hence the pause (outside the loop's lock, so the
    // samples arriving meanwhile are not held up on the receive thread).
    if (resuming && !resumed) {
      loop.pause_for(std::chrono::milliseconds(10));
      return 0;
    }
    take_counted(r_att, read_att, [&](const msg::Attentiveness& a, const dds_sample_info_t& info) {
      ++c_att.received;
      seq_att.observe(r_att.writer_id(info), a.stamp.seq, c_att);
      if (a.level < safescad_msg_LEVEL_ATTENTIVE || a.level > safescad_msg_LEVEL_UNKNOWN) {
        ++c_att.rejected;
        return;
      }
      const bool was_stale = ctl.stale();
      if (auto d = ctl.on_level(static_cast<Level>(a.level), clock.now_ns(), a.stamp.seq))
        publish(*d, a.stamp.origin_wall_ns);
      if (was_stale) spdlog::info("classifications flowing again (seq {})", a.stamp.seq);
    });

    if (auto d = ctl.on_stale(clock.now_ns())) publish(*d, 0);
    if (auto d = ctl.on_timer(clock.now_ns())) publish(*d, 0);

    const auto ev = take_health(r_att, att_health);
    if (ev.liveliness_changes) spdlog::info("{}: {} live writer(s)", t_att.name(), ev.writers_alive);
    take_health(r_tab, tab_health);
    return next_wake();
  });

  // A commanded stop: the last plan says so (and repeats the active decision), so that
  // execute takes the end of this writer for a stop, not a fault. A hung loop sends none.
  if (!hung) {
    plan::Decision last{ctl.level().value_or(0), ctl.combination(), plan::WakeReason::LevelChange, 0};
    if (write_counted(w_plan, make_plan(last, 0, safescad_msg_WAKE_STOP), plan_account))
      spdlog::info("stop notice sent (plan seq {})", stamper.last_seq());
  }
  spdlog::info("stopping: {} plans ({} level-change, {} timer), {} table swaps, {} tables rejected", c_plan.sent,
               level_wakes, timer_wakes, ctl.swaps(), tables_rejected);
  nlohmann::json extra = {
      {"plans", {{"level_change", level_wakes}, {"timer", timer_wakes}, {"stale", stale_wakes}}},
      {"escalations", ctl.escalations()},
      {"resumed_from_commands", resumed},
      {"table_swaps", ctl.swaps()},
      {"tables_rejected", tables_rejected},
      {"steps", loop.steps_json()},
      {"active_table", {{"id", ctl.table().id}, {"version", ctl.table().version}, {"sha256", ctl.table().sha256}}}};
  write_stats_file(common.stats_path, "plan", counters, extra);
  log_counters(counters);
  return 0;
}
}  // namespace safescad::plan
