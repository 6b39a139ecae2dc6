#include "safescad/validate/tail.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace safescad::validation {

double two_levels_off_share(const Confusion& c) noexcept {
  const uint64_t n = c.total();
  if (n == 0) return 0.0;
  uint64_t off = 0;
  for (int v = 0; v < c.speeds(); ++v) off += c.count(v, 0, 2) + c.count(v, 0, 3) + c.count(v, 2, 0);
  return static_cast<double>(off) / static_cast<double>(n);
}

double quantile(std::vector<double> x, double q) {
  if (x.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(x.begin(), x.end());
  const double h = std::clamp(q, 0.0, 1.0) * static_cast<double>(x.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(h));
  if (i + 1 >= x.size()) return x.back();
  return x[i] + (h - static_cast<double>(i)) * (x[i + 1] - x[i]);
}

TailMetrics tail_metrics(const std::vector<JourneyResult>& journeys, const TailGoals& goals) {
  if (journeys.empty()) throw std::invalid_argument("tail metrics need at least one journey");
  TailMetrics m;
  m.goals = goals;
  m.journeys = journeys.size();
  Confusion all(journeys.front().confusion.speeds());
  std::vector<double> two, nui;
  for (const auto& j : journeys) {
    all.merge(j.confusion);
    const double s = two_levels_off_share(j.confusion);
    two.push_back(s);
    m.journeys_over_two_off += s > goals.max_two_off_share;
    nui.push_back(j.nuisance);
  }
  m.two_off = two;
  m.accuracy = all.total() ? all.accuracy() : 0.0;
  m.two_off_median = quantile(two, 0.5);
  m.two_off_p95 = quantile(two, 0.95);
  m.two_off_max = quantile(two, 1.0);
  m.nuisance_median = quantile(nui, 0.5);
  m.nuisance_p95 = quantile(nui, 0.95);
  m.nuisance_max = quantile(nui, 1.0);
  m.tail_ratio = m.nuisance_median > 0 ? m.nuisance_p95 / m.nuisance_median
                                       : (m.nuisance_p95 > 0 ? std::numeric_limits<double>::infinity() : 1.0);
  return m;
}

std::string TailMetrics::line() const {
  char b[512];
  std::snprintf(b, sizeof b,
                "per-driver tail: accuracy %.1f %% (goal >= %.0f %%: %s); two levels off per journey median %.2f %% "
                "p95 %.2f %% max %.2f %%, %zu of %zu journeys above %.0f %% (%s); nuisance median %.1f p95 %.1f max "
                "%.1f, tail ratio p95/median %.2f (goal <= %.1f: %s)\n",
                100 * accuracy, 100 * goals.min_accuracy, accuracy_ok() ? "met" : "missed", 100 * two_off_median,
                100 * two_off_p95, 100 * two_off_max, journeys_over_two_off, journeys, 100 * goals.max_two_off_share,
                two_off_ok() ? "met" : "missed", nuisance_median, nuisance_p95, nuisance_max, tail_ratio,
                goals.max_tail_ratio, tail_ok() ? "met" : "missed");
  return b;
}

nlohmann::json TailMetrics::to_json() const {
  auto finite = [](double x) -> nlohmann::json {
    return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
  };
  return {{"journeys", journeys},
          {"accuracy", accuracy},
          {"two_levels_off_share", {{"median", two_off_median}, {"p95", two_off_p95}, {"max", two_off_max}}},
          {"journeys_over_two_off", journeys_over_two_off},
          {"two_levels_off_share_per_journey", two_off},
          {"nuisance", {{"median", nuisance_median}, {"p95", nuisance_p95}, {"max", nuisance_max}}},
          {"tail_ratio", finite(tail_ratio)},
          {"goals",
           {{"max_two_off_share", goals.max_two_off_share},
            {"max_tail_ratio", goals.max_tail_ratio},
            {"min_accuracy", goals.min_accuracy}}},
          {"met", {{"two_off", two_off_ok()}, {"tail", tail_ok()}, {"accuracy", accuracy_ok()}}}};
}

}  // namespace safescad::validation
