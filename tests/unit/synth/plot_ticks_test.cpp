// The synthesiser's SVG front plots have readable axis ticks: multiples of a 1, 2 or 5
// x 10^k step inside the plotted range, printed with only the decimals the step needs
// (issue 16: ticks such as -43.04, 146.3 and 1.168e+04 before).
#include <gtest/gtest.h>

#include <cmath>
#include <regex>

#include "safescad/synth/export.hpp"
#include "safescad/synth/spec.hpp"

using namespace safescad::synth;

namespace {
// The tick labels of one axis: text-anchor "middle" below the plot (x), "end" left of it (y).
std::vector<std::string> labels(const std::string& svg, const char* anchor) {
  std::vector<std::string> out;
  const std::regex re(std::string("<text x=\"[0-9.]+\" y=\"[0-9.]+\" text-anchor=\"") + anchor + "\">([^<]*)</text>");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), re); it != std::sregex_iterator(); ++it)
    out.push_back((*it)[1]);
  return out;
}
void expect_round(const std::vector<std::string>& ls) {
  ASSERT_GE(ls.size(), 2u);
  ASSERT_LE(ls.size(), 6u);
  std::vector<double> v;
  for (const auto& l : ls) {
    EXPECT_EQ(l.find('e'), std::string::npos) << l;  // no exponent notation
    v.push_back(std::stod(l));
  }
  const double step = v[1] - v[0];
  const double e = std::floor(std::log10(step) + 1e-12), m = step / std::pow(10.0, e);
  EXPECT_TRUE(std::abs(m - 1) < 1e-6 || std::abs(m - 2) < 1e-6 || std::abs(m - 5) < 1e-6) << "step " << step;
  for (size_t i = 0; i < v.size(); ++i) {
    EXPECT_NEAR(v[i] - v[0], static_cast<double>(i) * step, step * 1e-6);
    EXPECT_NEAR(v[i] / step, std::round(v[i] / step), 1e-6) << ls[i];
  }
}
}  // namespace

TEST(PlotTicks, FrontPlotsHaveOneTwoFiveTicks) {
  Spec spec = load_spec_file(default_spec_path());
  std::vector<Individual> front;
  // Spreads like the issue's: a few hundred, tens of thousands and fractions.
  for (int i = 0; i < 20; ++i) {
    Individual ind;
    ind.value = {-43.04 + 620.0 * i, 146.3 + 16.1 * i, 0.0123 + 0.00025 * i};
    front.push_back(ind);
  }
  for (const auto& [x, y] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 2}}) {
    const std::string svg = front_svg(spec, front, 3, x, y);
    SCOPED_TRACE(std::to_string(x) + " vs " + std::to_string(y));
    const auto xs = labels(svg, "middle"), ys = labels(svg, "end");
    // The "middle" texts also hold the title and the x-axis name: keep the numeric ones.
    std::vector<std::string> xn;
    for (const auto& l : xs)
      if (!l.empty() && l.find_first_not_of("-0123456789.") == std::string::npos) xn.push_back(l);
    expect_round(xn);
    expect_round(ys);
  }
  const std::string svg = front_svg(spec, front, 3, 1, 2);
  EXPECT_NE(svg.find(">0.014<"), std::string::npos) << "risk ticks print the step's decimals";
}
