#include "safescad/adapt/estimator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <boost/math/distributions/gamma.hpp>
#include <boost/math/distributions/poisson.hpp>

namespace safescad::adapt {
namespace {
std::string num(double x) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}
std::string short_num(double x) {
  char b[64];
  std::snprintf(b, sizeof b, "%.4g", x);
  return b;
}
}  // namespace

void validate(const EstimatorConfig& c) {
  if (!std::isfinite(c.prior_weight_s) || c.prior_weight_s <= 0)
    throw ConfigError("prior_weight_s must be finite and > 0 (seconds of equivalent exposure), got " +
                      num(c.prior_weight_s));
  if (!std::isfinite(c.credible_level) || c.credible_level <= 0 || c.credible_level >= 1)
    throw ConfigError("credible_level must be in (0, 1), got " + num(c.credible_level));
  if (!std::isfinite(c.factor_prior_events) || c.factor_prior_events < 0)
    throw ConfigError("factor_prior_events must be finite and >= 0, got " + num(c.factor_prior_events));
  if (c.speeds != SpeedPooling::automatic && c.speeds != SpeedPooling::separate && c.speeds != SpeedPooling::pooled)
    throw ConfigError("speeds must be automatic, separate or pooled, got " +
                      std::to_string(static_cast<int>(c.speeds)));
}

void validate(const DeviationConfig& c) {
  if (!std::isfinite(c.margin) || c.margin < 1)
    throw ConfigError("margin must be finite and >= 1, got " + num(c.margin));
  if (c.min_events < 1) throw ConfigError("min_events must be >= 1, got " + std::to_string(c.min_events));
  if (!std::isfinite(c.min_exposure_s) || c.min_exposure_s <= 0)
    throw ConfigError("min_exposure_s must be finite and > 0, got " + num(c.min_exposure_s));
}

double gamma_quantile(double shape, double rate, double q) {
  if (!(shape > 0) || !std::isfinite(shape))
    throw std::invalid_argument("gamma_quantile: shape must be > 0, got " + num(shape));
  if (!(rate > 0) || !std::isfinite(rate))
    throw std::invalid_argument("gamma_quantile: rate must be > 0, got " + num(rate));
  if (!(q > 0 && q < 1)) throw std::invalid_argument("gamma_quantile: q must be in (0, 1), got " + num(q));
  // Boost's default policy throws on domain errors and returns tiny values on underflow
  // (a shape near 0 puts almost all its mass at 0): both are what we want.
  const boost::math::gamma_distribution<double> g(shape, 1.0 / rate);
  return boost::math::quantile(g, q);
}

RateEstimator::RateEstimator(const synth::Spec& shipped, const EstimatorConfig& config)
    : shipped_(shipped), config_(config) {
  validate(config_);
  synth::validate_spec(shipped_);
  const auto& d = shipped_.dims;
  bool speed_free = true;
  for (int f = 0; f < d.levels; ++f)
    for (int t = 0; t < d.levels; ++t)
      for (int a = 0; a < shipped_.alert_sets(); ++a)
        for (int v = 1; v < d.speeds; ++v)
          if (shipped_.driver_rate(f, t, a * d.speeds + v) != shipped_.driver_rate(f, t, a * d.speeds))
            speed_free = false;
  pooled_ = config_.speeds == SpeedPooling::pooled || (config_.speeds == SpeedPooling::automatic && speed_free);
  speeds_cells_ = pooled_ ? 1 : d.speeds;
  n_.assign(static_cast<size_t>(d.levels * d.levels * shipped_.alert_sets() * speeds_cells_), 0);
  exposure_.assign(static_cast<size_t>(d.levels * shipped_.alert_sets() * speeds_cells_), 0.0);
}

size_t RateEstimator::cell(int from, int to, uint32_t alerts, int speed) const noexcept {
  const auto& d = shipped_.dims;
  return static_cast<size_t>(((from * d.levels + to) * shipped_.alert_sets() + static_cast<int>(alerts)) *
                                 speeds_cells_ +
                             (pooled_ ? 0 : speed));
}
size_t RateEstimator::exposure_cell(int from, int combination) const noexcept {
  const auto& d = shipped_.dims;
  const int a = combination / d.speeds, v = combination % d.speeds;
  return static_cast<size_t>((from * shipped_.alert_sets() + a) * speeds_cells_ + (pooled_ ? 0 : v));
}

void RateEstimator::advance(double t) {
  if (!std::isfinite(t)) throw std::invalid_argument("observation time must be finite, got " + num(t));
  if (!started_) return;
  if (t < last_t_) throw std::invalid_argument("observation time went backwards: " + num(t) + " after " + num(last_t_));
  exposure_[exposure_cell(level_, combination_)] += t - last_t_;
  total_ += t - last_t_;
  last_t_ = t;
}

void RateEstimator::interrupt(double t) {
  advance(t);
  started_ = false;
}

void RateEstimator::observe(double t, int level, int combination) {
  const auto& d = shipped_.dims;
  if (level < 0 || level >= d.levels)
    throw std::invalid_argument("level " + std::to_string(level) + " out of range 0.." + std::to_string(d.levels - 1));
  if (combination < 0 || combination >= d.combinations())
    throw std::invalid_argument("combination " + std::to_string(combination) + " out of range 0.." +
                                std::to_string(d.combinations() - 1));
  if (started_ && t < last_t_)
    throw std::invalid_argument("observation time went backwards: " + num(t) + " after " + num(last_t_));
  if (!started_ && !std::isfinite(t)) throw std::invalid_argument("observation time must be finite, got " + num(t));
  advance(t);
  if (started_ && level != level_) {
    ++n_[cell(level_, level, static_cast<uint32_t>(combination_ / d.speeds), combination_ % d.speeds)];
    ++changes_;
  }
  started_ = true;
  last_t_ = t;
  level_ = level;
  combination_ = combination;
}

EstimatorCounts RateEstimator::counts() const {
  EstimatorCounts c;
  c.pooled = pooled_;
  c.n = n_;
  c.exposure = exposure_;
  c.observed_seconds = total_;
  c.changes = changes_;
  return c;
}

void RateEstimator::restore(const EstimatorCounts& c) {
  if (c.pooled != pooled_)
    throw std::invalid_argument(std::string("counts are ") + (c.pooled ? "pooled" : "per speed") +
                                " but this estimator is " + (pooled_ ? "pooled" : "per speed"));
  if (c.n.size() != n_.size())
    throw std::invalid_argument("counts have " + std::to_string(c.n.size()) + " change cells, expected " +
                                std::to_string(n_.size()));
  if (c.exposure.size() != exposure_.size())
    throw std::invalid_argument("counts have " + std::to_string(c.exposure.size()) + " exposure cells, expected " +
                                std::to_string(exposure_.size()));
  long sum = 0;
  for (size_t i = 0; i < c.n.size(); ++i) {
    if (c.n[i] < 0)
      throw std::invalid_argument("change count " + std::to_string(i) + " is negative: " + std::to_string(c.n[i]));
    sum += c.n[i];
  }
  for (size_t i = 0; i < c.exposure.size(); ++i)
    if (!std::isfinite(c.exposure[i]) || c.exposure[i] < 0)
      throw std::invalid_argument("exposure " + std::to_string(i) + " must be finite and >= 0, got " +
                                  num(c.exposure[i]));
  if (!std::isfinite(c.observed_seconds) || c.observed_seconds < 0)
    throw std::invalid_argument("observed seconds must be finite and >= 0, got " + num(c.observed_seconds));
  if (c.changes != sum)
    throw std::invalid_argument("changes " + std::to_string(c.changes) + " is not the sum of the change counts " +
                                std::to_string(sum));
  n_ = c.n;
  exposure_ = c.exposure;
  total_ = c.observed_seconds;
  changes_ = c.changes;
  started_ = false;
}

RateEstimate RateEstimator::estimate(int from, int to, uint32_t alerts, int speed, bool interval) const {
  const auto& d = shipped_.dims;
  if (from < 0 || from >= d.levels || to < 0 || to >= d.levels || from == to)
    throw std::invalid_argument("no transition " + std::to_string(from) + " -> " + std::to_string(to));
  if (static_cast<int>(alerts) >= shipped_.alert_sets()) throw std::invalid_argument("alert bits out of range");
  if (!pooled_ && (speed < 0 || speed >= d.speeds)) throw std::invalid_argument("speed out of range");
  RateEstimate e;
  e.from = from;
  e.to = to;
  e.alerts = alerts;
  e.speed = pooled_ ? -1 : speed;
  e.n = n_[cell(from, to, alerts, speed)];
  const int a = static_cast<int>(alerts);
  if (pooled_) {
    double r = 0;
    for (int v = 0; v < d.speeds; ++v) r += shipped_.driver_rate(from, to, a * d.speeds + v);
    e.shipped = r / d.speeds;
    e.exposure = exposure_[static_cast<size_t>(from * shipped_.alert_sets() + a)];
  } else {
    e.shipped = shipped_.driver_rate(from, to, a * d.speeds + speed);
    e.exposure = exposure_[static_cast<size_t>((from * shipped_.alert_sets() + a) * speeds_cells_ + speed)];
  }
  const double w = config_.prior_weight_s;
  // A shipped rate of 0 would give an improper prior; the smallest positive prior keeps the
  // posterior proper (and the spec valid) while counting for nothing.
  const double a0 = std::max(w * e.shipped, 1e-300);
  e.shape = a0 + static_cast<double>(e.n);
  e.rate = w + e.exposure;
  e.mean = e.shape / e.rate;
  if (!interval) return e;
  const double tail = (1 - config_.credible_level) / 2;
  e.lower = gamma_quantile(e.shape, e.rate, tail);
  e.upper = gamma_quantile(e.shape, e.rate, 1 - tail);
  return e;
}

std::vector<RateEstimate> RateEstimator::estimates(bool intervals) const {
  std::vector<RateEstimate> out;
  const auto& d = shipped_.dims;
  for (int f = 0; f < d.levels; ++f)
    for (int t = 0; t < d.levels; ++t) {
      if (f == t) continue;
      for (int a = 0; a < shipped_.alert_sets(); ++a)
        for (int v = 0; v < speeds_cells_; ++v) out.push_back(estimate(f, t, static_cast<uint32_t>(a), v, intervals));
    }
  return out;
}

double RateEstimator::factor(int from, int to) const {
  const double k = config_.factor_prior_events;
  if (k <= 0) return 1;
  double n = 0, expected = 0;
  for (int a = 0; a < shipped_.alert_sets(); ++a)
    for (int v = 0; v < speeds_cells_; ++v) {
      const RateEstimate e = estimate(from, to, static_cast<uint32_t>(a), v, false);
      n += static_cast<double>(e.n);
      expected += e.shipped * e.exposure;
    }
  return (k + n) / (k + expected);
}

synth::Spec RateEstimator::estimated_spec(const std::string& suffix) const {
  synth::Spec s = shipped_;
  const auto& d = s.dims;
  s.id = shipped_.id + "+est" + suffix;
  s.description = "driver rates estimated online (posterior means) from " + short_num(total_) + " s and " +
                  std::to_string(changes_) + " level changes; prior: " + shipped_.id;
  for (int f = 0; f < d.levels; ++f)
    for (int t = 0; t < d.levels; ++t) {
      if (f == t) continue;
      const double theta = factor(f, t);
      for (int a = 0; a < s.alert_sets(); ++a) {
        for (int v = 0; v < d.speeds; ++v) {
          const RateEstimate e = estimate(f, t, static_cast<uint32_t>(a), v, false);
          const double w = config_.prior_weight_s;
          const double mean = (w * e.shipped * theta + static_cast<double>(e.n)) / (w + e.exposure);
          auto& x = s.driver[static_cast<size_t>(((f * d.levels + t) * s.alert_sets() + a) * d.speeds + v)];
          x = synth::number(mean > 0 ? mean : e.mean);
        }
      }
    }
  synth::validate_spec(s);
  return s;
}

std::string Deviation::describe(const synth::Spec& spec) const {
  const auto& c = cell;
  std::string alerts;
  for (int i = 0; i < spec.dims.alerts; ++i) alerts += alert_on(c.alerts, i, spec.dims) ? '1' : '0';
  std::string s = spec.level_names[static_cast<size_t>(c.from)] + "->" + spec.level_names[static_cast<size_t>(c.to)] +
                  " alerts " + alerts;
  if (c.speed >= 0) s += " speed " + spec.speed_names[static_cast<size_t>(c.speed)];
  s += ": n " + std::to_string(c.n) + " in " + short_num(c.exposure) + " s, estimate " + short_num(c.mean) + "/s [" +
       short_num(c.lower) + ", " + short_num(c.upper) + "] vs reference " + short_num(reference) + "/s (x" +
       short_num(ratio) + ")";
  return s;
}

std::vector<Deviation> deviations(const RateEstimator& est, const DeviationConfig& c, const synth::Spec* reference) {
  validate(c);
  const auto& d0 = est.shipped().dims;
  if (reference && !(reference->dims == d0))
    throw std::invalid_argument("reference spec " + reference->id + " has other dimensions");
  std::vector<Deviation> out;
  for (const RateEstimate& e0 : est.estimates(false)) {
    if (e0.n < c.min_events && e0.exposure < c.min_exposure_s) continue;
    const RateEstimate& e = e0;
    double r = e.shipped;
    if (reference) {
      r = 0;
      const int a = static_cast<int>(e.alerts);
      if (e.speed >= 0) {
        r = reference->driver_rate(e.from, e.to, a * d0.speeds + e.speed);
      } else {
        for (int v = 0; v < d0.speeds; ++v) r += reference->driver_rate(e.from, e.to, a * d0.speeds + v) / d0.speeds;
      }
    }
    // lower > r m  <=>  P(X <= r m) < tail, and upper < r / m  <=>  P(X > r / m) < tail:
    // the CDF is cheaper than the two quantiles and gives the same decision.
    const double tail = (1 - est.config().credible_level) / 2;
    const boost::math::gamma_distribution<double> g(e.shape, 1.0 / e.rate);
    // Too low needs the counts themselves too: P(N <= n) < tail for a Poisson count at the
    // band's edge r / m over this exposure. The prior's shape w r0 is tiny for a rare change
    // (0.04 for A->I), so its posterior alone calls a few quiet hours "too low": 0 events in
    // 10 h where 5 are expected (e^-5) flagged a matching driver (docs/adaptation.md).
    const bool high = boost::math::cdf(g, r * c.margin) < tail;
    const bool low = boost::math::cdf(boost::math::complement(g, r / c.margin)) < tail && r > 0 && e.exposure > 0 &&
                     boost::math::cdf(boost::math::poisson_distribution<double>(r / c.margin * e.exposure),
                                      static_cast<double>(e.n)) < tail;
    if (high || low) {
      Deviation d;
      d.cell = est.estimate(e.from, e.to, e.alerts, std::max(e.speed, 0));
      d.reference = r;
      d.ratio = r > 0 ? e.mean / r : std::numeric_limits<double>::infinity();
      out.push_back(d);
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const Deviation& a, const Deviation& b) {
    return std::abs(std::log(a.ratio)) > std::abs(std::log(b.ratio));
  });
  return out;
}

}  // namespace safescad::adapt
