// Design-time tools: generator (reproducible, overlapping classes), CSV format, split by
// driver, training (float beats the linear baseline, int8 within a point), and the
// robustness verifier (k-d partition) cross-checked by random and gradient-sign attacks.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iterator>
#include <sys/wait.h>
#include <fstream>
#include <limits>
#include <random>
#include <set>

#include "safescad/learn/data.hpp"
#include "safescad/learn/train.hpp"
#include "safescad/learn/dnn_design.hpp"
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

/// A net that depends mostly on inputs 0..2 (the others with small weights): its decision
/// regions are wide, so the partition certifies a good share of cells.
dnn::Model sparse_model(const std::vector<dnn::Input>& calib) {
  std::mt19937 rng(4);
  std::normal_distribution<float> N(0.0f, 1.0f);
  dnn::Model m = trained().model;  // normalisation and labels; the layers are replaced
  m.version = "sparse-v1";
  const std::array<int, 4> w = {dnn::kInputs, 8, 8, dnn::kOutputs};
  m.layers.clear();
  for (int l = 0; l < 3; ++l) {
    dnn::Layer L;
    L.w = dnn::Mat(w[static_cast<size_t>(l) + 1], w[static_cast<size_t>(l)]);
    L.b = dnn::Vec(w[static_cast<size_t>(l) + 1]);
    for (int r = 0; r < L.w.rows(); ++r) {
      for (int c = 0; c < L.w.cols(); ++c)
        L.w(r, c) = (l > 0 || c < 3 ? 1.0f : 0.002f) * N(rng) / std::sqrt(l == 0 ? 3.0f : 8.0f);
      L.b(r) = 0.2f * N(rng);
    }
    m.layers.push_back(L);
  }
  m.act_range.clear();
  dnn::calibrate(m, calib);
  return m;
}

/// Every leaf's half-open cell, by walking the tree (independent of Regions::leaf()).
std::vector<std::pair<dnn::Input, dnn::Input>> cell_of_leaf(const dnn::Regions& r) {
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<std::pair<dnn::Input, dnn::Input>> cell(r.nodes.size());
  cell[0] = {dnn::Input::Constant(-inf), dnn::Input::Constant(inf)};
  for (size_t n = 0; n < r.nodes.size(); ++n) {  // children come after their parent
    const auto& nd = r.nodes[n];
    if (nd.dim < 0) continue;
    auto a = cell[n], b = cell[n];
    a.second(nd.dim) = nd.threshold, b.first(nd.dim) = nd.threshold;
    cell[static_cast<size_t>(nd.left)] = a, cell[static_cast<size_t>(nd.left) + 1] = b;
  }
  return cell;
}

/// Random (half on corners) and projected gradient-sign attacks within `radius` of x, against
/// every class outside the allowed set of every head. Returns the number of attacks; fails
/// when a decision leaves the set.
int attack(const dnn::Model& m, const dnn::Int8Model& q, const dnn::Input& x, float radius,
           const dnn::ClassSets& allowed, std::mt19937& rng, int* flips = nullptr) {
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  const dnn::Input lo = x.array() - radius, hi = x.array() + radius;
  const dnn::Decision d = q.decide(x);
  int n = 0;
  auto check = [&](const dnn::Input& y) {
    ++n;
    if (flips) {
      *flips += !dnn::contains(allowed, q.decide(y));
    } else {
      EXPECT_TRUE(dnn::contains(allowed, q.decide(y)))
          << "attack at distance " << (y - x).cwiseAbs().maxCoeff() << " <= " << radius;
    }
  };
  for (int k = 0; k < 20; ++k) {
    dnn::Input y;
    for (int i = 0; i < dnn::kInputs; ++i) y(i) = x(i) + radius * (k % 2 ? U(rng) : (U(rng) > 0 ? 1.0f : -1.0f));
    check(y);
  }
  for (int h = 0; h < dnn::kHeads; ++h) {
    const int o = dnn::kHeadOffset[static_cast<size_t>(h)], e = dnn::kHeadOffset[static_cast<size_t>(h) + 1];
    const int j = o + d.cls[static_cast<size_t>(h)];
    for (int k = o; k < e; ++k) {
      if (k == j || (allowed[static_cast<size_t>(h)] >> (k - o) & 1u)) continue;
      dnn::Input y = x;
      for (int step = 0; step < 6; ++step) {  // FGSM first, then smaller projected steps
        const dnn::Input g = margin_gradient(m, y, j, k);
        y = (y + (step == 0 ? radius : radius / 4) * g.cwiseSign()).cwiseMax(lo).cwiseMin(hi);
        check(y);
      }
    }
  }
  return n;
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
  std::printf("held-out accuracy float %.3f %.3f %.3f, linear %.3f %.3f %.3f\n", af[0], af[1], af[2], al[0], al[1],
              al[2]);
  // The inverted U in the driver's arousal (time and quality) is out of a linear model's reach.
  EXPECT_GT(af[1], al[1] + 0.05);
  EXPECT_GT(af[1] + af[2], al[1] + al[2] + 0.03);
  for (int h = 0; h < 3; ++h) EXPECT_NEAR(aq[static_cast<size_t>(h)], af[static_cast<size_t>(h)], 0.02) << h;
  EXPECT_EQ(t.model.check(), "");
}

TEST(LearnVerify, CertifiedCellsResistRandomAndGradientSignAttacksUpToTheRadius) {
  std::mt19937 rng(11);
  std::normal_distribution<float> N(0.0f, 1.0f);
  std::vector<dnn::Input> x(3000);
  for (auto& xi : x)
    for (int i = 0; i < dnn::kInputs; ++i) xi(i) = N(rng);
  const dnn::Model m = sparse_model(x);
  const dnn::Int8Model q(m);
  VerifySettings vs;
  vs.radius = 0.05;
  vs.max_nodes = 20000;
  VerifyReport rep;
  const dnn::Regions r = verify(m, q, x, vs, &rep);
  EXPECT_EQ(r.model_version, "sparse-v1");
  EXPECT_FLOAT_EQ(r.radius, 0.05f);
  EXPECT_EQ(rep.nodes, static_cast<long>(r.nodes.size()));
  EXPECT_EQ(rep.certified_leaves, static_cast<long>(r.certified_leaves()));
  ASSERT_GT(rep.certified_leaves, 10);
  // The report's training coverage is what the lookup finds; most inputs are covered.
  long inside = 0;
  for (const auto& xi : x) inside += r.find(xi) >= 0;
  EXPECT_NEAR(rep.train_coverage, static_cast<double>(inside) / static_cast<double>(x.size()), 1e-12);
  EXPECT_GT(rep.train_coverage, 0.5) << rep.certified_leaves << " certified leaves of " << rep.leaves;
  // Fresh inputs from the same distribution fall into certified cells too.
  long fresh_inside = 0;
  for (int k = 0; k < 2000; ++k) {
    dnn::Input y;
    for (int i = 0; i < dnn::kInputs; ++i) y(i) = N(rng);
    fresh_inside += r.find(y) >= 0;
  }
  EXPECT_GT(fresh_inside, 600) << rep.train_coverage;

  // Attacks from training inputs and from random points of certified cells (their finite
  // part), each perturbed by up to the radius: the leaf's decision never changes.
  const auto cells = cell_of_leaf(r);
  const float lim = 127.5f * q.input_step();
  int attacks = 0, starts = 0;
  std::uniform_real_distribution<float> U01(0.0f, 1.0f);
  for (size_t k = 0; k < x.size() && starts < 300; k += 7) {
    const int leaf = r.find(x[k]);
    if (leaf < 0) continue;
    const auto& nd = r.nodes[static_cast<size_t>(leaf)];
    attacks += attack(m, q, x[k], r.radius, nd.allowed, rng), ++starts;
    const auto& [clo, chi] = cells[static_cast<size_t>(leaf)];
    dnn::Input y;  // a random point of the same cell
    for (int i = 0; i < dnn::kInputs; ++i) {
      const float a = std::max(clo(i), -lim), b = std::min(chi(i), lim);
      y(i) = std::min(a + (b - a) * U01(rng), std::nextafter(chi(i), -1e30f));
    }
    ASSERT_EQ(r.find(y), leaf);
    attacks += attack(m, q, y, r.radius, nd.allowed, rng);
    if (::testing::Test::HasFailure()) return;
  }
  EXPECT_GT(starts, 100);
  EXPECT_GT(attacks, 10000);
  // The attacks are not toothless: at 20 times the radius they do find other decisions.
  int flips = 0;
  for (size_t k = 0; k < x.size(); k += 13) {
    const int leaf = r.find(x[k]);
    if (leaf >= 0) attack(m, q, x[k], 20.0f * r.radius, r.nodes[static_cast<size_t>(leaf)].allowed, rng, &flips);
  }
  EXPECT_GT(flips, 0);
}

TEST(LearnVerify, OnTheTrainedNetworkTheVerifierIsSoundAndTheLinearBoundBeatsIntervals) {
  const Trained& t = trained();
  const dnn::Int8Model q(t.model);
  const Encoded tr = encode(t.split.train, t.model), te = encode(t.split.test, t.model);
  VerifySettings vs;
  vs.radius = 0.02;
  vs.max_nodes = 4000;
  VerifyReport rep;
  const dnn::Regions r = verify(t.model, q, tr.x, vs, &rep);
  EXPECT_EQ(rep.nodes, static_cast<long>(r.nodes.size()));
  EXPECT_LE(rep.nodes, 4000);
  std::mt19937 rng(3);
  for (size_t k = 0; k < te.x.size(); ++k) {  // whatever is certified holds under attack
    const int leaf = r.find(te.x[k]);
    if (leaf >= 0) attack(t.model, q, te.x[k], r.radius, r.nodes[static_cast<size_t>(leaf)].allowed, rng);
  }
  // Per input (x +- radius): the linear relaxation proves boxes that intervals cannot, and
  // all its proofs survive the attacks.
  int ibp = 0, linear_only = 0, n = 0;
  for (size_t k = 0; k < te.x.size(); k += 5, ++n) {
    const dnn::Input lo = te.x[k].array() - 0.03f, hi = te.x[k].array() + 0.03f;
    const dnn::Decision d = q.decide(te.x[k]);
    const bool a = q.certify(lo, hi, d), b = q.certify_linear(lo, hi, d).certified;
    EXPECT_TRUE(!a || b) << "the linear bound is never looser than intervals here";
    ibp += a, linear_only += b && !a;
    if (b) attack(t.model, q, te.x[k], 0.03f, dnn::only(d), rng);
    if (::testing::Test::HasFailure()) return;
  }
  EXPECT_GT(linear_only, n / 20) << "IBP " << ibp << " of " << n;
}

TEST(LearnVerify, CertifiedRandomBoxesHoldUnderSampling) {
  // certify() and certify_linear() on arbitrary boxes (not only the verifier's): whenever
  // one says yes, no sample disagrees.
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
    const dnn::Input lo = c - dnn::Input::Constant(eps), hi = c + dnn::Input::Constant(eps);
    if (!q.certify(lo, hi, d) && !q.certify_linear(lo, hi, d).certified) continue;
    ++certified;
    for (int k = 0; k < 50; ++k) {
      dnn::Input x;
      for (int i = 0; i < dnn::kInputs; ++i) x(i) = c(i) + eps * U(rng);
      ASSERT_EQ(q.decide(x), d);
    }
  }
  EXPECT_GT(certified, 10);
}

TEST(LearnTrain, IbpTrainingShrinksTheIntervalBoundGapAndCertifiesMore) {
  // The same small problem and seed as trained(), with and without the worst-case loss.
  const Trained& t = trained();
  TrainSettings s;
  s.hidden = {16, 16};
  s.max_epochs = 40;
  s.seed = 5;
  s.robust_eps = 0.2;
  s.robust_weight = 0.5;
  s.robust_ramp_epochs = 10;
  TrainReport rep;
  dnn::Model robust = train(t.split.train, t.split.validation, s, &rep);
  EXPECT_GT(rep.best_epoch, s.robust_ramp_epochs) << "selection only after the ramp";
  EXPECT_NE(robust.provenance.find("IBP eps 0.2"), std::string::npos) << robust.provenance;
  const Encoded e = encode(t.split.test, t.model);
  const double plain_gap = interval_gap(t.model, e.x, 0.2), ibp_gap = interval_gap(robust, e.x, 0.2);
  EXPECT_LT(ibp_gap, 0.5 * plain_gap) << "plain " << plain_gap << ", IBP " << ibp_gap;
  // On the int8 nets that run: more inputs have their own box x +- 0.1 certified.
  dnn::calibrate(robust, encode(t.split.train, robust).x);
  const dnn::Int8Model qp(t.model), qr(robust);
  const double plain_share = pointwise_certified_share(qp, e.x, 0.1),
               ibp_share = pointwise_certified_share(qr, e.x, 0.1);
  EXPECT_GT(ibp_share, plain_share + 0.2) << "plain " << plain_share << ", IBP " << ibp_share;
  // Still a predictor: intention well above the majority class.
  EXPECT_GT(accuracy(robust, e, &qr)[0], 0.8);
  // eps 0 is plain training, bit for bit.
  TrainSettings p = s;
  p.robust_eps = 0.0;
  const dnn::Model again = train(t.split.train, t.split.validation, p);
  ASSERT_EQ(again.layers.size(), t.model.layers.size());
  for (size_t l = 0; l < again.layers.size(); ++l) EXPECT_EQ(again.layers[l].w, t.model.layers[l].w) << l;
}

#ifdef SAFESCAD_DEPLOY_DIR
/// Held-out inputs from drivers the shipped model never saw (generator seed 99): where the
/// run time says robust (robust_level, default thresholds), no random or projected
/// gradient-sign perturbation up to the radius changes the derived level, speed included.
/// Returns the share of inputs that are robust.
double attack_shipped(const std::string& name) {
  const std::string dir = std::string(SAFESCAD_DEPLOY_DIR) + "/models/";
  const dnn::Model m = dnn::load_model(dir + name + ".model.json");
  const dnn::Regions r = dnn::load_regions(dir + name + ".regions.json");
  const dnn::Int8Model q(m);
  const dnn::AttentivenessThresholds th;
  const auto rows = generate(small(99, 8, 200.0));
  const Encoded e = encode(rows, m);
  constexpr int kV = static_cast<int>(analyse::Feature::SpeedMeanKmh);
  const float sd = m.sd[static_cast<size_t>(kV)], mean = m.mean[static_cast<size_t>(kV)];
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  int robust = 0, attacks = 0, flips_far = 0;
  for (size_t i = 0; i < e.x.size(); ++i) {
    const dnn::Input& x = e.x[i];
    const bool known = std::isfinite(rows[i].x[static_cast<size_t>(kV)]);
    const double v = rows[i].x[static_cast<size_t>(kV)];
    if (!dnn::robust_level(r, x, known, v, sd, m.labels, th)) continue;
    ++robust;
    auto level = [&](const dnn::Input& y) {
      const double vy = known ? static_cast<double>(y(kV)) * sd + mean : th.speeds_kmh[1];
      return dnn::attentiveness(q.decide(y), m.labels, vy, true, th);
    };
    const Level l0 = level(x);
    const auto& allowed = r.nodes[static_cast<size_t>(r.find(x))].allowed;
    for (const float rad : {r.radius, 50.0f * r.radius}) {
      const bool far = rad > r.radius;
      auto check = [&](const dnn::Input& y) {
        if (far) {
          flips_far += level(y) != l0;
        } else {
          ++attacks;
          ASSERT_EQ(level(y), l0) << "input " << i << ", perturbation " << (y - x).cwiseAbs().maxCoeff();
        }
      };
      for (int k = 0; k < 16; ++k) {
        dnn::Input y;
        for (int j = 0; j < dnn::kInputs; ++j) y(j) = x(j) + rad * (k % 2 ? U(rng) : (U(rng) > 0 ? 1.0f : -1.0f));
        check(y);
      }
      // Speed alone to both ends (the limits move with it).
      for (float sgn : {-1.0f, 1.0f}) {
        dnn::Input y = x;
        y(kV) += sgn * rad;
        check(y);
      }
      // PGD towards every class outside the cell's set (from the class at x).
      const dnn::Decision d = q.decide(x);
      const dnn::Input lo = x.array() - rad, hi = x.array() + rad;
      for (int h = 0; h < dnn::kHeads; ++h) {
        const int o = dnn::kHeadOffset[static_cast<size_t>(h)], en = dnn::kHeadOffset[static_cast<size_t>(h) + 1];
        for (int k = o; k < en; ++k) {
          if (allowed[static_cast<size_t>(h)] >> (k - o) & 1u) continue;
          dnn::Input y = x;
          for (int step = 0; step < 6; ++step) {
            const dnn::Input g = margin_gradient(m, y, o + d.cls[static_cast<size_t>(h)], k);
            y = (y + (step == 0 ? rad : rad / 4) * g.cwiseSign()).cwiseMax(lo).cwiseMin(hi);
            check(y);
          }
        }
      }
      if (::testing::Test::HasFatalFailure()) return 0.0;
    }
  }
  if (robust > 0) {
    EXPECT_GT(attacks, 20 * robust);
    EXPECT_GT(flips_far, 0) << "at 50 x the radius the attacks do change the level";
  }
  return static_cast<double>(robust) / static_cast<double>(e.x.size());
}

TEST(LearnVerify, ShippedModelsKeepTheLevelUnderAttackInsideCertifiedCells) {
  // The more robustly trained model's cells cover a good share of held-out inputs
  // (docs/dnn.md: 25 % of the test split), the default model's fewer (6.8 %; its run time
  // proves each input's own box instead), so both attack something.
  const double ibp = attack_shipped("takeover-v2-ibp"), dflt = attack_shipped("takeover-v2");
  std::printf("robust share of the inputs attacked: takeover-v2-ibp %.3f, takeover-v2 %.3f\n", ibp, dflt);
  EXPECT_GT(ibp, 0.15);
  EXPECT_GT(dflt, 0.02);
}
#endif

#ifdef SAFESCAD_LEARN_BIN
TEST(LearnCli, RefusesBadRobustnessOptionsNamingThem) {
  // Exit code 2 and the option named, before any data is generated.
  auto run = [](const std::string& args, std::string* out) {
    const std::string log = ::testing::TempDir() + "/learn-cli.txt";
    const int rc = std::system((std::string(SAFESCAD_LEARN_BIN) +
                                " build --model-out /dev/null --regions-out /dev/null " + args + " > " + log + " 2>&1")
                                   .c_str());
    std::ifstream in(log);
    out->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  std::string out;
  EXPECT_EQ(run("--robust-eps -0.1", &out), 2);
  EXPECT_NE(out.find("--robust-eps"), std::string::npos) << out;
  EXPECT_EQ(run("--robust-weight 1.5", &out), 2);
  EXPECT_NE(out.find("--robust-weight"), std::string::npos) << out;
  EXPECT_EQ(run("--robust-ramp 0", &out), 2);
  EXPECT_NE(out.find("--robust-ramp"), std::string::npos) << out;
  EXPECT_EQ(run("--certify maybe", &out), 2);
  EXPECT_NE(out.find("--certify"), std::string::npos) << out;
  EXPECT_EQ(run("--data /nonexistent/rows.csv", &out), 2);
  EXPECT_NE(out.find("/nonexistent/rows.csv"), std::string::npos) << out;
}
#endif
