// The adaptation node (docs/adaptation.md): Attentiveness + ActuatorCommand (+ Plan,
// ControllerTable) in; RateEstimate and, when the swap rule accepts a re-synthesised table,
// a signed ControllerTable out (the planner verifies and hot-swaps it).
#include "safescad/adapt/node.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>
#include <optional>
#include <vector>

#include "safescad/adapt/adapter.hpp"
#include "safescad/adapt/process.hpp"
#include "safescad/config.hpp"
#include "safescad/stage.hpp"
#include "safescad/synth/spec.hpp"
#include "safescad/table_message.hpp"
#include "safescad/table_signature.hpp"
#include "safescad/table_trust.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

namespace safescad::adapt {
namespace {
enum Tag : intptr_t { kShutdown = 1, kAttentiveness, kCommands, kTables, kPlans };

std::string describe(const ControllerTable& t) {
  return "'" + t.id + "' v" + std::to_string(t.version) + " (sha256 " + t.sha256.substr(0, 12) + ")";
}

}  // namespace

int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown) {
  AdaptProcessConfig cfg = load_adapt_config(common.config_path);
  if (!o.table_file.empty()) cfg.table_file = o.table_file;
  if (!o.state_file.empty()) cfg.state_file = o.state_file;
  const std::string spec_path = cfg.spec_file.empty() ? synth::default_spec_path() : cfg.spec_file;
  if (const std::string why = unreadable_reason(spec_path); !why.empty())
    throw StartupError("spec_file " + spec_path + ": " + why);
  synth::Spec shipped;
  try {
    shipped = synth::load_spec_file(spec_path);
  } catch (const std::exception& e) {
    throw StartupError(std::string("spec_file: ") + e.what());
  }
  if (shipped.perception)
    spdlog::warn("spec {} has a perception model; the estimate is of the reported level's rates", shipped.id);

  const TableTrust trust(cfg.table_public_key);
  ControllerTable running;
  std::string running_from;
  if (cfg.table_file.empty()) {
    running = default_table();
    running_from = "built-in";
  } else {
    auto t = trust.load(cfg.table_file);
    if (!t) throw StartupError("table_file: " + t.error().message);
    running = std::move(*t);
    running_from = cfg.table_file;
  }
  if (auto v = validate_for(running, shipped.dims); !v)
    throw StartupError("table_file " + running_from + " does not fit spec " + shipped.id + ": " + v.error().message);

  // The state file: counts, reference rates and the running table of the previous run.
  std::optional<AdaptState> saved;
  if (!cfg.state_file.empty()) saved = load_state_file(cfg.state_file, shipped);
  if (saved && saved->running && saved->running->version > running.version) {
    running = *saved->running;
    running_from = cfg.state_file;
  }

  // The signing key is tried once now, so a bad key stops the start, not the first swap.
  std::string signer = "none: adapted tables are published unsigned";
  if (!cfg.table_private_key.empty()) {
    if (const std::string why = unreadable_reason(cfg.table_private_key); !why.empty())
      throw StartupError("table_private_key " + cfg.table_private_key + ": " + why);
    auto probe = signing::sign(running, cfg.table_private_key);
    if (!probe) throw StartupError("table_private_key " + cfg.table_private_key + ": " + probe.error().message);
    signer = "key-id " + probe->key_id;
  }

  Adapter adapter(shipped, running, cfg.adapter);
  uint64_t tables_published = 0;
  if (saved) {
    try {
      adapter.restore(saved->counts, saved->reference, saved->resyntheses);
    } catch (const std::exception& e) {
      throw StartupError("state file " + cfg.state_file + ": " + e.what() +
                         " (refusing to start; it is left as it is: repair it, or move it away to start afresh)");
    }
    tables_published = saved->tables_published;
    spdlog::info("state restored from {}: {:.0f} s observed, {} level changes, reference {}, {} re-synthesis(es)",
                 cfg.state_file, saved->counts.observed_seconds, saved->counts.changes, saved->reference.id,
                 saved->resyntheses);
  }
  const auto& ac = cfg.adapter;
  spdlog::info(
      "effective configuration: spec {} ({}) table {} from {} signing {} table_public_key='{}' (key-id {}) "
      "state_file='{}' publish_interval_s={} save_interval_s={} input_silence_s={} report_settle_s={} "
      "check_interval_s={} prior_weight_s={} "
      "credible_level={} speeds={} factor_prior_events={} margin={} min_events={} min_exposure_s={} "
      "search {}x{} seed {} threads {} local_steps {} min_risk_improvement={} max_nuisance_increase={} "
      "max_progress_loss={}",
      shipped.id, spec_path, describe(running), running_from, signer, trust.public_key(), trust.key_description(),
      cfg.state_file, cfg.publish_interval_s, cfg.save_interval_s, cfg.input_silence_s, cfg.report_settle_s,
      ac.check_interval_s, ac.estimator.prior_weight_s, ac.estimator.credible_level,
      adapter.estimator().pooled() ? "pooled" : "separate", ac.estimator.factor_prior_events, ac.deviation.margin,
      ac.deviation.min_events, ac.deviation.min_exposure_s, ac.resynth.population, ac.resynth.generations,
      ac.resynth.seed, ac.resynth.threads, ac.resynth.local_steps, ac.resynth.min_risk_improvement,
      ac.resynth.max_nuisance_increase, ac.resynth.max_progress_loss);
  if (cfg.table_private_key.empty())
    spdlog::warn(
        "table_private_key is not set: adapted tables are published unsigned (a planner with "
        "table_public_key refuses them)");

  const ScaledClock clock = make_clock(common);
  const double silence_s = effective_silence_s(cfg.input_silence_s, common.time_scale);
  dds::Participant pp(common.domain);
  dds::Topic<msg::Attentiveness> t_att(pp);
  dds::Topic<msg::ActuatorCommand> t_cmd(pp);
  dds::Topic<msg::ControllerTable> t_tab(pp);
  dds::Topic<msg::RateEstimate> t_est(pp);
  dds::Topic<msg::Plan> t_plan(pp);
  // A deep reader history: a stall of this loop (a slow disk while the state file is
  // written) must not overwrite classifications before they are taken (8192 samples: 8 s
  // at 1000x with 1 Hz samples, 13 min at 1x and 10 Hz). A gap that still happens
  // interrupts the observation (below).
  dds::QosSettings stream = stream_qos_settings(common.time_scale);
  stream.depth = 8192;
  dds::Reader<msg::Attentiveness> r_att(pp, t_att, dds::Qos(dds::TopicTraits<msg::Attentiveness>::profile, stream));
  dds::Reader<msg::ActuatorCommand> r_cmd(
      pp, t_cmd, dds::Qos(dds::TopicTraits<msg::ActuatorCommand>::profile, event_qos_settings()));
  dds::Reader<msg::ControllerTable> r_tab(
      pp, t_tab, dds::Qos(dds::TopicTraits<msg::ControllerTable>::profile, event_qos_settings()));
  // Plans say which table the planner runs (table_id, table_version): a table becomes the
  // running one here only once a plan carries it, so a table the planner refused (bad
  // signature, wrong key) is never taken for the running one.
  dds::Reader<msg::Plan> r_plan(pp, t_plan, dds::Qos(dds::TopicTraits<msg::Plan>::profile, event_qos_settings()));
  dds::Writer<msg::ControllerTable> w_tab(
      pp, t_tab, dds::Qos(dds::TopicTraits<msg::ControllerTable>::profile, event_qos_settings()));
  dds::Writer<msg::RateEstimate> w_est(pp, t_est,
                                       dds::Qos(dds::TopicTraits<msg::RateEstimate>::profile, event_qos_settings()));
  spdlog::info("QoS {}: {}", t_est.name(),
               dds::to_string(dds::describe(dds::TopicTraits<msg::RateEstimate>::profile, event_qos_settings())));

  StageCounters counters;
  auto& c_att = counters[t_att.name()];
  auto& c_cmd = counters[t_cmd.name()];
  auto& c_tab = counters[t_tab.name()];
  auto& c_est = counters[t_est.name()];
  auto& c_plan = counters[t_plan.name()];
  SequenceTracker seq_att, seq_cmd, seq_tab, seq_plan;
  WriteAccount est_account(t_est.name(), c_est), tab_account(t_tab.name(), c_tab);
  ReaderHealth att_health(t_att.name(), c_att);
  ReadAccount read_att(t_att.name(), c_att), read_cmd(t_cmd.name(), c_cmd), read_tab(t_tab.name(), c_tab),
      read_plan(t_plan.name(), c_plan);
  Stamper est_stamper, tab_stamper;
  InputTracker input(adapter, shipped.dims, cfg.report_settle_s);
  uint64_t deviations = 0, resyntheses = 0, swaps = 0, keeps = 0, cancelled = 0, tables_adopted = 0,
           tables_confirmed = 0, state_saves = 0;
  size_t logged = 0;
  bool publish_now = false;
  double last_att_t = -1;  // journey time of the newest Attentiveness sample
  bool silent = true;
  // The table most recently published here stays alive: the message points into it.
  std::unique_ptr<TableMessage> table_msg;
  TableCandidates candidates;
  TableCandidates::Key unknown_logged{"", 0};

  auto save_state = [&] {
    if (cfg.state_file.empty()) return;
    AdaptState s;
    s.spec_id = shipped.id;
    s.counts = adapter.estimator().counts();
    s.reference = adapter.reference();
    s.resyntheses = adapter.resyntheses();
    s.running = adapter.running();
    s.tables_published = tables_published;
    try {
      save_state_file(s, cfg.state_file);
      ++state_saves;
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
    }
  };
  auto log_adapter = [&] {
    const auto& log = adapter.log();
    for (; logged < log.size(); ++logged) {
      const LogEntry& e = log[logged];
      if (e.what == "deviation") {
        ++deviations;
        publish_now = true;  // observers see the flagged cells at once
      } else if (e.what == "resynthesis")
        ++resyntheses;
      else if (e.what == "swap")
        ++swaps;
      else if (e.what == "keep")
        ++keeps;
      else if (e.what == "cancelled")
        ++cancelled;
      if (e.what == "resynthesis")
        spdlog::info("[{:.0f} s] {}: {}", e.t, e.what, e.reason);
      else
        spdlog::warn("[{:.0f} s] {}: {}", e.t, e.what, e.reason);
    }
  };
  auto publish_estimate = [&] {
    const RateEstimator& est = adapter.estimator();
    const auto dev = safescad::adapt::deviations(est, cfg.adapter.deviation, &adapter.reference());
    std::vector<RateEstimate> cells = est.estimates(true);
    std::vector<msg::RateCell> out(std::min<size_t>(cells.size(), 256));
    for (size_t i = 0; i < out.size(); ++i) {
      const RateEstimate& e = cells[i];
      msg::RateCell& c = out[i];
      c.from_level = static_cast<uint8_t>(e.from);
      c.to_level = static_cast<uint8_t>(e.to);
      c.alerts = e.alerts;
      c.speed = static_cast<int16_t>(e.speed);
      c.n = e.n;
      c.exposure_s = e.exposure;
      c.shipped = e.shipped;
      c.mean = e.mean;
      c.lower = e.lower;
      c.upper = e.upper;
      c.deviating = std::any_of(dev.begin(), dev.end(), [&](const Deviation& d) {
        return d.cell.from == e.from && d.cell.to == e.to && d.cell.alerts == e.alerts && d.cell.speed == e.speed;
      });
    }
    if (cells.size() > out.size()) spdlog::warn("{} cells, only the first 256 published", cells.size());
    msg::RateEstimate m{};
    copy_bounded(m.vehicle_id, common.vehicle);
    m.stamp = est_stamper.next(clock.now_ns());
    copy_bounded(m.spec_id, shipped.id);
    copy_bounded(m.reference_id, adapter.reference().id);
    copy_bounded(m.table_id, adapter.running().id);
    m.table_version = adapter.running().version;
    m.observed_seconds = est.observed_seconds();
    m.changes = est.observed_changes();
    m.credible_level = cfg.adapter.estimator.credible_level;
    m.resyntheses = static_cast<uint32_t>(adapter.resyntheses());
    m.swaps = static_cast<uint32_t>(tables_published);
    m.cells._buffer = out.data();
    m.cells._length = m.cells._maximum = static_cast<uint32_t>(out.size());
    m.cells._release = false;
    write_counted(w_est, m, est_account);
    spdlog::debug("estimate seq {}: {:.0f} s observed, {} changes, {} deviating cell(s)", m.stamp.seq,
                  m.observed_seconds, m.changes, dev.size());
  };
  auto publish_table = [&](const ControllerTable& t) {
    std::vector<unsigned char> sig;
    std::string key_id;
    if (!cfg.table_private_key.empty()) {
      auto s = signing::sign(t, cfg.table_private_key);
      if (!s) {
        spdlog::error("cannot sign table {}: {}; not published", describe(t), s.error().message);
        return false;
      }
      sig = s->signature;
      key_id = s->key_id;
    }
    auto m = std::make_unique<TableMessage>();
    to_message(t, common.vehicle, tab_stamper.next(clock.now_ns()), *m, sig, key_id);
    if (!write_counted(w_tab, m->m, tab_account)) return false;
    table_msg = std::move(m);
    candidates.offer(t, true);
    ++tables_published;
    spdlog::warn("published adapted table {} for spec {}{}", describe(t), t.spec_id,
                 key_id.empty() ? std::string(" (unsigned)") : " (signed, key-id " + key_id + ")");
    return true;
  };

  dds::WaitSet ws(pp);
  shutdown.attach(pp, ws, kShutdown);
  ws.attach(r_att, kAttentiveness);
  ws.attach(r_cmd, kCommands);
  ws.attach(r_tab, kTables);
  ws.attach(r_plan, kPlans);

  double next_publish = clock.now_s() + cfg.publish_interval_s;
  double next_save = clock.now_s() + cfg.save_interval_s;
  struct Sample {
    double t;
    bool level;
    int value;
    uint32_t alerts;
    int speed;
    bool mrm;
    bool after_gap;  // classifications were lost just before this one
    bool exact;      // the simulator's ground truth (oracle): not debounced
  };
  std::map<uint64_t, uint64_t> last_att_seq;  // per analyser writer
  uint64_t gaps = 0;
  std::vector<Sample> batch;
  while (!shutdown.requested()) {
    // Polled every journey second (at most 1 s of wall time apart).
    ws.wait(std::clamp<int64_t>(clock.to_real_ns(1'000'000'000), 1'000'000, 1'000'000'000));
    const double now = clock.now_s();

    // Tables on the topic: a newer one (an operator's, or the planner's own history) becomes
    // the running table the next search starts from.
    take_counted(r_tab, read_tab, [&](const msg::ControllerTable& m, const dds_sample_info_t& info) {
      ++c_tab.received;
      seq_tab.observe(r_tab.writer_id(info), m.stamp.seq, c_tab);
      auto t = from_message(m);
      Result<void> ok = t ? validate_for(*t, shipped.dims) : Result<void>(t.error());
      if (ok && candidates.known({t->id, t->version}, adapter.running().version)) return;
      if (ok)
        if (auto v = trust.verify(*t, m); !v) ok = v.error();
      if (!ok) {
        ++c_tab.rejected;
        spdlog::warn("table '{}' v{} on the topic ignored: {}", from_bounded(m.table_id), m.version,
                     ok.error().message);
        return;
      }
      spdlog::info("table {} seen on the topic; it becomes the running table once a plan carries it", describe(*t));
      candidates.offer(*t, false);
    });
    take_counted(r_plan, read_plan, [&](const msg::Plan& p, const dds_sample_info_t& info) {
      ++c_plan.received;
      seq_plan.observe(r_plan.writer_id(info), p.stamp.seq, c_plan);
      const TableCandidates::Key k{from_bounded(p.table_id), p.table_version};
      if (k.first == adapter.running().id && k.second == adapter.running().version) return;
      const auto confirmed = candidates.on_plan(k);
      if (!confirmed) {
        if (k != unknown_logged)
          spdlog::warn(
              "the planner runs table '{}' v{}, which this process has not seen; the search keeps starting "
              "from {}",
              k.first, k.second, describe(adapter.running()));
        unknown_logged = k;
        return;
      }
      spdlog::info("the planner runs {} (plan seq {}): now the running table{}", describe(confirmed->table),
                   p.stamp.seq, confirmed->ours ? "" : " (not published by this process)");
      adapter.replace_running(input.fed_until(), confirmed->table);
      confirmed->ours ? ++tables_confirmed : ++tables_adopted;
      save_state();
    });

    batch.clear();
    take_counted(r_att, read_att, [&](const msg::Attentiveness& a, const dds_sample_info_t& info) {
      ++c_att.received;
      seq_att.observe(r_att.writer_id(info), a.stamp.seq, c_att);
      if (a.level < safescad_msg_LEVEL_ATTENTIVE || a.level > safescad_msg_LEVEL_UNKNOWN) {
        ++c_att.rejected;
        return;
      }
      const int level = a.level == safescad_msg_LEVEL_UNKNOWN ? -1 : static_cast<int>(a.level);
      uint64_t& last = last_att_seq[r_att.writer_id(info)];
      const bool gap = last != 0 && a.stamp.seq > last + 1;
      last = std::max(last, static_cast<uint64_t>(a.stamp.seq));
      batch.push_back(
          {ns_to_seconds(a.stamp.sim_ns), true, level, 0, 0, false, gap, static_cast<bool>(a.from_ground_truth)});
    });
    take_counted(r_cmd, read_cmd, [&](const msg::ActuatorCommand& c, const dds_sample_info_t& info) {
      ++c_cmd.received;
      seq_cmd.observe(r_cmd.writer_id(info), c.stamp.seq, c_cmd);
      batch.push_back(
          {ns_to_seconds(c.stamp.sim_ns), false, 0, c.alerts, c.speed_level, static_cast<bool>(c.mrm), false, false});
    });
    std::stable_sort(batch.begin(), batch.end(), [](const Sample& a, const Sample& b) { return a.t < b.t; });
    for (const Sample& s : batch) {
      if (s.level) {
        if (silent && last_att_t >= 0) spdlog::info("classifications flowing again at {:.1f} s", s.t);
        silent = false;
        last_att_t = std::max(last_att_t, s.t);
        if (s.after_gap) {
          // What the driver did while the lost samples were sent is unknown.
          if (++gaps <= 10 && input.observing())
            spdlog::warn("classifications lost before {:.1f} s: observation interrupted at {:.1f} s", s.t,
                         input.fed_until());
          input.on_silence();
        }
        input.on_level(s.t, s.value, s.exact);
      } else if (!input.on_command(s.t, s.alerts, s.speed, s.mrm)) {
        ++c_cmd.rejected;
        spdlog::error("command at {:.1f} s rejected: alerts {}, speed level {} outside the spec's dimensions", s.t,
                      s.alerts, s.speed);
      }
    }
    if (!silent && last_att_t >= 0 && now - last_att_t > silence_s) {
      spdlog::warn("no classification for {:.1f} journey s: observation interrupted at {:.1f} s", now - last_att_t,
                   last_att_t);
      input.on_silence();
      silent = true;
    }

    // Exposure accrues only up to the newest sample: a gap in the input is not observation.
    if (auto t = adapter.poll(input.fed_until())) {
      log_adapter();
      publish_table(*t);  // running here once a plan carries it
      save_state();
    }
    log_adapter();
    if (now >= next_publish || publish_now) {
      publish_now = false;
      publish_estimate();
      next_publish = now + cfg.publish_interval_s;
    }
    if (now >= next_save) {
      save_state();
      next_save = now + cfg.save_interval_s;
    }
    take_health(r_att, att_health);
    (void)r_cmd.take_events();
    (void)r_tab.take_events();
    (void)r_plan.take_events();
  }

  // A search still running is cancelled and joined by the adapter's destructor.
  if (input.observing()) input.on_silence();
  save_state();
  const RateEstimator& est = adapter.estimator();
  spdlog::info(
      "stopping: {:.0f} s observed, {} level changes, {} deviation(s), {} re-synthesis(es), {} swap(s), {} "
      "keep(s), {} table(s) published",
      est.observed_seconds(), est.observed_changes(), deviations, resyntheses, swaps, keeps, tables_published);
  nlohmann::json extra = {
      {"observed_seconds", est.observed_seconds()},
      {"changes", est.observed_changes()},
      {"deviations", deviations},
      {"resyntheses", resyntheses},
      {"swaps", swaps},
      {"keeps", keeps},
      {"cancelled", cancelled},
      {"tables_published", tables_published},
      {"tables_confirmed", tables_confirmed},
      {"tables_adopted", tables_adopted},
      {"estimates_published", c_est.sent},
      {"interruptions", input.interruptions()},
      {"input_gaps", gaps},
      {"report_chains_merged", input.debouncer().merged()},
      {"report_chains_cancelled", input.debouncer().cancelled()},
      {"report_chains_dropped", input.debouncer().dropped()},
      {"state_saves", state_saves},
      {"reference", adapter.reference().id},
      {"running_table",
       {{"id", adapter.running().id}, {"version", adapter.running().version}, {"sha256", adapter.running().sha256}}}};
  write_stats_file(common.stats_path, "adapt", counters, extra);
  log_counters(counters);
  return 0;
}
}  // namespace safescad::adapt
