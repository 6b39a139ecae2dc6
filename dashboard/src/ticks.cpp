#include "safescad/dashboard/ticks.hpp"

#include <cmath>
#include <cstdio>

namespace safescad::dashboard {

Ticks nice_ticks(double lo, double hi, int max_ticks) {
  Ticks t;
  if (!std::isfinite(lo) || !std::isfinite(hi)) return t;
  if (hi < lo) std::swap(lo, hi);
  if (max_ticks < 2) max_ticks = 2;
  if (hi == lo) {
    t.values.push_back(lo);
    return t;
  }
  // The smallest 1-2-5 step that puts at most max_ticks multiples inside [lo, hi].
  const double raw = (hi - lo) / (max_ticks - 1);
  // A step just below raw can still fit (the multiples need not fill the ends): start one
  // decade lower.
  int k = static_cast<int>(std::floor(std::log10(raw))) - 1;
  for (;; ++k) {
    bool found = false;
    for (double m : {1.0, 2.0, 5.0}) {
      const double step = m * std::pow(10.0, k);
      const double first = std::ceil(lo / step - 1e-9), last = std::floor(hi / step + 1e-9);
      if (last - first + 1 <= max_ticks) {
        t.step = step;
        for (double i = first; i <= last; ++i) t.values.push_back(i * step + 0.0);  // + 0.0: no -0
        t.decimals = k < 0 ? -k : 0;
        found = true;
        break;
      }
    }
    if (found) break;
  }
  return t;
}

std::string format_tick(double v, int decimals) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  std::string s = b;
  if (s.size() > 1 && s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

}  // namespace safescad::dashboard
