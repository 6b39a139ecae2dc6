// safescad-plan: the planner stage. Attentiveness + ControllerTable in, Plan out.
#include <spdlog/spdlog.h>

#include <cstdio>

#include "safescad/plan/config.hpp"
#include "safescad/plan/controller.hpp"
#include "safescad/stage.hpp"
#include "safescad/table_message.hpp"
#include "safescad/topics.hpp"

namespace {
using namespace safescad;
enum Tag : intptr_t { kShutdown = 1, kAttentiveness, kTables };

const char* wake_name(plan::WakeReason w) { return w == plan::WakeReason::Timer ? "timer" : "level-change"; }

std::string describe(const ControllerTable& t) {
  return "'" + t.id + "' v" + std::to_string(t.version) + " (sha256 " + t.sha256.substr(0, 12) + ")";
}

int run(const CommonOptions& common, const std::string& table_override, ShutdownSignal& shutdown) {
  plan::PlanConfig cfg = plan::load_plan_config(common.config_path);
  if (!table_override.empty()) cfg.table_file = table_override;
  ControllerTable initial = cfg.table_file.empty() ? default_table() : load_table_file(cfg.table_file).value_or_throw();
  plan::Controller ctl(cfg.controller, initial);
  spdlog::info("effective configuration: timer_period_s={} dimensions=(n={}, m={}, q={}) table {} from {}",
               cfg.controller.timer_period_s, cfg.controller.dims.levels, cfg.controller.dims.alerts,
               cfg.controller.dims.speeds, describe(ctl.table()), cfg.table_file.empty() ? "built-in" : cfg.table_file);

  const ScaledClock clock = make_clock(common);
  dds::Participant pp(common.domain);
  dds::Topic<msg::Attentiveness> t_att(pp);
  dds::Topic<msg::ControllerTable> t_tab(pp);
  dds::Topic<msg::Plan> t_plan(pp);
  const auto stream = stream_qos_settings(common.time_scale);
  dds::Reader<msg::Attentiveness> r_att(pp, t_att, dds::Qos(dds::QosProfile::Reliable, stream));
  dds::Reader<msg::ControllerTable> r_tab(pp, t_tab, dds::Qos(dds::QosProfile::ControllerTable, event_qos_settings()));
  dds::Writer<msg::Plan> w_plan(pp, t_plan, dds::Qos(dds::QosProfile::Reliable, event_qos_settings()));
  spdlog::info("QoS {}: {}", t_att.name(), dds::to_string(dds::describe(dds::QosProfile::Reliable, stream)));

  StageCounters counters;
  auto& c_att = counters[t_att.name()];
  auto& c_tab = counters[t_tab.name()];
  auto& c_plan = counters[t_plan.name()];
  SequenceTracker seq_att, seq_tab;
  Stamper stamper;
  uint64_t level_wakes = 0, timer_wakes = 0, tables_rejected = 0;

  dds::WaitSet ws(pp);
  shutdown.attach(pp, ws, kShutdown);
  ws.attach(r_att, kAttentiveness);
  ws.attach(r_tab, kTables);

  auto publish = [&](const plan::Decision& d, int64_t origin_wall_ns) {
    msg::Plan p{};
    copy_bounded(p.vehicle_id, common.vehicle);
    p.stamp = stamper.next(clock.now_ns(), origin_wall_ns);
    p.level = static_cast<safescad_msg_Level>(d.level);
    p.wake = d.wake == plan::WakeReason::Timer ? safescad_msg_WAKE_TIMER : safescad_msg_WAKE_LEVEL_CHANGE;
    const Dimensions& dims = ctl.table().dims;
    p.combination = static_cast<uint16_t>(d.combination);
    p.alerts = combination_alerts(d.combination, dims);
    p.speed_level = static_cast<uint8_t>(combination_speed(d.combination, dims));
    copy_bounded(p.table_id, ctl.table().id);
    p.table_version = ctl.table().version;
    p.cause_seq = d.cause_seq;
    if (auto r = w_plan.write(p); r) {
      ++c_plan.sent;
    } else {
      ++c_plan.send_failures;
      spdlog::error("plan seq {} not sent: {}", p.stamp.seq, r.error().message);
    }
    (d.wake == plan::WakeReason::Timer ? timer_wakes : level_wakes)++;
    spdlog::debug("plan seq {} t={:.2f}s {} level {} -> combination {} (table v{})", p.stamp.seq,
                  ns_to_seconds(p.stamp.sim_ns), wake_name(d.wake), d.level, d.combination, p.table_version);
  };

  while (!shutdown.requested()) {
    int64_t timeout = 1'000'000'000;  // housekeeping wake-up at least once a second
    if (auto t = ctl.next_timer_ns()) timeout = std::clamp<int64_t>(clock.to_real_ns(*t - clock.now_ns()), 0, timeout);
    ws.wait(timeout);

    // Tables first: a table that arrived with a classification applies to that wake-up.
    r_tab.take_each([&](const msg::ControllerTable& m, const dds_sample_info_t& info) {
      ++c_tab.received;
      seq_tab.observe(info.publication_handle, m.stamp.seq, c_tab);
      auto t = from_message(m);
      Result<void> ok = t ? ctl.offer_table(std::move(*t)) : Result<void>(t.error());
      if (ok) {
        spdlog::info("controller table swapped: now {}", describe(ctl.table()));
      } else {
        ++c_tab.rejected;
        ++tables_rejected;
        spdlog::warn("controller table '{}' v{} rejected: {}; keeping {}", from_bounded(m.table_id), m.version,
                     ok.error().message, describe(ctl.table()));
      }
    }).value_or_throw();

    r_att.take_each([&](const msg::Attentiveness& a, const dds_sample_info_t& info) {
      ++c_att.received;
      seq_att.observe(info.publication_handle, a.stamp.seq, c_att);
      if (a.level < safescad_msg_LEVEL_ATTENTIVE || a.level > safescad_msg_LEVEL_UNKNOWN) {
        ++c_att.rejected;
        return;
      }
      if (auto d = ctl.on_level(static_cast<Level>(a.level), clock.now_ns(), a.stamp.seq))
        publish(*d, a.stamp.origin_wall_ns);
    }).value_or_throw();

    if (auto d = ctl.on_timer(clock.now_ns())) publish(*d, 0);

    const auto ev = r_att.take_events();
    c_att.deadline_missed += ev.deadline_missed;
    c_att.liveliness_changes += ev.liveliness_changes;
    if (ev.deadline_missed && c_att.deadline_missed == ev.deadline_missed)
      spdlog::warn("{}: deadline missed (upstream analyse silent?)", t_att.name());
    const auto evt = r_tab.take_events();
    c_tab.liveliness_changes += evt.liveliness_changes;
  }

  spdlog::info("stopping: {} plans ({} level-change, {} timer), {} table swaps, {} tables rejected", c_plan.sent,
               level_wakes, timer_wakes, ctl.swaps(), tables_rejected);
  nlohmann::json extra = {{"plans", {{"level_change", level_wakes}, {"timer", timer_wakes}}},
                          {"table_swaps", ctl.swaps()},
                          {"tables_rejected", tables_rejected},
                          {"active_table", {{"id", ctl.table().id}, {"version", ctl.table().version},
                                            {"sha256", ctl.table().sha256}}}};
  write_stats_file(common.stats_path, "plan", counters, extra);
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  ShutdownSignal shutdown;  // first: every later thread inherits the blocked signals
  CLI::App app{"safescad-plan: the planner stage of the Safe-SCAD loop. Wakes on attentiveness level changes and on a "
               "timer while the driver is not attentive, looks the next alert/speed combination up in the active "
               "controller table and publishes a Plan; swaps to newer valid tables received on the ControllerTable "
               "topic."};
  CommonOptions common;
  std::string table;
  add_common_options(app, common);
  app.add_option("--table", table, "controller table file (overrides table_file in the configuration)");
  CLI11_PARSE(app, argc, argv);
  try {
    validate_common_options(common);
    init_logging("plan", common.log_level);
    return run(common, table, shutdown);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-plan: %s\n", e.what());
    return 2;
  }
}
