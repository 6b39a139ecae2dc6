// The per-driver tail of a validation run (issue 17, "serve every driver"): per journey the
// share of classifications two levels off (A read I or unknown, I read A; the planner reads
// unknown as I), and over the journeys the distribution of that share and of the nuisance,
// with the tail ratio (the 95th percentile journey's nuisance over the median's). The goals
// (docs/dnn.md): no journey more than 10 % two levels off, tail ratio at most 3, pooled
// accuracy at least 95 %.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/validate/confusion.hpp"
#include "safescad/validate/loop.hpp"

namespace safescad::validation {

/// Share of c's classifications with |true - reported| = 2 (unknown counted as I); 0 for none.
double two_levels_off_share(const Confusion& c) noexcept;

/// Quantile q in [0, 1] of x by linear interpolation between order statistics (type 7);
/// NaN for an empty x.
double quantile(std::vector<double> x, double q);

struct TailGoals {
  double max_two_off_share = 0.10;  // per journey
  double max_tail_ratio = 3.0;      // nuisance p95 / median
  double min_accuracy = 0.95;       // pooled over the journeys
};

struct TailMetrics {
  size_t journeys = 0;
  double accuracy = 0;  // pooled: classifications equal to the true level (unknown is never equal)
  double two_off_median = 0, two_off_p95 = 0, two_off_max = 0;
  size_t journeys_over_two_off = 0;  // journeys above goals.max_two_off_share
  double nuisance_median = 0, nuisance_p95 = 0, nuisance_max = 0;
  double tail_ratio = 0;        // nuisance_p95 / nuisance_median (infinite for a zero median and a positive p95)
  std::vector<double> two_off;  // per journey, in journey order
  TailGoals goals;
  bool two_off_ok() const noexcept { return journeys_over_two_off == 0; }
  bool tail_ok() const noexcept { return tail_ratio <= goals.max_tail_ratio; }
  bool accuracy_ok() const noexcept { return accuracy >= goals.min_accuracy; }
  bool all_ok() const noexcept { return two_off_ok() && tail_ok() && accuracy_ok(); }
  std::string line() const;  // one text line for the report
  nlohmann::json to_json() const;
};

/// Throws std::invalid_argument for no journeys.
TailMetrics tail_metrics(const std::vector<JourneyResult>& journeys, const TailGoals& goals = {});

}  // namespace safescad::validation
