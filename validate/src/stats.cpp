#include "safescad/validate/stats.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace safescad::validation {

namespace {
// Continued fraction of the incomplete beta (modified Lentz), valid for x < (a+1)/(a+b+2).
double beta_cf(double a, double b, double x) {
  constexpr double tiny = 1e-300, eps = 1e-15;
  double c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
  if (std::abs(d) < tiny) d = tiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
    d = 1.0 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < eps) return h;
  }
  throw std::runtime_error("incomplete beta: continued fraction did not converge (a = " + std::to_string(a) +
                           ", b = " + std::to_string(b) + ", x = " + std::to_string(x) + ")");
}
}  // namespace

double incomplete_beta(double a, double b, double x) {
  if (!(a > 0) || !(b > 0)) throw std::invalid_argument("incomplete beta: a and b must be > 0");
  if (!(x >= 0 && x <= 1))
    throw std::invalid_argument("incomplete beta: x = " + std::to_string(x) + " is not in [0, 1]");
  if (x == 0 || x == 1) return x;
  const double lbeta = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b);
  const double front = std::exp(lbeta + a * std::log(x) + b * std::log1p(-x));
  // The fraction converges fast on one side; the symmetry I_x(a,b) = 1 - I_{1-x}(b,a) covers the other.
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_cf(a, b, x) / a;
  return 1.0 - front * beta_cf(b, a, 1.0 - x) / b;
}

double student_t_cdf(double t, double df) {
  if (!(df > 0)) throw std::invalid_argument("Student t: degrees of freedom must be > 0");
  if (std::isinf(t)) return t > 0 ? 1.0 : 0.0;
  const double x = df / (df + t * t);
  const double tail = 0.5 * incomplete_beta(df / 2.0, 0.5, x);  // P(T > |t|)
  return t >= 0 ? 1.0 - tail : tail;
}

double student_t_quantile(double p, double df) {
  if (!(p > 0 && p < 1))
    throw std::invalid_argument("Student t quantile: p = " + std::to_string(p) + " is not in (0, 1)");
  if (p == 0.5) return 0.0;
  // Bracket, then bisect: the CDF is monotone, 200 halvings reach double precision.
  double lo = -1.0, hi = 1.0;
  while (student_t_cdf(lo, df) > p) lo *= 2;
  while (student_t_cdf(hi, df) < p) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-14 * std::max(1.0, std::abs(hi)); ++i) {
    const double mid = 0.5 * (lo + hi);
    (student_t_cdf(mid, df) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Summary summarise(const std::vector<double>& x, double confidence) {
  if (!(confidence > 0 && confidence < 1))
    throw std::invalid_argument("confidence " + std::to_string(confidence) + " is not in (0, 1)");
  Summary s;
  s.n = x.size();
  s.confidence = confidence;
  if (x.empty()) return s;
  // Two passes: the mean first, then squared deviations (no cancellation for large means).
  double sum = 0;
  for (double v : x) {
    if (!std::isfinite(v)) throw std::invalid_argument("summarise: non-finite value " + std::to_string(v));
    sum += v;
  }
  s.mean = sum / static_cast<double>(s.n);
  s.lo = s.hi = s.mean;
  if (s.n < 2) return s;
  double ss = 0;
  for (double v : x) ss += (v - s.mean) * (v - s.mean);
  s.stddev = std::sqrt(ss / static_cast<double>(s.n - 1));
  const double t = student_t_quantile(0.5 + confidence / 2.0, static_cast<double>(s.n - 1));
  const double hw = t * s.stddev / std::sqrt(static_cast<double>(s.n));
  s.lo = s.mean - hw;
  s.hi = s.mean + hw;
  return s;
}

nlohmann::json to_json(const Summary& s) {
  return {{"n", s.n}, {"mean", s.mean}, {"stddev", s.stddev}, {"confidence", s.confidence}, {"lo", s.lo}, {"hi", s.hi}};
}

WelchResult welch_test(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() < 2 || b.size() < 2) throw std::invalid_argument("Welch test: each sample needs at least 2 values");
  const Summary sa = summarise(a, 0.5), sb = summarise(b, 0.5);
  const double va = sa.stddev * sa.stddev / static_cast<double>(sa.n);
  const double vb = sb.stddev * sb.stddev / static_cast<double>(sb.n);
  WelchResult r;
  if (va + vb == 0) {
    r.t = sa.mean == sb.mean ? 0.0 : std::copysign(std::numeric_limits<double>::infinity(), sa.mean - sb.mean);
    r.df = static_cast<double>(sa.n + sb.n - 2);
    r.p_value = sa.mean == sb.mean ? 1.0 : 0.0;
    return r;
  }
  r.t = (sa.mean - sb.mean) / std::sqrt(va + vb);
  r.df = (va + vb) * (va + vb) / (va * va / static_cast<double>(sa.n - 1) + vb * vb / static_cast<double>(sb.n - 1));
  r.p_value = 2.0 * (1.0 - student_t_cdf(std::abs(r.t), r.df));
  return r;
}

}  // namespace safescad::validation
