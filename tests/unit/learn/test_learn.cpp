// Design-time tools: generator (reproducible, overlapping classes), CSV format, split by
// driver, training (float beats the linear baseline, int8 within a point), and the
// robustness verifier cross-checked by random and gradient-sign attacks.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <set>

#include "safescad/learn/data.hpp"
#include "safescad/learn/train.hpp"
#include "safescad/result.hpp"

using namespace safescad;
using namespace safescad::learn;
namespace dnn = safescad::analyse::dnn;

namespace {
GeneratorSettings small(uint64_t seed = 1, int drivers = 12, double seconds = 120.0) {
  GeneratorSettings g;
  g.drivers = drivers;
  g.seconds_per_driver = seconds;
  g.seed = seed;
  return g;
}

struct Trained {
  Split split;
  dnn::Model model;
  dnn::Model linear;
};
const Trained& trained() {
  static const Trained t = [] {
    Trained r;
    r.split = split_by_driver(generate(small(5, 40, 200.0)), 0.2, 0.2, 5);
    TrainSettings s;
    s.hidden = {16, 16};
    s.max_epochs = 40;
    s.seed = 5;
    r.model = train(r.split.train, r.split.validation, s);
    const Encoded e = encode(r.split.train, r.model);
    dnn::calibrate(r.model, e.x);
    s.hidden.clear();
    r.linear = train(r.split.train, r.split.validation, s);
    return r;
  }();
  return t;
}

/// Gradient of (logit_rival - logit_decided) w.r.t. the input, float net (for FGSM).
dnn::Input margin_gradient(const dnn::Model& m, const dnn::Input& x, int decided, int rival) {
  std::vector<dnn::Vec> z, a{x};
  for (size_t l = 0; l < m.layers.size(); ++l) {
    z.push_back(m.layers[l].w * a.back() + m.layers[l].b);
    a.push_back(l + 1 < m.layers.size() ? dnn::Vec(z.back().cwiseMax(0.0f)) : z.back());
  }
  dnn::Vec g = dnn::Vec::Zero(dnn::kOutputs);
  g(rival) = 1.0f;
  g(decided) = -1.0f;
  for (size_t l = m.layers.size(); l-- > 0;) {
    if (l + 1 < m.layers.size()) g = g.cwiseProduct(dnn::Vec((z[l].array() > 0.0f).cast<float>()));
    g = m.layers[l].w.transpose() * g;
  }
  return g;
}
}  // namespace

TEST(LearnGenerator, IsReproducibleAndSeeded) {
  const auto a = generate(small(1, 4, 60.0)), b = generate(small(1, 4, 60.0)), c = generate(small(2, 4, 60.0));
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].takeover_time_s, b[i].takeover_time_s);
    EXPECT_EQ(a[i].x[0], b[i].x[0]);
  }
  bool differs = false;
  for (size_t i = 0; i < std::min(a.size(), c.size()); ++i) differs |= a[i].takeover_time_s != c[i].takeover_time_s;
  EXPECT_TRUE(differs);
  // 60 s at a 1 s stride with a 3 s window: rows at t = 3..59 s.
  EXPECT_EQ(a.size(), 4u * 57u);
}

TEST(LearnGenerator, LevelsShiftTheLabelsButTheClassesOverlap) {
  const auto rows = generate(small(3, 30, 200.0));
  const dnn::LabelInfo li = fit_label_info(rows);
  // Per level: mean take-over time rises A < S < I; every level has rows in >= 2 time classes.
  std::array<double, 3> sum{}, n{};
  std::array<std::set<int>, 3> time_classes;
  int no_intention_at_a = 0, no_intention_at_i = 0, at_i = 0;
  for (const Row& r : rows) {
    sum[static_cast<size_t>(r.true_level)] += r.takeover_time_s;
    n[static_cast<size_t>(r.true_level)] += 1;
    time_classes[static_cast<size_t>(r.true_level)].insert(classes(r, li)[1]);
    no_intention_at_a += r.true_level == 0 && r.intention == 0;
    if (r.true_level == 2) ++at_i, no_intention_at_i += r.intention == 0;
    for (double v : r.x) EXPECT_TRUE(std::isnan(v) || std::isfinite(v));
    EXPECT_GE(r.takeover_quality, 0.0);
    EXPECT_LE(r.takeover_quality, 1.0);
  }
  EXPECT_LT(sum[0] / n[0], sum[1] / n[1]);
  EXPECT_LT(sum[1] / n[1], sum[2] / n[2]);
  for (const auto& s : time_classes) EXPECT_GE(s.size(), 2u);
  EXPECT_EQ(no_intention_at_a, 0);
  EXPECT_GT(no_intention_at_i, at_i / 10);
  EXPECT_LT(no_intention_at_i, at_i);
  EXPECT_LT(li.time_lo_s, li.time_hi_s);
  EXPECT_LT(li.time_class_s[0], li.time_class_s[1]);
  EXPECT_LT(li.time_class_s[1], li.time_class_s[2]);
}

TEST(LearnCsv, RoundTripsAndNamesLineAndColumnOfErrors) {
  auto rows = generate(small(1, 2, 20.0));
  rows[0].x[3] = std::nan("");
  rows[1].true_level = -1;
  const std::string p = ::testing::TempDir() + "rows.csv";
  write_csv(rows, p);
  const auto back = read_csv(p);
  ASSERT_EQ(back.size(), rows.size());
  EXPECT_TRUE(std::isnan(back[0].x[3]));
  EXPECT_EQ(back[1].true_level, -1);
  EXPECT_NEAR(back[2].x[0], rows[2].x[0], 1e-5 * std::abs(rows[2].x[0]) + 1e-9);
  EXPECT_EQ(back[2].intention, rows[2].intention);
  std::ofstream(p) << csv_header() << "\n0,1,0,1,2,3,4,5,6,7,8,9,10,11,12,2,1.0,0.5\n";
  try {
    (void)read_csv(p);
    FAIL();
  } catch (const StartupError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2: column intention: '2'"), std::string::npos) << e.what();
  }
  std::ofstream(p) << "driver,t_s\n";
  EXPECT_THROW((void)read_csv(p), StartupError);
}

TEST(LearnSplit, KeepsEveryDriverInOnePart) {
  const auto rows = generate(small(1, 20, 10.0));
  const Split s = split_by_driver(rows, 0.2, 0.2, 9);
  std::set<int> a, b, c;
  for (const auto& r : s.train) a.insert(r.driver);
  for (const auto& r : s.validation) b.insert(r.driver);
  for (const auto& r : s.test) c.insert(r.driver);
  EXPECT_EQ(a.size() + b.size() + c.size(), 20u);
  EXPECT_EQ(b.size(), 4u);
  EXPECT_EQ(c.size(), 4u);
  for (int d : b) EXPECT_FALSE(a.count(d) || c.count(d));
  EXPECT_EQ(s.train.size() + s.validation.size() + s.test.size(), rows.size());
}

TEST(LearnTrain, NetworkBeatsTheLinearBaselineAndInt8StaysClose) {
  const Trained& t = trained();
  const Encoded e = encode(t.split.test, t.model);
  const dnn::Int8Model q(t.model);
  const auto af = accuracy(t.model, e), aq = accuracy(t.model, e, &q);
  const auto al = accuracy(t.linear, encode(t.split.test, t.linear));
  EXPECT_GT(af[0], 0.85);
  EXPECT_GT(af[1], 0.8);
  EXPECT_GT(af[2], al[2] + 0.1);  // the inverted-U quality is out of a linear model's reach
  for (int h = 0; h < 3; ++h) EXPECT_NEAR(aq[static_cast<size_t>(h)], af[static_cast<size_t>(h)], 0.02) << h;
  EXPECT_EQ(t.model.check(), "");
}

TEST(LearnVerify, NoRandomOrGradientSignAttackInsideACertifiedBoxChangesTheDecision) {
  const Trained& t = trained();
  const dnn::Int8Model q(t.model);
  const Encoded e = encode(t.split.train, t.model);
  VerifySettings vs;
  vs.clusters = 16;
  vs.bisections = 14;
  std::vector<double> eps;
  const dnn::Regions r = verify(t.model, q, e.x, vs, &eps);
  ASSERT_EQ(eps.size(), 16u);
  ASSERT_GT(r.boxes.size(), 0u);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  int attacks = 0;
  for (const auto& b : r.boxes) {
    ASSERT_EQ(q.decide(b.centre), b.decision);
    for (int k = 0; k < 300; ++k) {  // random points, half of them on corners
      dnn::Input x;
      for (int i = 0; i < dnn::kInputs; ++i) x(i) = b.centre(i) + b.eps * (k % 2 ? U(rng) : (U(rng) > 0 ? 1.0f : -1.0f));
      ASSERT_EQ(q.decide(x), b.decision);
      ++attacks;
    }
    for (int h = 0; h < dnn::kHeads; ++h) {  // FGSM and a few projected steps against every rival class
      const int o = dnn::kHeadOffset[static_cast<size_t>(h)], e2 = dnn::kHeadOffset[static_cast<size_t>(h) + 1];
      const int j = o + b.decision.cls[static_cast<size_t>(h)];
      for (int k = o; k < e2; ++k) {
        if (k == j) continue;
        dnn::Input x = b.centre;
        for (int step = 0; step < 5; ++step) {
          const dnn::Input g = margin_gradient(t.model, x, j, k);
          x = (x + (step == 0 ? b.eps : b.eps / 4) * g.cwiseSign()).cwiseMax(b.centre - dnn::Input::Constant(b.eps)).cwiseMin(b.centre + dnn::Input::Constant(b.eps));
          ASSERT_EQ(q.decide(x), b.decision);
          ++attacks;
        }
      }
    }
  }
  EXPECT_GT(attacks, 1000);
  // The bound is not vacuous: at 20 times the certified eps, attacks do find other decisions.
  int flips = 0;
  for (const auto& b : r.boxes)
    for (int k = 0; k < 200; ++k) {
      dnn::Input x;
      for (int i = 0; i < dnn::kInputs; ++i) x(i) = b.centre(i) + 20.0f * b.eps * U(rng) + 0.5f * U(rng);
      flips += !(q.decide(x) == b.decision);
    }
  EXPECT_GT(flips, 0);
}

TEST(LearnVerify, CertifiedRandomBoxesHoldUnderSampling) {
  // certify() on arbitrary boxes (not only the verifier's): whenever it says yes, no sample disagrees.
  const Trained& t = trained();
  const dnn::Int8Model q(t.model);
  const Encoded e = encode(t.split.test, t.model);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  int certified = 0;
  for (size_t n = 0; n < 400 && n < e.x.size(); ++n) {
    const dnn::Input c = e.x[n * 7 % e.x.size()];
    const float eps = 0.002f * static_cast<float>(1 + n % 20);
    const dnn::Decision d = q.decide(c);
    if (!q.certify(c - dnn::Input::Constant(eps), c + dnn::Input::Constant(eps), d)) continue;
    ++certified;
    for (int k = 0; k < 50; ++k) {
      dnn::Input x;
      for (int i = 0; i < dnn::kInputs; ++i) x(i) = c(i) + eps * U(rng);
      ASSERT_EQ(q.decide(x), d);
    }
  }
  EXPECT_GT(certified, 10);
}
