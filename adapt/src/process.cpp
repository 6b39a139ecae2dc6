#include "safescad/adapt/process.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/config.hpp"
#include "safescad/result.hpp"

namespace safescad::adapt {

AdaptProcessConfig load_adapt_config(const std::string& path) {
  AdaptProcessConfig c;
  auto r = ConfigReader::from_file(path);
  r.get("spec_file", c.spec_file);
  r.get("table_file", c.table_file);
  r.get("table_private_key", c.table_private_key);
  r.get("table_public_key", c.table_public_key);
  r.get("state_file", c.state_file);
  r.get("publish_interval_s", c.publish_interval_s, 0.001, 1e7);
  r.get("save_interval_s", c.save_interval_s, 0.001, 1e7);
  r.get("input_silence_s", c.input_silence_s, 0.001, 3600.0);
  r.get("report_settle_s", c.report_settle_s, 0.0, 600.0);
  r.get("check_interval_s", c.adapter.check_interval_s, 0.001, 1e7);
  {
    auto s = r.section("estimator");
    s.get("prior_weight_s", c.adapter.estimator.prior_weight_s, 1e-6, 1e9);
    s.get("credible_level", c.adapter.estimator.credible_level, 0.5, 0.999999);
    s.get("factor_prior_events", c.adapter.estimator.factor_prior_events, 0.0, 1e6);
    std::string speeds = "automatic";
    s.get("speeds", speeds);
    if (speeds == "automatic")
      c.adapter.estimator.speeds = SpeedPooling::automatic;
    else if (speeds == "separate")
      c.adapter.estimator.speeds = SpeedPooling::separate;
    else if (speeds == "pooled")
      c.adapter.estimator.speeds = SpeedPooling::pooled;
    else
      throw StartupError("configuration " + s.where() +
                         ": key 'speeds': expected automatic, separate or pooled, got '" + speeds + "'");
    s.finish();
  }
  {
    auto s = r.section("deviation");
    s.get("margin", c.adapter.deviation.margin, 1.0, 1e6);
    int min_events = static_cast<int>(c.adapter.deviation.min_events);
    s.get("min_events", min_events, 1, 1000000000);
    c.adapter.deviation.min_events = min_events;
    s.get("min_exposure_s", c.adapter.deviation.min_exposure_s, 1e-6, 1e12);
    s.finish();
  }
  {
    auto s = r.section("resynthesis");
    auto& z = c.adapter.resynth;
    s.get("population", z.population, 2, 100000);
    s.get("generations", z.generations, 1, 100000);
    int seed = static_cast<int>(z.seed);
    s.get("seed", seed, 0, std::numeric_limits<int>::max());
    z.seed = static_cast<uint64_t>(seed);
    s.get("threads", z.threads, 1, 64);
    s.get("local_steps", z.local_steps, 0, 1000);
    s.get("min_risk_improvement", z.min_risk_improvement, 0.0, 0.999999);
    s.get("max_nuisance_increase", z.max_nuisance_increase, 0.0, 1e6);
    s.get("max_progress_loss", z.max_progress_loss, 0.0, 0.999999);
    s.get("max_nuisance", z.choice.max_nuisance, 0.0, 1e300);
    s.get("min_progress", z.choice.min_progress, 0.0, 1e300);
    s.get("max_risk", z.choice.max_risk, 0.0, 1e300);
    s.finish();
  }
  r.finish();
  try {
    validate(c.adapter);
  } catch (const ConfigError& e) {
    throw StartupError("configuration " + (path.empty() ? std::string("<built-in defaults>") : path) + ": " + e.what());
  }
  return c;
}

ReportDebouncer::ReportDebouncer(Adapter& a, double settle_s) : a_(a), settle_(settle_s) {
  if (!std::isfinite(settle_s) || settle_s < 0)
    throw std::invalid_argument("report_settle_s must be finite and >= 0, got " + std::to_string(settle_s));
}

void ReportDebouncer::pass(const Event& e) {
  if (settle_ <= 0 || exact_) {
    forward(e);
  } else {
    held_.push_back(e);
  }
}

void ReportDebouncer::forward(const Event& e) {
  a_.observe(e.t, e.level, e.combination);
  last_fwd_ = e.t;
}

void ReportDebouncer::resolve() {
  // Every event of the chain is passed on at the level that settled: the first one counts
  // the one transition (or none, back to the settled level), the rest only split the
  // exposure by combination.
  const int final_level = chain_.back().level;
  for (const Event& e : chain_) pass({e.t, final_level, e.combination});
  if (final_level == settled_)
    ++cancelled_;
  else if (changes_ > 1)
    ++merged_;
  settled_ = final_level;
  chain_.clear();
  changes_ = 0;
}

void ReportDebouncer::release(double t) {
  now_ = std::max(now_, t);
  if (!chain_.empty() && t - last_change_ >= settle_) resolve();
  // The delay line: what the report says about [t - settle_s, t] may still change.
  size_t k = 0;
  for (; k < held_.size() && held_[k].t <= now_ - settle_; ++k) forward(held_[k]);
  held_.erase(held_.begin(), held_.begin() + static_cast<std::ptrdiff_t>(k));
}

double ReportDebouncer::settled_until(double t) const noexcept {
  if (settle_ <= 0 || exact_) return t;
  double until = t - settle_;
  if (!held_.empty()) until = std::min(until, held_.front().t);
  if (!chain_.empty()) until = std::min(until, chain_.front().t);
  return std::max(until, last_fwd_);
}

void ReportDebouncer::observe(double t, int level, int combination, bool exact) {
  if (exact) {
    // Ground truth: whatever is held is resolved and passed on now, then this at once.
    now_ = std::max(now_, t);
    if (!chain_.empty()) resolve();
    for (const Event& e : held_) forward(e);
    held_.clear();
    exact_ = true;
    forward({t, level, combination});
    settled_ = level;
    return;
  }
  exact_ = false;
  release(t);
  if (settle_ <= 0 || settled_ < 0 || (chain_.empty() && level == settled_)) {
    pass({t, level, combination});  // a start afresh or a combination change: nothing to settle
    settled_ = level;
    return;
  }
  const int current = chain_.empty() ? settled_ : chain_.back().level;
  if (level != current) {
    last_change_ = t;
    ++changes_;
  }
  chain_.push_back({t, level, combination});
}

void ReportDebouncer::interrupt(double t) {
  release(t);
  // Observation ends where the report is settled: at an unsettled chain's first change, and
  // never within the last settle_s (a change there may not have been reported yet; this is
  // what keeps the interruption an MRM causes, timed by the late report, from being an
  // informative censoring of the I episode).
  const double cut = settled_until(t);
  if (!chain_.empty()) ++dropped_;
  chain_.clear();
  changes_ = 0;
  for (const Event& e : held_)
    if (e.t <= cut) forward(e);
  held_.clear();
  a_.interrupt(std::max(cut, last_fwd_));
  settled_ = -1;
}

void InputTracker::interrupt(double t) {
  if (observing_) {
    deb_.interrupt(t);
    ++interruptions_;
  }
  observing_ = false;
}

void InputTracker::on_level(double t, int level, bool ground_truth) {
  t = clamp(t);
  deb_.release(t);
  if (level < 0 || level >= dims_.levels) {
    interrupt(t);
    level_ = -1;
    return;
  }
  if (!mrm_ && (!observing_ || level != level_)) {
    deb_.observe(t, level, combination_, ground_truth);
    observing_ = true;
  }
  level_ = level;
  ground_truth_ = ground_truth;
}

bool InputTracker::on_command(double t, uint32_t alerts, int speed_level, bool mrm) {
  if (speed_level < 0 || speed_level >= dims_.speeds || alerts >= (1u << dims_.alerts)) return false;
  t = clamp(t);
  deb_.release(t);
  mrm_ = mrm;
  if (mrm) {
    interrupt(t);
    return true;
  }
  const int c = combination_index(alerts, speed_level, dims_);
  const bool changed = c != combination_;
  combination_ = c;
  if (level_ >= 0 && (changed || !observing_)) {
    deb_.observe(t, level_, combination_, ground_truth_);
    observing_ = true;
  }
  return true;
}

void InputTracker::on_silence() {
  interrupt(last_t_);
  level_ = -1;
}

void TableCandidates::offer(const ControllerTable& t, bool ours) {
  tables_[{t.id, t.version}] = t;
  if (ours) ours_.insert({t.id, t.version});
}

std::optional<TableCandidates::Confirmed> TableCandidates::on_plan(const Key& k) {
  const auto it = tables_.find(k);
  if (it == tables_.end()) return std::nullopt;
  Confirmed c{it->second, ours_.count(k) != 0};
  for (auto t = tables_.begin(); t != tables_.end();) t = t->first.second <= k.second ? tables_.erase(t) : std::next(t);
  return c;
}

}  // namespace safescad::adapt
