// Statistics of per-journey values for closed-loop validation: sample mean and standard
// deviation, Student-t confidence intervals, and Welch's two-sample t-test (used to show
// that the in-process simulation and the real DDS loop agree). The t distribution is
// computed through the regularised incomplete beta function (continued fraction, relative
// accuracy ~1e-12), so no statistics library is needed.
#pragma once
#include <cstddef>
#include <vector>

#include <nlohmann/json.hpp>

namespace safescad::validation {

/// Mean, sample standard deviation and a two-sided Student-t confidence interval.
struct Summary {
  size_t n = 0;
  double mean = 0;
  double stddev = 0;      ///< sample standard deviation (n - 1 denominator); 0 for n < 2
  double confidence = 0;  ///< e.g. 0.99
  double lo = 0, hi = 0;  ///< mean -/+ t_{(1+c)/2, n-1} stddev / sqrt(n); equal to mean for n < 2
  double half_width() const noexcept { return (hi - lo) / 2; }
  bool contains(double x) const noexcept { return x >= lo && x <= hi; }
};
/// Throws std::invalid_argument for confidence outside (0, 1) or non-finite values.
Summary summarise(const std::vector<double>& x, double confidence = 0.99);
nlohmann::json to_json(const Summary& s);

/// Regularised incomplete beta I_x(a, b), a, b > 0, x in [0, 1].
double incomplete_beta(double a, double b, double x);
/// Student-t cumulative distribution with df > 0 degrees of freedom (df may be fractional).
double student_t_cdf(double t, double df);
/// Quantile: the t with student_t_cdf(t, df) = p, p in (0, 1).
double student_t_quantile(double p, double df);

/// Welch's unequal-variance t-test of equal means.
struct WelchResult {
  double t = 0;        ///< (mean_a - mean_b) / sqrt(var_a/n_a + var_b/n_b)
  double df = 0;       ///< Welch-Satterthwaite degrees of freedom
  double p_value = 1;  ///< two-sided
};
/// Needs at least two values in each sample; two constant, equal samples give p = 1.
WelchResult welch_test(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace safescad::validation
