#include <algorithm>
#include <cmath>
#include <string>

#include "safescad/synth/spec.hpp"

namespace safescad::synth {

Spec make_scaled_spec(int n, int m, int q) {
  Spec s;
  s.id = "scaled-n" + std::to_string(n) + "-m" + std::to_string(m) + "-q" + std::to_string(q);
  s.description = "synthetic instance extending the default pattern (docs/synthesis.md)";
  s.source = "<make_scaled_spec>";
  s.dims = Dimensions{n, m, q};
  for (int l = 0; l < n; ++l) s.level_names.push_back(l == 0 ? "A" : "L" + std::to_string(l));
  for (int i = 0; i < m; ++i) s.alert_names.push_back("alert" + std::to_string(i + 1));
  for (int v = 0; v < q; ++v) s.speed_names.push_back("speed" + std::to_string(v));
  const auto num = [](double v) { return number(v); };
  s.journey_length = num(14400);
  s.planning_rate = num(2);
  s.timer_rate = num(0.2);
  const int A = 1 << m;
  s.driver.assign(static_cast<size_t>(n * n * A * q), num(0));
  for (int a = 0; a < A; ++a) {
    // Alert strength: each alert i contributes weight (i + 1), like haptic > acoustic.
    double strength = 0;
    for (int i = 0; i < m; ++i)
      if ((a >> (m - 1 - i)) & 1) strength += 1.0 + 0.5 * i;
    const double boost = 1 + 3 * strength;  // faster recovery with alerts
    for (int v = 0; v < q; ++v)
      for (int f = 0; f < n; ++f)
        for (int t = 0; t < n; ++t) {
          if (f == t) continue;
          double rate;
          if (t > f)
            rate = 1.0 / (900.0 * (t - f) * (t - f) * (f + 1)) / (1 + strength);  // worsening
          else
            rate = (1.0 / (180.0 * (f - t) * f)) * boost;  // improving
          s.driver[static_cast<size_t>(((f * n + t) * A + a) * q + v)] = num(rate);
        }
    s.nuisance.push_back(num(strength * strength));
  }
  for (int v = 0; v < q; ++v) s.progress.push_back(num((60.0 - 30.0 * v / std::max(1, q - 1)) / 3600.0));
  for (int l = 0; l < n; ++l)
    for (int v = 0; v < q; ++v) {
      const double base = l == 0 ? 0.0 : std::pow(8.0, static_cast<double>(l) / (n - 1));
      s.risk.push_back(num(base * (1.0 - 0.7 * v / std::max(1, q - 1))));
    }
  s.risk_mrm = num(500);
  validate_spec(s);
  return s;
}

}  // namespace safescad::synth
