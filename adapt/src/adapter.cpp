#include "safescad/adapt/adapter.hpp"

#include <cmath>
#include <cstdio>

namespace safescad::adapt {

void validate(const AdapterConfig& c) {
  validate(c.estimator);
  validate(c.deviation);
  validate(c.resynth);
  if (!std::isfinite(c.check_interval_s) || c.check_interval_s <= 0)
    throw ConfigError("check_interval_s must be finite and > 0, got " + std::to_string(c.check_interval_s));
}

Adapter::Adapter(const synth::Spec& shipped, ControllerTable running, const AdapterConfig& config)
    : config_(config), est_(shipped, config.estimator), running_(std::move(running)), reference_(shipped) {
  validate(config_);
  if (!(running_.dims == shipped.dims))
    throw std::invalid_argument("running table " + running_.id + " does not fit spec " + shipped.id);
}

Adapter::~Adapter() = default;

void Adapter::restore(const EstimatorCounts& counts, const synth::Spec& reference, int resyntheses) {
  if (bg_) throw std::invalid_argument("cannot restore while a re-synthesis runs");
  if (!(reference.dims == est_.shipped().dims))
    throw std::invalid_argument("reference spec " + reference.id + " has other dimensions");
  if (resyntheses < 0)
    throw std::invalid_argument("re-synthesis count must be >= 0, got " + std::to_string(resyntheses));
  synth::validate_spec(reference);
  est_.restore(counts);
  reference_ = reference;
  resyntheses_ = resyntheses;
}

void Adapter::replace_running(double now, const ControllerTable& t) {
  if (!(t.dims == est_.shipped().dims))
    throw std::invalid_argument("table " + t.id + " does not fit spec " + est_.shipped().id);
  if (bg_) {
    bg_.reset();  // cancels and joins
    log_.push_back(
        {now, "cancelled",
         "running table replaced by " + t.id + " v" + std::to_string(t.version) + " during the re-synthesis"});
  }
  running_ = t;
}

std::optional<ControllerTable> Adapter::finish(double t, Outcome o) {
  bg_.reset();
  outcome_ = o;
  if (o.cancelled) {
    log_.push_back({t, "cancelled", o.reason});
    return std::nullopt;
  }
  // Accepted or not, the running table has now been judged under this estimate.
  reference_ = pending_;
  if (!o.accepted) {
    log_.push_back({t, "keep", o.reason});
    return std::nullopt;
  }
  log_.push_back({t, "swap", o.reason});
  return o.table;
}

std::optional<ControllerTable> Adapter::poll(double t) {
  est_.advance(t);
  if (bg_) {
    if (auto o = bg_->poll()) return finish(t, std::move(*o));
    return std::nullopt;
  }
  if (t < next_check_) return std::nullopt;
  next_check_ = t + config_.check_interval_s;
  auto dev = deviations(est_, config_.deviation, &reference_);
  if (dev.empty()) return std::nullopt;
  std::string why = std::to_string(dev.size()) + " transition(s) deviate from " + reference_.id + ":";
  for (const auto& d : dev) why += " " + d.describe(reference_) + ";";
  log_.push_back({t, "deviation", why});
  last_ = std::move(dev);
  pending_ = est_.estimated_spec(std::to_string(++resyntheses_));
  log_.push_back({t, "resynthesis", "searching under " + pending_.id + " (" + pending_.description + ")"});
  if (config_.synchronous) {
    Outcome o;
    try {
      o = resynthesise(pending_, running_, config_.resynth);
    } catch (const std::exception& e) {
      o.reason = std::string("re-synthesis failed: ") + e.what() + "; running table kept";
    }
    return finish(t, std::move(o));
  }
  bg_ = std::make_unique<BackgroundResynthesis>(pending_, running_, config_.resynth);
  return std::nullopt;
}

}  // namespace safescad::adapt
