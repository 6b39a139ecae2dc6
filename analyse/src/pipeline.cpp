#include "safescad/analyse/pipeline.hpp"

#include <algorithm>
#include <cstring>
#include <sstream>

#include <spdlog/spdlog.h>

#include "safescad/clock.hpp"
#include "safescad/result.hpp"

namespace safescad::analyse {

LoadedConfig load_config(ConfigReader& cfg, const AnalyserRegistry& registry, const std::string& analyser_override) {
  LoadedConfig out;
  StageSettings& s = out.stage;
  cfg.get("analyser", s.analyser);
  cfg.get("staleness_s", s.staleness_s, 1e-3, 3600.0);
  cfg.get("unknown_period_s", s.unknown_period_s, 1e-3, 3600.0);
  cfg.get("sensor_queue_depth", s.sensor_queue_depth, 1, 100000);
  cfg.get("reject_log_interval_s", s.reject_log_interval_s, 0.0, 86400.0);
  {
    ConfigReader w = cfg.section("window");
    w.get("length_s", s.window.length_s, 0.01, 600.0);
    w.get("perclos_closure", s.window.perclos_closure, 0.0, 1.0);
    w.get("reversal_gap_deg", s.window.reversal_gap_deg, 0.0, 180.0);
    w.get("beat_gap_s", s.window.beat_gap_s, 0.0, 60.0);
    w.finish();
  }
  for (const std::string& name : registry.names()) {
    ConfigReader sec = cfg.section(name);
    out.analysers.emplace(name, registry.configure(name)(sec));
    sec.finish();
  }
  cfg.finish();
  if (!analyser_override.empty()) {
    if (!registry.contains(analyser_override))
      throw StartupError("--analyser: unknown analyser '" + analyser_override + "' (known: " + registry.names_joined() +
                         ")");
    s.analyser = analyser_override;
  } else if (!registry.contains(s.analyser)) {
    throw StartupError("configuration " + cfg.where() + ": key 'analyser': unknown analyser '" + s.analyser +
                       "' (known: " + registry.names_joined() + ")");
  }
  try {
    validate(s, registry);
  } catch (const StartupError& e) {
    throw StartupError("configuration " + cfg.where() + ": " + e.what());
  }
  return out;
}

void validate(const StageSettings& s, const AnalyserRegistry& registry) {
  if (!registry.contains(s.analyser))
    throw StartupError("unknown analyser '" + s.analyser + "' (known: " + registry.names_joined() + ")");
  if (!(s.window.length_s > 0.0)) throw StartupError("window.length_s must be > 0");
  // Attentiveness is a periodic stream with a deadline: while the sensor is silent the
  // stage must still publish (UNKNOWN) often enough not to miss it.
  if (!(s.staleness_s > 0.0 && s.staleness_s < kStreamDeadlineJourneyS))
    throw StartupError("staleness_s = " + std::to_string(s.staleness_s) + " must be in (0, " +
                       std::to_string(kStreamDeadlineJourneyS) + ") journey s (the stream deadline)");
  if (!(s.unknown_period_s > 0.0 && s.unknown_period_s < kStreamDeadlineJourneyS))
    throw StartupError("unknown_period_s = " + std::to_string(s.unknown_period_s) + " must be in (0, " +
                       std::to_string(kStreamDeadlineJourneyS) + ") journey s (the stream deadline)");
  if (s.sensor_queue_depth < 1) throw StartupError("sensor_queue_depth must be >= 1");
}

std::string describe(const StageSettings& s) {
  std::ostringstream o;
  o << "analyser " << s.analyser << ", window " << s.window.length_s << " s (perclos > " << s.window.perclos_closure
    << ", reversal gap " << s.window.reversal_gap_deg << " deg, beat gap " << s.window.beat_gap_s << " s), staleness "
    << s.staleness_s << " s, unknown every " << s.unknown_period_s << " s, sensor queue " << s.sensor_queue_depth
    << ", reject log every " << s.reject_log_interval_s << " s";
  return o.str();
}

void LatencyHistogram::add(int64_t ns) noexcept {
  if (ns < 0) ns = 0;
  const size_t i = static_cast<size_t>(ns / kBucketNs);
  ++b_[i < kBuckets ? i : kBuckets];
  ++n_;
  sum_ += ns;
  if (ns > max_) max_ = ns;
}

void LatencyHistogram::merge(const LatencyHistogram& o) noexcept {
  for (size_t i = 0; i <= kBuckets; ++i) b_[i] += o.b_[i];
  n_ += o.n_;
  sum_ += o.sum_;
  if (o.max_ > max_) max_ = o.max_;
}

int64_t LatencyHistogram::quantile(double q) const noexcept {
  if (n_ == 0) return 0;
  const double target = q * static_cast<double>(n_);
  uint64_t acc = 0;
  for (size_t i = 0; i <= kBuckets; ++i) {
    acc += b_[i];
    if (static_cast<double>(acc) >= target && acc > 0)
      return i < kBuckets ? static_cast<int64_t>(i + 1) * kBucketNs : max_;
  }
  return max_;
}

nlohmann::json LatencyHistogram::to_json() const {
  return {
      {"count", n_}, {"mean_ns", mean()}, {"median_ns", quantile(0.5)}, {"p99_ns", quantile(0.99)}, {"max_ns", max_}};
}

nlohmann::json PipelineStats::to_json() const {
  nlohmann::json rf = nlohmann::json::object();
  for (int i = 0; i < kFieldCount; ++i)
    if (rejected_fields[static_cast<size_t>(i)])
      rf[std::string(field_name(static_cast<Field>(i)))] = rejected_fields[static_cast<size_t>(i)];
  nlohmann::json truth = nlohmann::json::object();
  uint64_t with_truth = 0, agree = 0;
  for (size_t i = 0; i < 4; ++i)
    for (size_t j = 0; j < 4; ++j) with_truth += truth_confusion[i][j], agree += i == j ? truth_confusion[i][j] : 0;
  if (with_truth) {
    truth["samples"] = with_truth;
    truth["accuracy"] = static_cast<double>(agree) / static_cast<double>(with_truth);
    truth["confusion_rows_true_A_S_I_U_cols_published"] = truth_confusion;
  }
  return {{"samples", samples},
          {"truth_agreement", truth},
          {"other_vehicle", other_vehicle},
          {"samples_with_rejects", samples_with_rejects},
          {"rejected_fields", rf},
          {"samples_without_valid", samples_without_valid},
          {"window_restarts", window_restarts},
          {"published", {{"A", published[0]}, {"S", published[1]}, {"I", published[2]}, {"unknown", published[3]}}},
          {"level_changes", level_changes},
          {"stale_unknowns", stale_unknowns},
          {"stale_episodes", stale_episodes},
          {"stale_episode_starts_s", stale_episode_starts_s},
          {"processing", processing.to_json()}};
}

Pipeline::Pipeline(const StageSettings& s, std::unique_ptr<Analyser> analyser, std::string vehicle_id, int64_t now_ns)
    : s_(s),
      analyser_(std::move(analyser)),
      vehicle_(std::move(vehicle_id)),
      model_version_(analyser_->model_version()),
      window_(s.window),
      staleness_ns_(seconds_to_ns(s.staleness_s)),
      unknown_period_ns_(seconds_to_ns(s.unknown_period_s)),
      // Before journey time 0 (the launcher starts stages ahead of the journey) no sample is
      // due, so staleness counts from the later of start-up and the journey's start.
      last_fresh_ns_(std::max<int64_t>(now_ns, 0)) {
  stats_.stale_episode_starts_s.reserve(PipelineStats::kMaxStaleStarts);  // enter_stale never allocates
}

msg::Attentiveness Pipeline::make(const Assessment& a, uint64_t source_seq, int64_t origin_wall_ns, int64_t now_ns,
                                  int64_t processing_ns) noexcept {
  msg::Attentiveness m{};
  copy_bounded(m.vehicle_id, vehicle_);
  m.stamp = stamper_.next(now_ns, origin_wall_ns);
  m.level = static_cast<safescad_msg_Level>(static_cast<int>(a.level));
  copy_bounded(m.analyser, analyser_->name());
  copy_bounded(m.model_version, model_version_);
  m.from_ground_truth = a.from_ground_truth;
  m.robust = a.robust;
  m.intention = a.intention;
  m.takeover_time_s = a.takeover_time_s;
  m.takeover_quality = a.takeover_quality;
  m.source_seq = source_seq;
  m.processing_ns = processing_ns;
  ++stats_.published[static_cast<size_t>(a.level)];
  if (have_published_ && a.level != last_level_) ++stats_.level_changes;
  have_published_ = true;
  last_level_ = a.level;
  if (a.level == Level::Unknown) last_unknown_ns_ = now_ns;
  return m;
}

void Pipeline::enter_stale(int64_t now_ns) noexcept {
  if (in_stale_) return;
  in_stale_ = true;
  ++stats_.stale_episodes;
  if (stats_.stale_episode_starts_s.size() < PipelineStats::kMaxStaleStarts)
    stats_.stale_episode_starts_s.push_back(ns_to_seconds(now_ns));
  spdlog::warn("no fresh valid sensor sample for more than {} s of journey time: publishing UNKNOWN", s_.staleness_s);
}

void Pipeline::log_rejects(const msg::SensorSample& s, uint32_t rejected) noexcept {
  const auto now = std::chrono::steady_clock::now();
  const auto interval = std::chrono::duration<double>(s_.reject_log_interval_s);
  const float vals[kFieldCount] = {
      s.gaze_x_deg,          s.gaze_y_deg, s.fixation_ms,  s.pupil_mm,      s.eye_closure, s.heart_rate_bpm, s.rr_ms,
      s.skin_conductance_us, s.speed_kmh,  s.steering_deg, s.lane_offset_m, s.throttle,    s.brake};
  for (int i = 0; i < kFieldCount; ++i) {
    if (!(rejected & (1u << i))) continue;
    auto& last = last_reject_log_[static_cast<size_t>(i)];
    if (last.time_since_epoch().count() != 0 && now - last < interval) {
      ++suppressed_[static_cast<size_t>(i)];
      continue;
    }
    const FieldRange r = field_range(static_cast<Field>(i));
    try {
      spdlog::warn("sensor sample seq {}: {} = {} is outside [{}, {}]; field ignored ({} similar suppressed)",
                   s.stamp.seq, field_name(static_cast<Field>(i)), vals[i], r.min, r.max,
                   suppressed_[static_cast<size_t>(i)]);
    } catch (...) {
    }
    suppressed_[static_cast<size_t>(i)] = 0;
    last = now;
  }
}

std::optional<msg::Attentiveness> Pipeline::on_sample(const msg::SensorSample& s, int64_t now_ns) noexcept {
  const auto t0 = std::chrono::steady_clock::now();
  if (strncmp(s.vehicle_id, vehicle_.c_str(), sizeof s.vehicle_id) != 0) {
    ++stats_.other_vehicle;
    return std::nullopt;
  }
  ++stats_.samples;
  last_seq_ = s.stamp.seq;
  const CleanSample c = sanitise(s);
  if (c.rejected) {
    ++stats_.samples_with_rejects;
    for (int i = 0; i < kFieldCount; ++i)
      if (c.rejected & (1u << i)) ++stats_.rejected_fields[static_cast<size_t>(i)];
    log_rejects(s, c.rejected);
  }
  const bool fresh = c.valid != 0 || s.truth_valid;
  if (fresh) {
    if (in_stale_) {
      in_stale_ = false;
      // After a short gap the window still describes the driver; after one longer than the
      // window, nothing the analyser remembers is current.
      const bool long_gap = now_ns - last_fresh_ns_ > seconds_to_ns(s_.window.length_s);
      if (long_gap) {
        window_.reset();
        analyser_->reset();
      }
      spdlog::info("sensor stream fresh again (seq {}){}", s.stamp.seq, long_gap ? "; window and analyser reset" : "");
    }
    last_fresh_ns_ = now_ns;
  } else {
    ++stats_.samples_without_valid;
  }
  Assessment a;  // UNKNOWN
  if (stale(now_ns)) {
    enter_stale(now_ns);
  } else {
    if (c.valid) window_.push(c);
    if (window_.restarts() != stats_.window_restarts) {
      // The source's journey time went back (a replay restarted): its old state is meaningless.
      stats_.window_restarts = window_.restarts();
      analyser_->reset();
      spdlog::info("sensor journey time went back (seq {}): window and analyser state reset", s.stamp.seq);
    }
    features_ = window_.features();
    a = analyser_->assess(features_, s);
  }
  const int64_t processing =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
  stats_.processing.add(processing);
  msg::Attentiveness m = make(a, s.stamp.seq, s.stamp.wall_ns, now_ns, processing);
  const int truth = raw_true_level(s);
  if (s.truth_valid && truth >= 0 && truth <= static_cast<int>(Level::Unknown))
    ++stats_.truth_confusion[static_cast<size_t>(truth)][static_cast<size_t>(a.level)];
  return m;
}

std::optional<msg::Attentiveness> Pipeline::on_tick(int64_t now_ns) noexcept {
  if (!stale(now_ns)) return std::nullopt;
  const bool first = !in_stale_;
  enter_stale(now_ns);
  if (!first && now_ns - last_unknown_ns_ < unknown_period_ns_) return std::nullopt;
  ++stats_.stale_unknowns;
  return make(Assessment{}, last_seq_, 0, now_ns, 0);
}

int64_t Pipeline::time_to_next_tick_ns(int64_t now_ns) const noexcept {
  const int64_t d = stale(now_ns) ? (in_stale_ ? last_unknown_ns_ + unknown_period_ns_ - now_ns : 0)
                                  : last_fresh_ns_ + staleness_ns_ + 1 - now_ns;
  return d > 0 ? d : 0;
}

}  // namespace safescad::analyse
