// Online estimation of one driver's transition rates (docs/adaptation.md).
//
// The driver model is the spec's: a level change l -> l' happens at rate lambda[l -> l'](a, v)
// while alert combination a and speed v are on. Observing the level, the alerts and the speed
// over time gives, per cell (from, to, a[, v]), the number of changes n and the exposure E
// (seconds spent in `from` under that combination). With the shipped rate r0 as the prior
// mean, Gamma(a0 = w r0, b0 = w) (w: prior weight, seconds of equivalent exposure), the
// posterior is Gamma(a0 + n, b0 + E) (Poisson likelihood of a piecewise-constant-rate
// process); the estimate is its mean, the interval its equal-tailed credible interval.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "safescad/synth/spec.hpp"

namespace safescad::adapt {

/// A configuration value out of range; the message names the key and the value.
class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Whether rates are estimated per speed level.
enum class SpeedPooling {
  automatic,  ///< pool speeds exactly when the shipped rates do not depend on speed
  separate,   ///< one cell per (from, to, alerts, speed)
  pooled,     ///< one cell per (from, to, alerts); the estimate is used at every speed
};

struct EstimatorConfig {
  double prior_weight_s = 300;   ///< w: the prior counts as this many seconds of exposure (> 0)
  double credible_level = 0.99;  ///< two-sided credible interval level, in (0, 1)
  SpeedPooling speeds = SpeedPooling::automatic;
  /// estimated_spec() only (the re-synthesis input; intervals and the deviation test keep the
  /// plain per-cell posterior): scale each cell's prior mean by its transition's factor
  /// theta(from, to) = (k + sum n) / (k + sum r0 E) over all its alert/speed cells (a Gamma(k,
  /// k) prior on the factor, k = factor_prior_events). A driver 3x faster into I in the
  /// combinations seen is then presumed 3x faster in those not yet seen, instead of being
  /// presumed the shipped driver there. 0: off (prior means are the shipped rates).
  double factor_prior_events = 5;
};
/// Throws ConfigError naming the key ("prior_weight_s", ...) and the value.
void validate(const EstimatorConfig& c);

/// The q-quantile of Gamma(shape, rate) (Boost.Math), q in (0, 1), shape and rate > 0.
double gamma_quantile(double shape, double rate, double q);

/// One cell's data and posterior.
struct RateEstimate {
  int from = 0, to = 0;
  uint32_t alerts = 0;          ///< alert bit pattern (a1 most significant)
  int speed = -1;               ///< -1: pooled over speeds
  long n = 0;                   ///< observed changes from -> to in this cell
  double exposure = 0;          ///< seconds spent in `from` under this cell's combination(s)
  double shipped = 0;           ///< the shipped rate r0 (1/s)
  double shape = 0, rate = 0;   ///< posterior Gamma(shape, rate)
  double mean = 0;              ///< posterior mean (1/s)
  double lower = 0, upper = 0;  ///< credible interval at the configured level (1/s)
};

/// The estimator's data, for persisting it (safescad-adapt's state file): the counts per
/// cell and the exposure per (from, alerts[, speed]) in the estimator's internal order.
struct EstimatorCounts {
  bool pooled = false;
  std::vector<long> n;
  std::vector<double> exposure;
  double observed_seconds = 0;
  long changes = 0;
};

class RateEstimator {
 public:
  /// `shipped` supplies the dimensions and the prior means (its driver rates). Throws
  /// ConfigError for a bad configuration.
  RateEstimator(const synth::Spec& shipped, const EstimatorConfig& config = {});

  /// The observed state from time `t` on: attentiveness level and alert/speed combination
  /// (index(a, v) of default-instance.md). The previous state is taken to have held since
  /// the previous observation: its duration is added to the exposure, and a changed level
  /// counts as one change from the previous level under the previous combination (the
  /// alerts that were on when the driver changed). Time must not go backwards; levels and
  /// combinations must be in range (std::invalid_argument otherwise).
  void observe(double t, int level, int combination);
  /// Accrues exposure up to `t` without a new state (e.g. before reading estimates).
  void advance(double t);
  /// Observation stops at `t` (end of a journey, lost input): exposure accrues up to t, and
  /// the next observe() starts afresh (no change counted across the gap, no exposure for it).
  void interrupt(double t);

  /// The data so far (the current observation's open interval is not included: advance()
  /// or interrupt() first to count it).
  EstimatorCounts counts() const;
  /// Replaces the data with `c` (a restart); observation restarts with the next observe().
  /// Throws std::invalid_argument naming what does not fit (pooling, sizes, negative or
  /// non-finite values) and leaves the estimator unchanged then.
  void restore(const EstimatorCounts& c);

  bool pooled() const noexcept { return pooled_; }
  const EstimatorConfig& config() const noexcept { return config_; }
  const synth::Spec& shipped() const noexcept { return shipped_; }
  double observed_seconds() const noexcept { return total_; }
  long observed_changes() const noexcept { return changes_; }

  /// The estimate of one cell; `speed` is ignored when pooled. interval = false: lower and
  /// upper are left 0 (saves two quantiles).
  RateEstimate estimate(int from, int to, uint32_t alerts, int speed, bool interval = true) const;
  /// Every cell (from != to), ordered by from, to, alerts, speed.
  std::vector<RateEstimate> estimates(bool intervals = true) const;
  /// Pooled factor theta(from, to) of the cells' rates over the shipped ones (1 without data).
  double factor(int from, int to) const;
  /// The shipped spec with every driver rate replaced by its posterior mean (prior mean
  /// scaled by factor(), see factor_prior_events), id `<shipped id>+est<suffix>` (the
  /// re-synthesis input).
  synth::Spec estimated_spec(const std::string& suffix) const;

 private:
  size_t cell(int from, int to, uint32_t alerts, int speed) const noexcept;
  size_t exposure_cell(int from, int combination) const noexcept;
  synth::Spec shipped_;
  EstimatorConfig config_;
  bool pooled_ = false;
  int speeds_cells_ = 1;          // speed cells: 1 when pooled, q otherwise
  std::vector<long> n_;           // [((from * n + to) * 2^m + a) * speeds_cells + v]
  std::vector<double> exposure_;  // [(from * 2^m + a) * speeds_cells + v]
  bool started_ = false;
  double last_t_ = 0;
  int level_ = 0, combination_ = 0;
  double total_ = 0;
  long changes_ = 0;
};

struct DeviationConfig {
  /// A cell deviates when its credible interval lies entirely outside [r0 / margin, r0 *
  /// margin]. margin = 1 is the plain "r0 outside the interval" test; larger margins keep a
  /// driver who matches the shipped rates from being flagged by the repeated looks of an
  /// online test (see docs/adaptation.md). >= 1.
  double margin = 1.5;
  long min_events = 20;           ///< minimum evidence: n >= min_events ...
  double min_exposure_s = 36000;  ///< ... or E >= min_exposure_s (10 h in the from-level and combination)
};
void validate(const DeviationConfig& c);

struct Deviation {
  RateEstimate cell;
  double reference = 0;  ///< the rate tested against (shipped, or the reference spec's)
  double ratio = 0;      ///< posterior mean / reference rate
  std::string describe(const synth::Spec& spec) const;
};
/// The deviating cells (the test of DeviationConfig), largest |log ratio| first. The
/// reference rates are the shipped ones, or `reference`'s (same dimensions) when given: the
/// rates the running table was last synthesised or confirmed for.
std::vector<Deviation> deviations(const RateEstimator& est, const DeviationConfig& c,
                                  const synth::Spec* reference = nullptr);

}  // namespace safescad::adapt
