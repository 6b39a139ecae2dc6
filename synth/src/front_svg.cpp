// SVG scatter plots of the front's pairwise projections (written by write_front).
#include <cmath>
#include <iomanip>
#include <sstream>

#include "safescad/synth/export.hpp"

namespace safescad::synth {

namespace {
const char* kUnits[3] = {"nuisance (alert-seconds weighted)", "progress (km)", "risk"};

// Axis ticks at the multiples of the finest 1, 2 or 5 x 10^k step that puts at most six
// inside [lo, hi] (0, 100, 200 rather than -43.04, 146.3), printed with just the decimals
// the step needs. The dashboard's explorer uses the same rule (dashboard/src/ticks.cpp).
struct RoundTicks {
  std::vector<double> values;
  int decimals = 0;
};
RoundTicks round_ticks(double lo, double hi, int max_ticks = 6) {
  RoundTicks t;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return t;
  const double raw = (hi - lo) / (max_ticks - 1);
  for (int k = static_cast<int>(std::floor(std::log10(raw))) - 1;; ++k)
    for (const double m : {1.0, 2.0, 5.0}) {
      const double step = m * std::pow(10.0, k);
      const double first = std::ceil(lo / step - 1e-9), last = std::floor(hi / step + 1e-9);
      if (last - first + 1 <= max_ticks) {
        for (double i = first; i <= last; ++i) t.values.push_back(i * step + 0.0);
        t.decimals = k < 0 ? -k : 0;
        return t;
      }
    }
}
std::string tick_label(double v, int decimals) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(decimals) << v;
  return o.str();
}
}  // namespace

std::string front_svg(const Spec& spec, const std::vector<Individual>& front, int chosen, int x, int y) {
  const double W = 640, H = 480, ml = 80, mr = 20, mt = 40, mb = 60;
  double lo[3], hi[3];
  for (int o = 0; o < 3; ++o) {
    lo[o] = std::numeric_limits<double>::infinity();
    hi[o] = -lo[o];
    for (const auto& ind : front) {
      lo[o] = std::min(lo[o], ind.value[o]);
      hi[o] = std::max(hi[o], ind.value[o]);
    }
    if (!(hi[o] > lo[o])) {
      hi[o] = (front.empty() ? 1 : hi[o]) + 0.5;
      lo[o] = (front.empty() ? 0 : lo[o]) - 0.5;
    }
    const double pad = 0.05 * (hi[o] - lo[o]);
    lo[o] -= pad;
    hi[o] += pad;
  }
  auto px = [&](double v) { return ml + (v - lo[x]) / (hi[x] - lo[x]) * (W - ml - mr); };
  auto py = [&](double v) { return H - mb - (v - lo[y]) / (hi[y] - lo[y]) * (H - mt - mb); };
  std::ostringstream s;
  s << std::fixed << std::setprecision(2);
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W
    << " " << H
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  s << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">Pareto front of " << spec.id
    << ": " << kObjectiveNames[static_cast<size_t>(x)] << " vs " << kObjectiveNames[static_cast<size_t>(y)] << " ("
    << front.size() << " controllers)</text>\n";
  s << "<rect x=\"" << ml << "\" y=\"" << mt << "\" width=\"" << W - ml - mr << "\" height=\"" << H - mt - mb
    << "\" fill=\"none\" stroke=\"black\"/>\n";
  const RoundTicks tx = round_ticks(lo[x], hi[x]), ty = round_ticks(lo[y], hi[y]);
  for (const double vx : tx.values)
    s << "<line x1=\"" << px(vx) << "\" y1=\"" << H - mb << "\" x2=\"" << px(vx) << "\" y2=\"" << H - mb + 5
      << "\" stroke=\"black\"/><text x=\"" << px(vx) << "\" y=\"" << H - mb + 18 << "\" text-anchor=\"middle\">"
      << tick_label(vx, tx.decimals) << "</text>\n";
  for (const double vy : ty.values)
    s << "<line x1=\"" << ml - 5 << "\" y1=\"" << py(vy) << "\" x2=\"" << ml << "\" y2=\"" << py(vy)
      << "\" stroke=\"black\"/><text x=\"" << ml - 8 << "\" y=\"" << py(vy) + 4 << "\" text-anchor=\"end\">"
      << tick_label(vy, ty.decimals) << "</text>\n";
  s << "<text x=\"" << (ml + W - mr) / 2 << "\" y=\"" << H - 15 << "\" text-anchor=\"middle\">" << kUnits[x]
    << "</text>\n";
  s << "<text transform=\"translate(18," << (mt + H - mb) / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << kUnits[y]
    << "</text>\n";
  for (size_t i = 0; i < front.size(); ++i) {
    if (static_cast<int>(i) == chosen) continue;
    s << "<circle cx=\"" << px(front[i].value[x]) << "\" cy=\"" << py(front[i].value[y])
      << "\" r=\"3\" fill=\"#1f77b4\" fill-opacity=\"0.7\"/>\n";
  }
  if (chosen >= 0) {
    const auto& c = front[static_cast<size_t>(chosen)];
    s << "<circle cx=\"" << px(c.value[x]) << "\" cy=\"" << py(c.value[y]) << "\" r=\"6\" fill=\"#d62728\"/>\n";
    s << "<text x=\"" << W - mr - 5 << "\" y=\"" << mt + 15
      << "\" text-anchor=\"end\" fill=\"#d62728\">&#9679; chosen default</text>\n";
  }
  s << "</svg>\n";
  return s.str();
}

}  // namespace safescad::synth
