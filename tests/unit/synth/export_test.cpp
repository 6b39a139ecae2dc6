// Outputs: controller tables loadable by the planner's loader, front files and pictures,
// and the PRISM export, interpreted back into a generator and compared with ours.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "safescad/synth/export.hpp"

#include "prism_interpreter.hpp"

using namespace safescad::synth;

namespace {
const DesignSpace& ds() {
  static const DesignSpace d(load_spec_file(default_spec_path()));
  return d;
}
std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST(Export, TablesLoadWithThePlannersLoader) {
  const Options o{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7};
  const auto t = make_table(ds(), o, {1, 2, 3}, "test-table");
  const std::string path = (std::filesystem::temp_directory_path() / "synth-export-test-table.json").string();
  ASSERT_TRUE(safescad::save_table_file(t, path).ok());
  auto back = safescad::load_table_file(path);
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_TRUE(safescad::validate_for(*back, safescad::Dimensions{3, 2, 2}).ok());
  EXPECT_EQ(back->options, o);
  EXPECT_EQ(back->spec_id, "default-instance");
  EXPECT_EQ(back->objectives->risk, 3);
  EXPECT_EQ(back->next(2, 3), 7);
  std::filesystem::remove(path);
}

TEST(Export, FrontFilesAndPictures) {
  SearchSettings st;
  st.population = 20;
  st.generations = 5;
  const SearchResult res = nsga2(ds(), st);
  const int chosen = choose_default(res.front, {});
  const std::string dir = (std::filesystem::temp_directory_path() / "synth-export-test-front").string();
  std::filesystem::remove_all(dir);
  const FrontFiles f = write_front(dir, ds(), res, chosen, "{\"seed\": 1}");
  ASSERT_EQ(f.tables.size(), res.front.size());
  for (const auto& t : f.tables) EXPECT_TRUE(safescad::load_table_file(t).ok()) << t;
  EXPECT_TRUE(safescad::load_table_file(f.default_table).ok());
  std::istringstream csv(slurp(f.csv));
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("nuisance,progress,risk,o1,", 0), 0u);
  EXPECT_NE(header.find(",o16"), std::string::npos);
  size_t rows = 0;
  while (std::getline(csv, line)) {
    ++rows;
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), 18);
  }
  EXPECT_EQ(rows, res.front.size());
  ASSERT_EQ(f.pictures.size(), 3u);
  for (const auto& p : f.pictures) {
    const std::string svg = slurp(p);
    EXPECT_EQ(svg.rfind("<svg ", 0), 0u);
    EXPECT_NE(svg.find("</svg>"), std::string::npos);
    size_t circles = 0;
    for (size_t pos = 0; (pos = svg.find("<circle", pos)) != std::string::npos; ++pos) ++circles;
    EXPECT_EQ(circles, res.front.size());
  }
  const std::string json = slurp(f.json);
  EXPECT_NE(json.find("\"reference_point_normalised\""), std::string::npos);
  EXPECT_NE(json.find("\"default\": {"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Export, PrismModelIsWellFormedAndDefinesOurChain) {
  const DesignSpace scaled(make_scaled_spec(3, 3, 2));
  for (const DesignSpace* d : {&ds(), &scaled}) {
    Options o(static_cast<size_t>(d->option_count()));
    for (size_t i = 0; i < o.size(); ++i)
      o[i] = static_cast<uint16_t>((i * 5 + 3) % static_cast<size_t>(d->combinations()));
    PrismInterpreter p;
    p.parse(prism_model(*d, &o));
    EXPECT_EQ(p.modules, 1);
    EXPECT_EQ(p.endmodules, 1);
    EXPECT_EQ(p.consts.at("T"), d->spec().journey_length.value);
    const int n = d->dims().levels, C = d->combinations(), N = d->state_count();
    std::vector<double> q(static_cast<size_t>(N) * N, 0.0);
    for (int l = 0; l < n; ++l)
      for (int k = 0; k < C; ++k)
        for (int c = 0; c < 2; ++c)
          for (const auto& cmd : p.commands) {
            EXPECT_TRUE(cmd.label.empty()) << "an action label in a model without MRMs: " << cmd.label;
            if (!p.holds(cmd.guard, l, k, c)) continue;
            int l2 = l, k2 = k;
            bool c2 = c;
            for (const auto& [var, val] : cmd.updates) {
              if (var == "l")
                l2 = static_cast<int>(p.value(val));
              else if (var == "k")
                k2 = static_cast<int>(p.value(val));
              else if (var == "c")
                c2 = val == "true";
              else
                ADD_FAILURE() << "unknown variable " << var;
            }
            const int from = d->state_id(l, k, c), to = d->state_id(l2, k2, c2);
            const double r = p.value(cmd.rate);
            q[static_cast<size_t>(from) * N + to] += r;
            q[static_cast<size_t>(from) * N + from] -= r;
          }
    const auto ours = d->full_generator(o);
    for (size_t i = 0; i < ours.size(); ++i) ASSERT_NEAR(q[i], ours[i], 1e-15) << i;
    // Reward structures.
    ASSERT_EQ(p.rewards.size(), 3u);
    for (int ob = 0; ob < 3; ++ob) {
      const auto& items = p.rewards.at(kObjectiveNames[static_cast<size_t>(ob)]);
      for (int l = 0; l < n; ++l)
        for (int k = 0; k < C; ++k) {
          double r = 0;
          for (const auto& [label, guard, v] : items) {
            EXPECT_TRUE(label.empty()) << "a transition reward in a model without MRMs: " << label;
            if (p.holds(guard, l, k, false)) r += p.value(v);
          }
          EXPECT_NEAR(r, d->spec().reward(static_cast<Objective>(ob), l, k), 1e-15);
        }
    }
  }
  // Without a controller the option constants are left for -const.
  const std::string open = prism_model(ds(), nullptr);
  EXPECT_NE(open.find("const int o_16;"), std::string::npos);
  const std::string props = prism_properties(ds());
  for (const char* r : {"R{\"nuisance\"}=? [ C<=T ]", "R{\"progress\"}=? [ C<=T ]", "R{\"risk\"}=? [ C<=T ]"})
    EXPECT_NE(props.find(r), std::string::npos) << r;
}

TEST(Export, PerceptionAwarePrismModelDefinesOurChain) {
  // A confusion matrix per speed (rows true A S I, columns reported), redraw rates per level.
  Spec spec = ds().spec();
  Perception p;
  p.analyser = "test";
  const double m[2][3][3] = {{{0.96, 0.03, 0.01}, {0.07, 0.88, 0.05}, {0.02, 0.10, 0.88}},
                             {{0.98, 0.015, 0.005}, {0.05, 0.92, 0.03}, {0, 0.05, 0.95}}};
  for (const auto& sp : m)
    for (const auto& row : sp)
      for (double x : row) p.confusion.push_back(Number{x, ""});
  for (double k : {0.1, 0.05, 0.0, 0.02, 0.02, 0.02}) p.redraw.push_back(Number{k, ""});
  for (const int mode : {0, 1, 2, 3}) {  // on_change = redraw, hold, step, step with step_fraction
    const bool hold = mode > 0;
    p.hold_on_change = hold;
    p.step_on_change = mode >= 2;
    if (mode == 3) p.step_fraction = {Number{0.3, "3/10"}, Number{0.75, ""}};  // strictly between 0 and 1
    if (hold) p.redraw[2] = Number{0.3, ""};                                   // "hold" needs every redraw rate > 0
    spec.perception = p;
    const DesignSpace d(spec);
    const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
    const std::string text = prism_model(d, &o);
    EXPECT_NE(text.find("  r : [0..2] init 0;"), std::string::npos);
    PrismInterpreter pm;
    pm.parse(text);
    EXPECT_EQ(pm.modules, 1);
    EXPECT_EQ(pm.endmodules, 1);
    EXPECT_DOUBLE_EQ(pm.consts.at("p_reduced_S_I"), 0.03);
    EXPECT_EQ(pm.consts.at("kappa_nominal_I"), hold ? 0.3 : 0.0);
    if (mode == 3) {
      EXPECT_EQ(pm.consts.at("sf_nominal"), 0.3);
      EXPECT_EQ(pm.consts.at("sj_reduced"), 0.25);
      EXPECT_NE(text.find("*sj_nominal : (r'=2)"), std::string::npos);  // the jump A -> I
    } else {
      EXPECT_EQ(pm.consts.count("sf_nominal"), 0u);
    }
    const int n = 3, C = d.combinations(), N = d.state_count();
    std::vector<double> q(static_cast<size_t>(N) * N, 0.0);
    for (int l = 0; l < n; ++l)
      for (int r = 0; r < n; ++r)
        for (int k = 0; k < C; ++k)
          for (int c = 0; c < 2; ++c)
            for (const auto& cmd : pm.commands) {
              EXPECT_TRUE(cmd.label.empty()) << "an action label in a model without MRMs: " << cmd.label;
              if (!pm.holds(cmd.guard, l, k, c, r)) continue;
              int l2 = l, r2 = r, k2 = k;
              bool c2 = c;
              for (const auto& [var, val] : cmd.updates) {
                if (var == "l")
                  l2 = static_cast<int>(pm.value(val));
                else if (var == "r")
                  r2 = static_cast<int>(pm.value(val));
                else if (var == "k")
                  k2 = static_cast<int>(pm.value(val));
                else if (var == "c")
                  c2 = val == "true";
                else
                  ADD_FAILURE() << "unknown variable " << var;
              }
              const int from = d.state_id(l, r, k, c), to = d.state_id(l2, r2, k2, c2);
              const double rate = pm.value(cmd.rate);
              EXPECT_GT(rate, 0) << cmd.rate;
              q[static_cast<size_t>(from) * N + to] += rate;
              q[static_cast<size_t>(from) * N + from] -= rate;
            }
    const auto ours = d.full_generator(o);
    for (size_t i = 0; i < ours.size(); ++i)
      ASSERT_NEAR(q[i], ours[i], 1e-15) << d.state_name(static_cast<int>(i) / N) << " -> "
                                        << d.state_name(static_cast<int>(i) % N);
    // Rewards by the true level (whatever is reported).
    for (int ob = 0; ob < 3; ++ob) {
      const auto& items = pm.rewards.at(kObjectiveNames[static_cast<size_t>(ob)]);
      for (int l = 0; l < n; ++l)
        for (int r = 0; r < n; ++r)
          for (int k = 0; k < C; ++k) {
            double v = 0;
            for (const auto& [label, guard, x] : items) {
              EXPECT_TRUE(label.empty()) << "a transition reward in a model without MRMs: " << label;
              if (pm.holds(guard, l, k, false, r)) v += pm.value(x);
            }
            EXPECT_NEAR(v, d.spec().reward(static_cast<Objective>(ob), l, k), 1e-15);
          }
    }
    // Left open for -const without a controller, like the perfect-perception model.
    EXPECT_NE(prism_model(d, nullptr).find("const int o_16;"), std::string::npos);
  }
}
