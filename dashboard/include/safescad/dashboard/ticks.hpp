// Readable axis ticks: steps of 1, 2 or 5 times a power of ten, so an axis reads 0, 50,
// 100, 150 instead of -43.04, 146.3. The front explorer's JavaScript (assets/plot.js)
// follows the same rule; synth/src/export.cpp has its own copy for the synthesiser's SVGs
// (the synthesiser does not link the dashboard).
#pragma once
#include <string>
#include <vector>

namespace safescad::dashboard {

struct Ticks {
  double step = 1;             // 1, 2 or 5 x 10^k
  std::vector<double> values;  // multiples of step inside [lo, hi], ascending
  int decimals = 0;            // digits after the point that show every tick exactly
};

/// At most max_ticks (>= 2) ticks, as many as the 1-2-5 rule allows, inside [lo, hi].
/// lo == hi (or a non-finite bound) gives the single value lo (or none).
Ticks nice_ticks(double lo, double hi, int max_ticks = 6);
/// A tick value with `decimals` digits after the point ("-0" printed as "0").
std::string format_tick(double v, int decimals);

}  // namespace safescad::dashboard
