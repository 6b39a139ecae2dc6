#include "safescad/dashboard/observer.hpp"

#include <bit>
#include <cmath>

#include <spdlog/spdlog.h>

#include "safescad/table_message.hpp"

namespace safescad::dashboard {

namespace {
constexpr const char* kTopicNames[kTopicCount] = {
    "safescad_SensorSample",    "safescad_Attentiveness",   "safescad_Plan",
    "safescad_ActuatorCommand", "safescad_ControllerTable", "safescad_RateEstimate"};
constexpr const char* kTopicWriters[kTopicCount] = {"monitor", "analyse",          "plan",
                                                    "execute", "operator / adapt", "adapt"};
constexpr const char* kSeriesNames[kSeriesCount] = {"level", "truth", "command", "plan", "objectives"};

// The default instance's reward rates (reference/default-instance.md), the same the
// simulator accrues: nuisance by the alert bits a1a2, risk by the true level and speed.
constexpr double kNuisance[4] = {0.0, 2.0, 1.0, 4.0};
constexpr double kRisk[3][2] = {{0.0, 0.0}, {1.0, 0.3}, {8.0, 2.0}};

double journey_s(const msg::Stamp& s) { return static_cast<double>(s.sim_ns) * 1e-9; }
int level_int(safescad_msg_Level l) { return l >= 0 && l <= 3 ? static_cast<int>(l) : 3; }
const char* level_str(int l) { return level_name(static_cast<Level>(l >= 0 && l <= 3 ? l : 3)); }
const char* wake_str(int w) {
  switch (w) {
    case 0:
      return "start";
    case 1:
      return "level change";
    case 2:
      return "timer";
    case 3:
      return "stop";
  }
  return "?";
}
const char* optical_str(int o) {
  switch (o) {
    case 0:
      return "off";
    case 1:
      return "info";
    case 2:
      return "warning";
    case 3:
      return "take-over";
  }
  return "?";
}
nlohmann::json objectives_json(const std::optional<Objectives>& o) {
  if (!o) return nullptr;
  return {{"nuisance", o->nuisance}, {"progress", o->progress}, {"risk", o->risk}};
}
}  // namespace

const char* topic_name(Topic t) noexcept { return kTopicNames[static_cast<int>(t)]; }
const char* topic_writer(Topic t) noexcept { return kTopicWriters[static_cast<int>(t)]; }

Observer::Observer(ObserverOptions o) : o_(std::move(o)) {
  reader_health_.reserve(kTopicCount);
  for (int i = 0; i < kTopicCount; ++i)
    reader_health_.emplace_back(kTopicNames[i], reader_counters_[static_cast<size_t>(i)]);
}

Observer::Vehicle* Observer::vehicle(const char* id, size_t n) noexcept {
  try {
    std::string key(id, strnlen(id, n));
    auto it = vehicles_.find(key);
    if (it != vehicles_.end()) return &it->second;
    if (vehicles_.size() >= o_.max_vehicles) {
      if (dropped_vehicles_++ == 0)
        spdlog::warn("more than {} vehicles: '{}' and later ones are not tracked", o_.max_vehicles, key);
      return nullptr;
    }
    spdlog::info("new vehicle '{}'", key);
    return &vehicles_[key];
  } catch (...) {
    return nullptr;
  }
}

void Observer::append(Vehicle& v, Series s, nlohmann::json point) {
  auto& d = v.series[static_cast<size_t>(s)];
  d.points.push_back(std::move(point));
  while (d.points.size() > o_.max_points) {
    d.points.pop_front();
    ++d.base;
  }
}

#define SAFESCAD_OBSERVE(TOPIC, MSG, WRITER)                                     \
  std::lock_guard lk(mu_);                                                       \
  ++reader_counters_[static_cast<size_t>(TOPIC)].received;                       \
  Vehicle* vp = vehicle(MSG.vehicle_id, sizeof MSG.vehicle_id);                  \
  if (!vp) return;                                                               \
  Vehicle& v = *vp;                                                              \
  auto& c = v.counters[static_cast<size_t>(TOPIC)];                              \
  ++c.received;                                                                  \
  v.seq[static_cast<size_t>(TOPIC)].observe(WRITER, MSG.stamp.seq, c);           \
  const double t = journey_s(MSG.stamp);                                         \
  if (t > v.now_t) v.now_t = o_.journey_s > 0 ? std::min(t, o_.journey_s) : t;   \
  v.last_wall_ns = MSG.stamp.wall_ns;                                            \
  if (v.oldest_unsent_wall_ns == 0) v.oldest_unsent_wall_ns = MSG.stamp.wall_ns; \
  ++v.revision;                                                                  \
  ++revision_;

void Observer::on_sample(const msg::SensorSample& s, uint64_t writer) noexcept {
  try {
    SAFESCAD_OBSERVE(Topic::Sensor, s, writer)
    // Accrue the segment since the previous sample at the previous sample's state (the
    // simulator's journey account does the same per step).
    const double until = o_.journey_s > 0 ? std::min(t, o_.journey_s) : t;
    if (v.prev_sample_t && until > *v.prev_sample_t && v.sample) {
      const double dt = until - *v.prev_sample_t;
      const uint32_t alerts = v.cmd ? v.cmd->alerts & 3u : 0u;
      const int speed = v.cmd ? (v.cmd->speed_level ? 1 : 0) : 0;
      v.acc_t += dt;
      v.nuisance += kNuisance[alerts] * dt;
      v.progress_km += static_cast<double>(v.sample->speed_kmh) * dt / 3600.0;
      if (v.sample->truth_valid && v.last_truth >= 0 && v.last_truth < 3) v.risk += kRisk[v.last_truth][speed] * dt;
    }
    v.prev_sample_t = t;
    // (a step's tolerance: journey times are whole nanoseconds, steps are decimal seconds)
    if (!v.objectives_point_t || until - *v.objectives_point_t >= o_.objectives_step_s * (1 - 1e-6)) {
      v.objectives_point_t = until;
      append(v, Series::Objectives, nlohmann::json::array({until, v.nuisance, v.progress_km, v.risk}));
    }
    if (after_end(t)) return;  // counted on its topic; the journey's state is that at its end
    v.sample = s;
    if (s.truth_valid) {
      const int l = level_int(s.true_level);
      if (l != v.last_truth) {
        v.last_truth = l;
        append(v, Series::Truth, nlohmann::json::array({t, l}));
      }
    }
  } catch (...) {
  }
}

void Observer::on_attentiveness(const msg::Attentiveness& a, uint64_t writer) noexcept {
  try {
    SAFESCAD_OBSERVE(Topic::Attentiveness, a, writer)
    if (after_end(t)) return;
    const int l = level_int(a.level);
    if (l != v.last_level) {
      v.last_level = l;
      v.level_since_t = t;
      append(v, Series::Level, nlohmann::json::array({t, l}));
    }
    v.att = a;
  } catch (...) {
  }
}

void Observer::on_plan(const msg::Plan& p, uint64_t writer) noexcept {
  try {
    SAFESCAD_OBSERVE(Topic::Plan, p, writer)
    if (after_end(t)) return;
    v.plan = p;
    v.plan_t = t;
    append(v, Series::Plan, nlohmann::json::array({t, p.combination, static_cast<int>(p.wake), level_int(p.level)}));
  } catch (...) {
  }
}

void Observer::on_command(const msg::ActuatorCommand& cmd, uint64_t writer) noexcept {
  try {
    SAFESCAD_OBSERVE(Topic::Command, cmd, writer)
    if (after_end(t)) return;  // as execute counts: nothing raised after the journey's end
    const uint32_t before = v.cmd ? v.cmd->alerts : 0u;
    v.alerts_raised += static_cast<uint64_t>(std::popcount(cmd.alerts & ~before));
    const bool td_before = v.cmd && v.cmd->transition_demand, mrm_before = v.cmd && v.cmd->mrm;
    if (cmd.transition_demand && !td_before) {
      ++v.transition_demands;
      v.td_since_t = t;
    }
    if (!cmd.transition_demand) v.td_since_t.reset();
    if (cmd.mrm && !mrm_before) {
      ++v.mrms;
      v.mrm_since_t = t;
    }
    if (!cmd.mrm) v.mrm_since_t.reset();
    v.cmd = cmd;
    v.cmd_t = t;
    append(
        v, Series::Command,
        nlohmann::json::array({t, cmd.speed_setpoint_kmh, cmd.alerts, cmd.transition_demand ? 1 : 0, cmd.mrm ? 1 : 0}));
  } catch (...) {
  }
}

void Observer::on_table(const msg::ControllerTable& m, uint64_t writer) noexcept {
  try {
    SAFESCAD_OBSERVE(Topic::Table, m, writer)
    auto table = from_message(m);
    if (!table) {
      ++c.rejected;
      spdlog::warn("unreadable table on {}: {}", kTopicNames[static_cast<int>(Topic::Table)], table.error().message);
      return;
    }
    auto sig = signature_of(m);
    TableSeen seen{std::move(*table), sig ? (sig->bytes.empty() ? std::string() : sig->key_id) : std::string(), true,
                   t};
    for (auto& e : v.tables)
      if (e.table.id == seen.table.id && e.table.version == seen.table.version) {
        e = std::move(seen);
        return;
      }
    v.tables.push_back(std::move(seen));
    if (v.tables.size() > 32) v.tables.erase(v.tables.begin());
  } catch (...) {
  }
}

void Observer::on_estimate(const msg::RateEstimate& e, uint64_t writer) noexcept {
  try {
    SAFESCAD_OBSERVE(Topic::Estimate, e, writer)
    nlohmann::json j = {{"t", t},
                        {"spec_id", from_bounded(e.spec_id)},
                        {"reference_id", from_bounded(e.reference_id)},
                        {"table_id", from_bounded(e.table_id)},
                        {"table_version", e.table_version},
                        {"observed_s", e.observed_seconds},
                        {"changes", e.changes},
                        {"credible_level", e.credible_level},
                        {"resyntheses", e.resyntheses},
                        {"swaps", e.swaps}};
    auto& cells = j["cells"] = nlohmann::json::array();
    const uint32_t n = e.cells._buffer ? e.cells._length : 0;
    for (uint32_t i = 0; i < n && i < 256; ++i) {
      const msg::RateCell& r = e.cells._buffer[i];
      cells.push_back({{"from", level_str(r.from_level)},
                       {"to", level_str(r.to_level)},
                       {"alerts", r.alerts},
                       {"speed", r.speed},
                       {"n", r.n},
                       {"exposure_s", r.exposure_s},
                       {"shipped", r.shipped},
                       {"mean", r.mean},
                       {"lower", r.lower},
                       {"upper", r.upper},
                       {"deviating", static_cast<bool>(r.deviating)}});
    }
    v.estimate = std::move(j);
  } catch (...) {
  }
}
#undef SAFESCAD_OBSERVE

void Observer::on_events(Topic t, const dds::ReaderEvents& ev) noexcept {
  std::lock_guard lk(mu_);
  const auto i = static_cast<size_t>(t);
  const uint64_t before = reader_counters_[i].deadline_missed + reader_counters_[i].liveliness_changes;
  reader_health_[i].update(ev);
  reader_last_[i] = ev;
  if (reader_counters_[i].deadline_missed + reader_counters_[i].liveliness_changes != before) ++revision_;
}

uint64_t Observer::revision() const {
  std::lock_guard lk(mu_);
  return revision_;
}

const Observer::TableSeen* Observer::find_table(const Vehicle& v, const std::string& id, uint32_t version) const {
  for (const auto& e : v.tables)
    if (e.table.id == id && e.table.version == version) return &e;
  return nullptr;
}

nlohmann::json Observer::vehicle_json(const std::string& id, const Vehicle& v) const {
  nlohmann::json j = {
      {"id", id}, {"t", v.now_t}, {"ended", o_.journey_s > 0 && v.now_t >= o_.journey_s}, {"wall_ns", v.last_wall_ns}};
  if (v.att)
    j["level"] = {{"value", level_str(v.last_level)},
                  {"since_t", v.level_since_t},
                  {"analyser", from_bounded(v.att->analyser)},
                  {"model_version", from_bounded(v.att->model_version)},
                  {"robust", static_cast<bool>(v.att->robust)}};
  else
    j["level"] = nullptr;
  j["truth"] = v.last_truth >= 0 ? nlohmann::json(level_str(v.last_truth)) : nlohmann::json(nullptr);
  j["speed_kmh"] = v.sample ? nlohmann::json(v.sample->speed_kmh) : nlohmann::json(nullptr);
  if (v.cmd)
    j["command"] = {{"t", v.cmd_t},
                    {"alerts", v.cmd->alerts},
                    {"acoustic", static_cast<bool>(v.cmd->acoustic)},
                    {"haptic", static_cast<bool>(v.cmd->haptic)},
                    {"optical", optical_str(v.cmd->optical)},
                    {"speed_level", v.cmd->speed_level},
                    {"setpoint_kmh", v.cmd->speed_setpoint_kmh},
                    {"transition_demand", static_cast<bool>(v.cmd->transition_demand)},
                    {"mrm", static_cast<bool>(v.cmd->mrm)}};
  else
    j["command"] = nullptr;

  // The active table is the one the newest plan names; its objectives come from the topic
  // (the ControllerTable it arrived on), else from a table known to the dashboard.
  nlohmann::json active = nullptr;
  std::optional<Objectives> predicted;
  if (v.plan) {
    const std::string tid = from_bounded(v.plan->table_id);
    active = {{"id", tid}, {"version", v.plan->table_version}};
    j["plan"] = {{"t", v.plan_t},
                 {"level", level_str(level_int(v.plan->level))},
                 {"wake", wake_str(static_cast<int>(v.plan->wake))},
                 {"combination", v.plan->combination},
                 {"alerts", v.plan->alerts},
                 {"speed_level", v.plan->speed_level},
                 {"table_id", tid},
                 {"table_version", v.plan->table_version}};
    const ControllerTable* t = nullptr;
    if (const TableSeen* s = find_table(v, tid, v.plan->table_version)) {
      t = &s->table;
      active["source"] = "topic";
      active["key_id"] = s->key_id.empty() ? nlohmann::json(nullptr) : nlohmann::json(s->key_id);
    } else {
      for (const auto& k : o_.known_tables)
        if (k.id == tid && k.version == v.plan->table_version) t = &k;
      active["source"] = t ? "known file or built-in" : "unknown";
      active["key_id"] = nullptr;
    }
    if (t) {
      active["sha256"] = t->sha256;
      active["spec_id"] = t->spec_id;
      active["objectives"] = objectives_json(t->objectives);
      active["options"] = t->options;
      active["dimensions"] = {{"levels", t->dims.levels}, {"alerts", t->dims.alerts}, {"speeds", t->dims.speeds}};
      predicted = t->objectives;
    }
  } else {
    j["plan"] = nullptr;
  }
  j["active_table"] = active;
  auto& tables = j["tables"] = nlohmann::json::array();
  for (const auto& e : v.tables)
    tables.push_back({{"id", e.table.id},
                      {"version", e.table.version},
                      {"key_id", e.key_id.empty() ? nlohmann::json(nullptr) : nlohmann::json(e.key_id)},
                      {"objectives", objectives_json(e.table.objectives)},
                      {"seen_t", e.seen_t},
                      {"active", v.plan && e.table.id == from_bounded(v.plan->table_id) &&
                                     e.table.version == v.plan->table_version}});

  nlohmann::json to = {{"window_s", o_.takeover_window_s},
                       {"transition_demand", v.td_since_t.has_value()},
                       {"td_since_t", v.td_since_t ? nlohmann::json(*v.td_since_t) : nlohmann::json(nullptr)},
                       {"mrm", v.mrm_since_t.has_value()},
                       {"mrm_since_t", v.mrm_since_t ? nlohmann::json(*v.mrm_since_t) : nlohmann::json(nullptr)}};
  if (v.last_level == static_cast<int>(Level::Inattentive)) {
    to["inattentive_since_t"] = v.level_since_t;
    to["remaining_s"] = std::max(0.0, o_.takeover_window_s - (v.now_t - v.level_since_t));
  } else {
    to["inattentive_since_t"] = nullptr;
    to["remaining_s"] = nullptr;
  }
  j["takeover"] = to;
  j["counts"] = {{"samples", v.counters[0].received},
                 {"attentiveness", v.counters[1].received},
                 {"plans", v.counters[2].received},
                 {"commands", v.counters[3].received},
                 {"alerts_raised", v.alerts_raised},
                 {"transition_demands", v.transition_demands},
                 {"mrms", v.mrms}};
  nlohmann::json obj = {{"t", v.acc_t},
                        {"horizon_s", o_.horizon_s},
                        {"accrued", {{"nuisance", v.nuisance}, {"progress", v.progress_km}, {"risk", v.risk}}}};
  if (predicted && o_.horizon_s > 0) {
    const double f = v.acc_t / o_.horizon_s;
    obj["predicted"] = {
        {"nuisance", predicted->nuisance * f}, {"progress", predicted->progress * f}, {"risk", predicted->risk * f}};
  } else {
    obj["predicted"] = nullptr;
  }
  j["objectives"] = obj;
  j["estimate"] = v.estimate ? *v.estimate : nlohmann::json(nullptr);
  auto& h = j["health"] = nlohmann::json::object();
  for (int i = 0; i < kTopicCount; ++i) {
    const auto& c = v.counters[static_cast<size_t>(i)];
    h[kTopicNames[i]] = {{"writer", kTopicWriters[i]},
                         {"received", c.received},
                         {"lost", c.lost},
                         {"duplicates", c.duplicates},
                         {"rejected", c.rejected}};
  }
  return j;
}

nlohmann::json Observer::health_json() const {
  nlohmann::json h = nlohmann::json::object();
  for (int i = 0; i < kTopicCount; ++i) {
    const auto& c = reader_counters_[static_cast<size_t>(i)];
    const auto& e = reader_last_[static_cast<size_t>(i)];
    h[kTopicNames[i]] = {{"writer", kTopicWriters[i]},
                         {"received", c.received},
                         {"deadline_missed", c.deadline_missed},
                         {"deadline_episodes", c.deadline_episodes},
                         {"liveliness_changes", c.liveliness_changes},
                         {"writers_alive", e.writers_alive},
                         {"matched", e.matched},
                         {"silent", reader_health_[static_cast<size_t>(i)].silent()}};
  }
  return h;
}

nlohmann::json Observer::snapshot(Cursor* cursor) const {
  std::lock_guard lk(mu_);
  return snapshot_locked(cursor);
}

nlohmann::json Observer::delta(Cursor& cursor) const {
  std::lock_guard lk(mu_);
  return delta_locked(cursor);
}

nlohmann::json Observer::delta_and_snapshot(Cursor& cursor, nlohmann::json& snap) const {
  std::lock_guard lk(mu_);
  nlohmann::json d = delta_locked(cursor);
  snap = snapshot_locked(nullptr);
  return d;
}

nlohmann::json Observer::snapshot_locked(Cursor* cursor) const {
  nlohmann::json j = {
      {"type", "snapshot"},
      {"config",
       {{"takeover_window_s", o_.takeover_window_s}, {"horizon_s", o_.horizon_s}, {"journey_s", o_.journey_s}}},
      {"dropped_vehicles", dropped_vehicles_}};
  auto& vs = j["vehicles"] = nlohmann::json::object();
  for (const auto& [id, v] : vehicles_) {
    nlohmann::json vj = vehicle_json(id, v);
    auto& series = vj["series"] = nlohmann::json::object();
    auto& dropped = vj["series_dropped"] = nlohmann::json::object();  // oldest points no longer kept
    for (int s = 0; s < kSeriesCount; ++s) {
      auto& arr = series[kSeriesNames[s]] = nlohmann::json::array();
      for (const auto& p : v.series[static_cast<size_t>(s)].points) arr.push_back(p);
      dropped[kSeriesNames[s]] = v.series[static_cast<size_t>(s)].base;
    }
    vs[id] = std::move(vj);
    if (cursor) {
      auto& c = (*cursor)[id];
      c.revision = v.revision;
      for (int s = 0; s < kSeriesCount; ++s) c.end[static_cast<size_t>(s)] = v.series[static_cast<size_t>(s)].end();
    }
  }
  j["health"] = health_json();
  return j;
}

nlohmann::json Observer::delta_locked(Cursor& cursor) const {
  nlohmann::json vs = nlohmann::json::object();
  for (const auto& [id, v] : vehicles_) {
    auto& c = cursor[id];
    if (c.revision == v.revision) continue;
    nlohmann::json vj = vehicle_json(id, v);
    auto& app = vj["append"] = nlohmann::json::object();
    for (int s = 0; s < kSeriesCount; ++s) {
      const auto& d = v.series[static_cast<size_t>(s)];
      auto& arr = app[kSeriesNames[s]] = nlohmann::json::array();
      for (uint64_t k = std::max(c.end[static_cast<size_t>(s)], d.base); k < d.end(); ++k)
        arr.push_back(d.points[static_cast<size_t>(k - d.base)]);
      c.end[static_cast<size_t>(s)] = d.end();
    }
    c.revision = v.revision;
    // The oldest sample in this delta has waited longest: the page's worst-case latency.
    vj["oldest_wall_ns"] = v.oldest_unsent_wall_ns;
    v.oldest_unsent_wall_ns = 0;
    vs[id] = std::move(vj);
  }
  nlohmann::json j = {{"type", "delta"}, {"vehicles", std::move(vs)}};
  j["health"] = health_json();
  return j;
}

}  // namespace safescad::dashboard
