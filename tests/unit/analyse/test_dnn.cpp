// The dnn analyser's run-time parts: int8 kernels (saturation), the model and regions file
// formats and their errors, the k-d tree lookup (against a brute-force leaf search), the
// linear-relaxation bound (against brute-force enumeration of the int8 net), the
// attentiveness model, the analyser itself.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <random>

#include <nlohmann/json.hpp>

#include "safescad/analyse/dnn.hpp"
#include "safescad/learn/dnn_design.hpp"
#include "safescad/result.hpp"

using namespace safescad;
using namespace safescad::analyse;
using namespace safescad::analyse::dnn;

namespace {
/// A tiny hand-made calibrated model: 12 -> 4 -> 8.
Model tiny_model() {
  Model m;
  m.version = "tiny-v1";
  for (int i = 0; i < kInputs; ++i) m.mean[static_cast<size_t>(i)] = 0.0f, m.sd[static_cast<size_t>(i)] = 1.0f;
  Layer a;
  a.w = Mat::Zero(4, kInputs);
  a.b = Vec::Zero(4);
  a.w(0, 0) = 1.0f;   // unit 0 follows input 0
  a.w(1, 0) = -1.0f;  // unit 1 follows -input 0
  a.w(2, 1) = 1.0f;
  a.w(3, 2) = 0.5f;
  Layer b;
  b.w = Mat::Zero(kOutputs, 4);
  b.b = Vec::Zero(kOutputs);
  b.w(1, 0) = 2.0f;  // intention yes grows with input 0
  b.w(0, 1) = 2.0f;  // intention no grows with -input 0
  b.w(2, 2) = 1.0f;
  b.b(3) = 0.5f;
  b.w(7, 3) = 1.0f;
  b.b(6) = 0.25f;
  m.layers = {a, b};
  m.labels.time_lo_s = 2.0, m.labels.time_hi_s = 4.0, m.labels.quality_lo = 0.5, m.labels.quality_hi = 0.7;
  m.labels.time_class_s = {1.8, 2.8, 5.3};
  m.labels.quality_class = {0.3, 0.65, 0.8};
  m.act_range = {2.0f, 2.0f};
  return m;
}

std::string tmp(const std::string& name) { return ::testing::TempDir() + name; }

std::string load_error(const std::string& text) {
  const std::string p = tmp("bad-model.json");
  std::ofstream(p) << text;
  try {
    (void)load_model(p);
  } catch (const StartupError& e) {
    return e.what();
  }
  return "";
}

Decision dec(int i, int t, int q) { return Decision{{i, t, q}}; }

/// Every leaf's half-open cell lo <= x < hi, by walking the tree from the root (for the
/// brute-force searches; independent of Regions::leaf()).
std::vector<std::pair<int, std::pair<Input, Input>>> leaf_cells(const Regions& r) {
  std::vector<std::pair<int, std::pair<Input, Input>>> out;
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<std::pair<int, std::pair<Input, Input>>> todo{{0, {Input::Constant(-inf), Input::Constant(inf)}}};
  while (!todo.empty()) {
    auto [n, box] = todo.back();
    todo.pop_back();
    const Regions::Node& nd = r.nodes[static_cast<size_t>(n)];
    if (nd.dim < 0) {
      out.push_back({n, box});
      continue;
    }
    auto a = box, b = box;
    // (A threshold outside the cell leaves one child empty: lo >= hi.)
    a.second(nd.dim) = std::min(a.second(nd.dim), nd.threshold),
    b.first(nd.dim) = std::max(b.first(nd.dim), nd.threshold);
    todo.push_back({nd.left, a});
    todo.push_back({nd.left + 1, b});
  }
  return out;
}

/// A tree: root splits input 0 at 0.9 (left: an uncertified leaf); its right child splits
/// input 0 at 1.1: [0.9, 1.1) is certified with `d`, above is not.
Regions band_regions(const std::string& version, const Decision& d) {
  Regions r;
  r.model_version = version;
  r.radius = 0.05f;
  r.nodes.resize(5);
  r.nodes[0] = {0, 0.9f, 1, false, {}};
  r.nodes[2] = {0, 1.1f, 3, false, {}};
  r.nodes[3].certified = true, r.nodes[3].allowed = only(d);
  return r;
}

/// A random calibrated net 12 -> h1 -> h2 -> 8 (two hidden layers, so the linear bound
/// back-substitutes through relaxed requantisations), with narrow activation ranges so the
/// saturation at 127 is reached as well as the ReLU kink.
Model random_model(uint64_t seed, int h1 = 6, int h2 = 5) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::normal_distribution<float> N(0.0f, 1.0f);
  Model m = tiny_model();
  m.version = "random-v1";
  const std::array<int, 4> w = {kInputs, h1, h2, kOutputs};
  m.layers.clear();
  for (int l = 0; l < 3; ++l) {
    Layer L;
    L.w = Mat(w[static_cast<size_t>(l) + 1], w[static_cast<size_t>(l)]);
    L.b = Vec(w[static_cast<size_t>(l) + 1]);
    for (int r = 0; r < L.w.rows(); ++r) {
      for (int c = 0; c < L.w.cols(); ++c) L.w(r, c) = N(rng) / std::sqrt(static_cast<float>(L.w.cols()));
      L.b(r) = 0.3f * N(rng);
    }
    m.layers.push_back(L);
  }
  m.act_range = {2.0f, 0.8f, 0.8f};
  return m;
}
}  // namespace

TEST(DnnInt8, RequantisationSaturatesInsteadOfWrapping) {
  EXPECT_EQ(requantise(1000000, 1.0f, -127), 127);
  EXPECT_EQ(requantise(-1000000, 1.0f, -127), -127);
  EXPECT_EQ(requantise(-5, 1.0f, 0), 0);  // ReLU
  EXPECT_EQ(requantise(300, 0.5f, -127), 127);
  EXPECT_EQ(requantise(101, 0.5f, -127), 51);  // 50.5: half away from zero
  EXPECT_EQ(requantise(-101, 0.5f, -127), -51);
  EXPECT_EQ(requantise(102, 0.5f, -127), 51);
}

TEST(DnnInt8, FollowsTheFloatNetAndSaturatesFarOutsideTheCalibratedRange) {
  const Model m = tiny_model();
  const Int8Model q(m);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> U(-1.5f, 1.5f);
  for (int k = 0; k < 200; ++k) {
    Input x;
    for (int i = 0; i < kInputs; ++i) x(i) = U(rng);
    const Vec zf = m.logits(x);
    float zq[kOutputs];
    q.logits(x, zq);
    for (int o = 0; o < kOutputs; ++o) EXPECT_NEAR(zq[o], zf(o), 0.08) << o;
  }
  // Input 0 at 1000: the int8 input saturates at +127 steps (range 2), the intention-yes
  // logit is large and positive (a wrap-around would make it negative).
  Input big = Input::Zero();
  big(0) = 1000.0f;
  float z[kOutputs];
  q.logits(big, z);
  EXPECT_NEAR(z[1], 4.0f, 0.1f);
  EXPECT_NEAR(z[0], 0.0f, 1e-6f);
  EXPECT_EQ(q.decide(big).cls[kIntention], 1);
  big(0) = -1000.0f;
  EXPECT_EQ(q.decide(big).cls[kIntention], 0);
}

TEST(DnnInt8, RefusesAnUncalibratedModel) {
  Model m = tiny_model();
  m.act_range.clear();
  EXPECT_THROW(Int8Model{m}, StartupError);
}

TEST(DnnInt8, CertifiesOnlyBoxesWhoseDecisionCannotChange) {
  const Int8Model q(tiny_model());
  Input c = Input::Zero();
  c(0) = 1.0f;  // intention yes by a margin of ~4 logits
  c(1) = 1.0f;
  const Decision d = q.decide(c);
  EXPECT_TRUE(q.certify(c - Input::Constant(0.2f), c + Input::Constant(0.2f), d));
  // Input 0 crossing zero flips the intention head.
  EXPECT_FALSE(q.certify(c - Input::Constant(1.2f), c + Input::Constant(1.2f), d));
  // A wrong decision is never certified.
  Decision other = d;
  other.cls[kIntention] ^= 1;
  EXPECT_FALSE(q.certify(c - Input::Constant(0.01f), c + Input::Constant(0.01f), other));
}

TEST(DnnInt8, ExhaustiveGridCheckIsExactAndAgreesWithIbp) {
  const Int8Model q(tiny_model());
  Input c = Input::Zero();
  c(0) = 1.0f, c(1) = 1.0f;
  const Decision d = q.decide(c);
  Input lo = c, hi = c;
  lo(0) = 0.8f, hi(0) = 1.2f;  // only input 0 varies: ~26 grid points
  EXPECT_EQ(certify_exhaustive(q, lo, hi, d, 1000), std::optional<bool>(true));
  EXPECT_TRUE(q.certify(lo, hi, d));
  lo(0) = -0.2f;  // crosses zero: the intention head flips
  EXPECT_EQ(certify_exhaustive(q, lo, hi, d, 1000), std::optional<bool>(false));
  EXPECT_FALSE(q.certify(lo, hi, d));
  EXPECT_FALSE(certify_exhaustive(q, c - Input::Constant(0.5f), c + Input::Constant(0.5f), d, 1000).has_value());
}

TEST(DnnModelFile, RoundTripsAndNamesTheBadField) {
  const Model m = tiny_model();
  const std::string p = tmp("tiny.model.json");
  save_model(m, p);
  const Model r = load_model(p);
  EXPECT_EQ(r.version, "tiny-v1");
  EXPECT_EQ(r.layers.size(), 2u);
  EXPECT_TRUE(r.layers[1].w.isApprox(m.layers[1].w));
  EXPECT_EQ(r.act_range, m.act_range);
  EXPECT_EQ(r.labels.time_class_s, m.labels.time_class_s);

  std::ifstream in(p);
  nlohmann::json j;
  in >> j;
  auto with = [&](const std::function<void(nlohmann::json&)>& f) {
    nlohmann::json k = j;
    f(k);
    return load_error(k.dump());
  };
  EXPECT_NE(with([](auto& k) { k["format_version"] = 7; }).find("field 'format_version': 7"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["layers"][0]["weights"].erase(0); }).find("layers[0].weights"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["features"][3] = "blink"; }).find("features[3]"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["normalisation"]["sd"][2] = 0.0; }).find("sd must be > 0"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k.erase("labels"); }).find("labels.time_lo_s"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["feature_set_version"] = 2; }).find("feature_set_version"), std::string::npos);
  EXPECT_NE(with([](auto& k) { k["layers"][0]["w"] = "not a matrix"; }).find("field 'layers[0].w': unknown field"),
            std::string::npos);
  EXPECT_NE(load_error("{nope").find("not JSON"), std::string::npos);
}

TEST(DnnLinearBound, IsSoundAgainstBruteForceOnTheInt8Arithmetic) {
  // Boxes in which 3 inputs vary over a few quantisation steps (the rest fixed): the int8
  // net is run on every grid point; the bound's worst margin never exceeds the smallest
  // margin found, and "certified" implies the exhaustive check says so.
  int boxes = 0, certified = 0, tight = 0, set_certified = 0, set_more = 0;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    const Model m = random_model(seed);
    const Int8Model q(m);
    std::mt19937 rng(static_cast<unsigned>(seed) + 100);
    std::uniform_real_distribution<float> U(-1.5f, 1.5f), W(0.0f, 0.12f);
    for (int k = 0; k < 40; ++k) {
      Input c, lo, hi;
      for (int i = 0; i < kInputs; ++i) c(i) = U(rng);
      lo = hi = c;
      for (int t = 0; t < 3; ++t) {
        const int i = static_cast<int>(rng() % kInputs);
        const float w = W(rng);
        lo(i) = c(i) - w, hi(i) = c(i) + w;
      }
      const Decision d = q.decide(c);
      const Int8Model::LinearBound lb = q.certify_linear(lo, hi, d);
      // A product set holding d plus random other classes (the level proofs' form).
      ClassSets set = only(d);
      for (int h = 0; h < kHeads; ++h) set[static_cast<size_t>(h)] |= static_cast<uint8_t>(rng() % (h == 0 ? 4 : 8));
      const Int8Model::LinearBound ls = q.certify_linear(lo, hi, set);
      bool all_in_set = true;
      // Brute force: per varying input, values one quantisation step apart from lo to hi
      // (and hi itself), so every quantised value of the box is hit; each combination goes
      // through the run time's own path (float input -> quantise -> int8 net).
      std::array<std::vector<float>, kInputs> vals;
      for (int i = 0; i < kInputs; ++i) {
        for (float v = lo(i); v < hi(i); v += q.input_step()) vals[static_cast<size_t>(i)].push_back(v);
        vals[static_cast<size_t>(i)].push_back(hi(i));
      }
      std::array<size_t, kInputs> g{};
      double worst = std::numeric_limits<double>::infinity();
      bool all_d = true;
      for (;;) {
        Input x;
        for (int i = 0; i < kInputs; ++i) x(i) = vals[static_cast<size_t>(i)][g[static_cast<size_t>(i)]];
        float z[kOutputs];
        q.logits(x, z);
        all_d = all_d && dnn::decide(z) == d;
        all_in_set = all_in_set && contains(set, dnn::decide(z));
        for (int h = 0; h < kHeads; ++h) {
          const int o = kHeadOffset[static_cast<size_t>(h)], e = kHeadOffset[static_cast<size_t>(h) + 1];
          for (int r = o; r < e; ++r)
            if (r != o + d.cls[static_cast<size_t>(h)])
              worst = std::min(worst, static_cast<double>(z[o + d.cls[static_cast<size_t>(h)]]) - z[r]);
        }
        int i = 0;
        for (; i < kInputs; ++i) {
          if (g[static_cast<size_t>(i)] + 1 < vals[static_cast<size_t>(i)].size()) {
            ++g[static_cast<size_t>(i)];
            break;
          }
          g[static_cast<size_t>(i)] = 0;
        }
        if (i == kInputs) break;
      }
      ++boxes;
      ASSERT_LE(lb.worst_margin, worst) << "seed " << seed << " box " << k;
      if (lb.certified) {
        ++certified;
        ASSERT_TRUE(all_d) << "seed " << seed << " box " << k;
        ASSERT_EQ(certify_exhaustive(q, lo, hi, d, 1'000'000), std::optional<bool>(true));
      }
      tight += worst - lb.worst_margin < 0.25 * (std::abs(worst) + 0.1);
      if (ls.certified) {
        ++set_certified;
        ASSERT_TRUE(all_in_set) << "set proof, seed " << seed << " box " << k;
        ASSERT_EQ(certify_exhaustive(q, lo, hi, set, 1'000'000), std::optional<bool>(true));
      }
      ASSERT_TRUE(!lb.certified || ls.certified) << "a superset of a proved decision is proved";
      set_more += ls.certified && !lb.certified;
    }
  }
  EXPECT_EQ(boxes, 480);
  EXPECT_GT(certified, 100);                 // not vacuous
  EXPECT_GT(set_more, 10) << set_certified;  // sets are proved where the single decision is not
  EXPECT_GT(tight, 100);                     // and often close to the truth
}

TEST(DnnLinearBound, CertifiesWhereTheDecisionHoldsAndNotWhereItFlips) {
  const Int8Model q(tiny_model());
  Input c = Input::Zero();
  c(0) = 1.0f, c(1) = 1.0f;
  const Decision d = q.decide(c);
  EXPECT_TRUE(q.certify_linear(c - Input::Constant(0.2f), c + Input::Constant(0.2f), d).certified);
  const auto flip = q.certify_linear(c - Input::Constant(1.2f), c + Input::Constant(1.2f), d);
  EXPECT_FALSE(flip.certified);
  EXPECT_LT(flip.worst_margin, 0.0);
  // Input 0 decides the failing (intention) margin: it has the largest split score.
  EXPECT_EQ(std::max_element(flip.split_score.begin(), flip.split_score.end()) - flip.split_score.begin(), 0);
  Decision other = d;
  other.cls[kIntention] ^= 1;
  EXPECT_FALSE(q.certify_linear(c - Input::Constant(0.01f), c + Input::Constant(0.01f), other).certified);
}

TEST(DnnRegions, FindIsATreeDescentThatAgreesWithABruteForceLeafSearch) {
  const Decision d = dec(1, 1, 2);
  Regions r = band_regions("tiny-v1", d);
  Input x = Input::Zero();
  x(0) = 1.0f;
  EXPECT_EQ(r.find(x), 3);
  x(0) = 0.9f;  // the lower bound belongs to the cell
  EXPECT_EQ(r.find(x), 3);
  x(0) = 1.1f;  // the upper one does not
  EXPECT_EQ(r.find(x), -1);
  EXPECT_EQ(r.leaf(x), 4);
  x(0) = 0.5f;
  EXPECT_EQ(r.find(x), -1);
  EXPECT_EQ(r.leaf(x), 1);
  EXPECT_EQ(r.certified_leaves(), 1u);
  EXPECT_EQ(Regions{}.find(x), -1);  // no tree: nothing is certified

  // A random tree of ~1000 nodes (breadth first, children after their parent).
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> U(-2.0f, 2.0f);
  Regions t;
  t.nodes.resize(1);
  for (size_t n = 0; n < t.nodes.size() && t.nodes.size() < 1000; ++n) {
    if (n > 0 && rng() % 4 == 0) continue;  // an early leaf
    Regions::Node& nd = t.nodes[n];
    nd.dim = static_cast<int>(rng() % kInputs);
    nd.threshold = std::round(U(rng) * 4.0f) / 4.0f;  // coarse values: many inputs sit on a threshold
    nd.left = static_cast<int>(t.nodes.size());
    t.nodes.emplace_back();
    t.nodes.emplace_back();
  }
  for (auto& nd : t.nodes)
    if (nd.dim < 0 && rng() % 2)
      nd.certified = true,
      nd.allowed = only(dec(static_cast<int>(rng() % 2), static_cast<int>(rng() % 3), static_cast<int>(rng() % 3)));
  const auto cells = leaf_cells(t);
  ASSERT_GT(cells.size(), 400u);
  for (int k = 0; k < 3000; ++k) {
    Input y;
    for (int i = 0; i < kInputs; ++i) y(i) = k % 2 ? U(rng) : std::round(U(rng) * 4.0f) / 4.0f;
    int found = -1, count = 0;
    for (const auto& [n, box] : cells)
      if ((y.array() >= box.first.array()).all() && (y.array() < box.second.array()).all()) found = n, ++count;
    ASSERT_EQ(count, 1) << "cells must partition the space";
    ASSERT_EQ(t.leaf(y), found);
    ASSERT_EQ(t.find(y), t.nodes[static_cast<size_t>(found)].certified ? found : -1);
  }
}

TEST(DnnRegions, FileRoundTripsAndBadFilesNameTheField) {
  Regions r = band_regions("tiny-v1", dec(1, 2, 0));
  r.nodes[3].allowed = {2, 5, 6};  // a set: intention yes, time fast or slow, quality medium or high
  const std::string p = tmp("tiny.regions.json");
  save_regions(r, p, "test");
  const Regions l = load_regions(p);
  EXPECT_EQ(l.model_version, "tiny-v1");
  EXPECT_FLOAT_EQ(l.radius, 0.05f);
  ASSERT_EQ(l.nodes.size(), r.nodes.size());
  for (size_t i = 0; i < r.nodes.size(); ++i) {
    EXPECT_EQ(l.nodes[i].dim, r.nodes[i].dim) << i;
    EXPECT_EQ(l.nodes[i].left, r.nodes[i].left) << i;
    EXPECT_EQ(l.nodes[i].certified, r.nodes[i].certified) << i;
    if (r.nodes[i].dim >= 0) {
      EXPECT_EQ(l.nodes[i].threshold, r.nodes[i].threshold) << i;
    }
    if (r.nodes[i].certified) {
      EXPECT_EQ(l.nodes[i].allowed, r.nodes[i].allowed) << i;
    }
  }

  std::ifstream in(p);
  nlohmann::json j;
  in >> j;
  auto error = [&](const std::function<void(nlohmann::json&)>& f) -> std::string {
    nlohmann::json k = j;
    f(k);
    std::ofstream(p) << k.dump();
    try {
      (void)load_regions(p);
    } catch (const StartupError& e) {
      return e.what();
    }
    return "(loaded)";
  };
  auto names = [](const std::string& what, const std::string& field) {
    return what.find(field) != std::string::npos ? ::testing::AssertionSuccess()
                                                 : ::testing::AssertionFailure() << what;
  };
  EXPECT_TRUE(names(error([](auto& k) { k["format_version"] = 1; }), "field 'format_version': 1"));
  EXPECT_TRUE(names(error([](auto& k) { k["format"] = "other"; }), "field 'format'"));
  EXPECT_TRUE(names(error([](auto& k) { k["radius"] = -1.0; }), "field 'radius'"));
  EXPECT_TRUE(names(error([](auto& k) { k.erase("radius"); }), "field 'radius': missing"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"].erase("left"); }), "field 'nodes.left': missing"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["dim"][0] = 12; }), "field 'nodes[0].dim': 12"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["left"][2] = 1; }), "field 'nodes[2].left'"));  // points backwards
  EXPECT_TRUE(
      names(error([](auto& k) { k["nodes"]["left"][2] = 4; }), "field 'nodes[2].left'"));  // right child missing
  EXPECT_TRUE(
      names(error([](auto& k) { k["nodes"]["left"][0] = 2; }), "field 'nodes[1]': has 0 parents"));  // not a tree
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["classes"][3] = 256; }), "field 'nodes[3].classes': 256"));
  EXPECT_TRUE(
      names(error([](auto& k) { k["nodes"]["classes"][3] = 3; }), "field 'nodes[3].classes': 3 (no class of head 1)"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["classes"][3] = 0xFC; }), "(no class of head 0)"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["classes"][0] = 4; }), "field 'nodes[0].classes'"));  // inner node
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"].erase("classes"); }), "field 'nodes.classes': missing"));
  EXPECT_TRUE(names(error([](auto& k) { k["format_version"] = 2; }), "field 'format_version': 2 (this build reads 3)"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["threshold"].erase(1); }), "field 'nodes'"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["dim"] = nlohmann::json::array(); }), "field 'nodes.dim'"));
  EXPECT_TRUE(names(error([](auto& k) { k["nodes"]["threshold"][0] = "x"; }), "field 'nodes.threshold'"));
  EXPECT_EQ(error([](auto&) {}), "(loaded)");
}

TEST(DnnAttentiveness, MapsPredictionsSpeedAndRobustnessToALevel) {
  const LabelInfo li = tiny_model().labels;  // time classes 1.8 / 2.8 / 5.3 s, quality 0.3 / 0.65 / 0.8
  AttentivenessThresholds t;                 // A: <= 3.5..3.0 s and q >= 0.6; S: <= 6.0..5.0 s and q >= 0.2
  t.semi_max_time_s = {6.0, 5.0};
  t.attentive_min_quality = 0.6;
  t.semi_min_quality = 0.2;
  EXPECT_EQ(attentiveness(dec(0, 0, 2), li, 30, true, t), Level::Inattentive);  // no intention
  EXPECT_EQ(attentiveness(dec(1, 0, 2), li, 60, true, t), Level::Attentive);
  EXPECT_EQ(attentiveness(dec(1, 1, 1), li, 60, true, t), Level::Attentive);
  EXPECT_EQ(attentiveness(dec(1, 1, 0), li, 60, true, t), Level::Semi);  // poor quality
  // A slow take-over (5.3 s) is acceptable as S at 30 km/h but not at 60 km/h.
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 30, true, t), Level::Semi);
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 60, true, t), Level::Inattentive);
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 40, true, t), Level::Semi);         // limit 5.67 s at 40 km/h
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 55, true, t), Level::Inattentive);  // limit 5.17 s
  // Outside every verified region: one level lower.
  EXPECT_EQ(attentiveness(dec(1, 0, 2), li, 60, false, t), Level::Semi);
  EXPECT_EQ(attentiveness(dec(1, 2, 2), li, 30, false, t), Level::Inattentive);
  EXPECT_EQ(attentiveness(dec(0, 0, 2), li, 30, false, t), Level::Inattentive);
  EXPECT_DOUBLE_EQ(interpolate({3.5, 3.0}, {30, 60}, 45), 3.25);
  EXPECT_DOUBLE_EQ(interpolate({3.5, 3.0}, {30, 60}, 0), 3.5);
  EXPECT_DOUBLE_EQ(interpolate({3.5, 3.0}, {30, 60}, 120), 3.0);
}

TEST(DnnSettings, ValidatesTheSection) {
  auto err = [](const std::string& text) {
    ConfigReader c = ConfigReader::from_string(text, "t.toml");
    try {
      (void)load_dnn_settings(c);
      c.finish();
    } catch (const StartupError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(err(""), "");
  EXPECT_NE(err("speeds_kmh = [30.0]").find("speeds_kmh"), std::string::npos);
  EXPECT_NE(err("attentive_max_time_s = [3.0, 4.0]").find("must not grow with speed"), std::string::npos);
  EXPECT_NE(err("semi_max_time_s = [2.0, 2.0]").find("attentive_max_time_s <= semi_max_time_s"), std::string::npos);
  EXPECT_NE(err("model = \"\"").find("model"), std::string::npos);
  EXPECT_NE(err("modle = \"x\"").find("modle"), std::string::npos);
  EXPECT_EQ(err("robustness = \"proof\""), "");
  EXPECT_NE(err("robustness = \"maybe\"").find("key 'robustness': \"maybe\""), std::string::npos);
}

TEST(DnnAnalyserTest, RunTimeProofModeProvesTheInputsOwnNeighbourhood) {
  const Model m = tiny_model();
  Regions none;  // no certified cell: only the run-time proof can make an input robust
  none.model_version = m.version;
  none.radius = 0.05f;
  DnnSettings s;
  s.debounce = 1;
  s.debounce_s = 0.0;
  s.robustness = "proof";
  DnnAnalyser a(m, none, s);
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  f.value[0] = 1.0, f.value[1] = 1.0, f.value[2] = 2.0;  // far from every boundary: robust, A
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 60.0;
  msg::SensorSample latest{};
  Assessment x = a.assess(f, latest);
  EXPECT_TRUE(x.robust);
  EXPECT_EQ(x.level, Level::Attentive);
  // Input 0 within the radius of 0 (where the intention head flips): not robust, and a
  // perturbation of 0.05 does flip it, so the answer is right, not just cautious.
  f.value[0] = 0.02;
  x = a.assess(f, latest);
  EXPECT_FALSE(x.robust);
  const Int8Model q(m);
  Input y = m.normalise(f);
  const Decision d = q.decide(y);
  y(0) -= 0.05f;
  EXPECT_FALSE(q.decide(y) == d);
  // The same inputs in regions mode are both outside (no cells).
  s.robustness = "regions";
  f.value[0] = 1.0;
  EXPECT_FALSE(DnnAnalyser(m, none, s).assess(f, latest).robust);
}

TEST(DnnAnalyserTest, RunTimeProofModeAlsoNeedsTheLevelToHoldOverTheSpeedsTheRadiusAllows) {
  const Model m = tiny_model();
  Regions none;
  none.model_version = m.version;
  none.radius = 0.05f;  // speed sd 1 km/h: +- 0.05 km/h
  DnnSettings s;
  s.debounce = 1;
  s.debounce_s = 0.0;
  s.robustness = "proof";
  s.thresholds.attentive_max_time_s = {3.0, 2.5};  // a medium take-over (2.8 s) is A below 42 km/h
  DnnAnalyser a(m, none, s);
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  f.value[0] = 1.0, f.value[1] = 0.0,
  f.value[2] = 2.0;  // intention yes, time medium, quality high: far from boundaries
  msg::SensorSample latest{};
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 50.0;
  Assessment x = a.assess(f, latest);
  EXPECT_TRUE(x.robust);
  EXPECT_EQ(x.level, Level::Semi);
  // At 42 km/h the decision is as safe, but 0.05 km/h faster the same decision is S.
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 42.0;
  x = a.assess(f, latest);
  EXPECT_FALSE(x.robust);
  EXPECT_EQ(attentiveness(Int8Model(m).decide(m.normalise(f)), m.labels, 42.0, true, s.thresholds), Level::Attentive);
  EXPECT_EQ(attentiveness(Int8Model(m).decide(m.normalise(f)), m.labels, 42.05, true, s.thresholds), Level::Semi);
}

TEST(DnnAnalyserTest, PublishesPredictionsAndGoesUnknownWithoutFeatures) {
  Model m = tiny_model();
  Input c = Input::Zero();
  c(0) = 1.0f, c(1) = 1.0f;
  Regions r = band_regions(m.version, Int8Model(m).decide(c));  // certified: 0.9 <= x0 < 1.1
  DnnSettings s;
  s.robustness = "regions";  // the design-time cells decide (the default proves at run time)
  s.debounce = 1;
  s.debounce_s = 0.0;
  DnnAnalyser a(m, r, s);
  EXPECT_EQ(a.name(), "dnn");
  EXPECT_EQ(a.model_version(), "tiny-v1");
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  f.value[0] = 1.0, f.value[1] = 1.0;
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 0.0;  // also input 7 = 0
  msg::SensorSample latest{};
  Assessment x = a.assess(f, latest);
  EXPECT_TRUE(x.robust);
  EXPECT_GT(x.intention, 0.85f);  // logits 2 vs 0
  EXPECT_GT(x.takeover_time_s, 0.0f);
  EXPECT_GT(x.takeover_quality, 0.0f);
  EXPECT_NE(x.level, Level::Unknown);
  f.value[0] = 1.5;
  x = a.assess(f, latest);
  EXPECT_FALSE(x.robust);
  f.value[0] = -2.0;  // intention no
  x = a.assess(f, latest);
  EXPECT_EQ(x.level, Level::Inattentive);
  EXPECT_LT(x.intention, 0.1f);
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = i < 3 ? 30 : 0;
  EXPECT_EQ(a.assess(f, latest).level, Level::Unknown);
  r.model_version = "other";
  EXPECT_THROW(DnnAnalyser(m, r, s), StartupError);
}

TEST(DnnAnalyserTest, OutsideTheRegionsTheLevelIsOneLowerUnlessSwitchedOff) {
  const Model m = tiny_model();
  Regions none;
  none.model_version = m.version;  // no tree: no certified cell at all
  DnnSettings s;
  s.robustness = "regions";
  s.debounce = 1;
  s.debounce_s = 0.0;
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  f.value[0] = 1.0, f.value[1] = 1.0, f.value[2] = 2.0;  // intention yes, time medium, quality high
  f.value[static_cast<size_t>(Feature::SpeedMeanKmh)] = 60.0;
  msg::SensorSample latest{};
  const Decision d = Int8Model(m).decide(m.normalise(f));
  const Level raw = attentiveness(d, m.labels, 60.0, true, s.thresholds);
  ASSERT_EQ(raw, Level::Attentive);
  DnnAnalyser lowered(m, none, s);
  EXPECT_EQ(lowered.assess(f, latest).level, Level::Semi);
  s.lower_outside_regions = false;
  DnnAnalyser flag_only(m, none, s);
  const Assessment a = flag_only.assess(f, latest);
  EXPECT_EQ(a.level, Level::Attentive);
  EXPECT_FALSE(a.robust);
}

// Re-proves every certified cell of a regions file against its int8 model, on the box the
// verifier proved: the cell widened by r' = widened_radius(radius) (+-inf stays: beyond +-127.5
// input steps every input quantises like the clamp value; the bound is not monotone in the
// box, so it must be the same box). Returns the number of cells re-proved; `uniform` counts
// those whose decisions give one level at any speed.
namespace {
size_t reprove_certified_cells(const Regions& r, const Model& m, size_t& uniform) {
  const Int8Model q(m);
  EXPECT_EQ(r.model_version, m.version);
  const float lim = 127.5f * q.input_step();
  const float e = static_cast<float>(widened_radius(r.radius));
  size_t certified = 0;
  uniform = 0;
  for (const auto& [n, box] : leaf_cells(r)) {
    const Regions::Node& nd = r.nodes[static_cast<size_t>(n)];
    if (!nd.certified) continue;
    const Input lo = box.first.array() - e, hi = box.second.array() + e;
    EXPECT_TRUE(contains(nd.allowed, q.decide(0.5f * (box.first.cwiseMax(-lim) + box.second.cwiseMin(lim))))) << n;
    // A single decision may have been proved by the interval bound (sometimes tighter).
    bool single = true;
    Decision only_d;
    for (int h = 0; h < kHeads; ++h) {
      const unsigned b = nd.allowed[static_cast<size_t>(h)];
      single = single && (b & (b - 1)) == 0;
      only_d.cls[static_cast<size_t>(h)] = b == 4 ? 2 : b == 2 ? 1 : 0;
    }
    EXPECT_TRUE((single && q.certify(lo, hi, only_d)) || q.certify_linear(lo, hi, nd.allowed).certified ||
                certify_exhaustive(q, lo, hi, nd.allowed, 4096).value_or(false))
        << r.model_version << " cell " << n;
    ++certified;
    if (uniform_level(nd.allowed, m.labels, 0.0, 300.0, AttentivenessThresholds{}) != Level::Unknown) ++uniform;
  }
  return certified;
}
}  // namespace

TEST(DnnAnalyserTest, ShippedModelAndRegionsLoadAndAgree) {
  DnnAnalyser a{DnnSettings{}};
  EXPECT_EQ(a.model_version(), "takeover-v3");
  EXPECT_EQ(a.model().layers.size(), 3u);
  EXPECT_TRUE(a.model().baseline.enabled) << "the shipped model carries the per-driver baseline";
  const Regions& r = a.regions();
  EXPECT_EQ(r.model_version, "takeover-v3");
  EXPECT_GT(r.radius, 0.0f);
  ASSERT_GT(r.nodes.size(), 1u);
  // Every certified cell of the shipped files is re-proved here: the default model's and the
  // IBP-trained one's.
  size_t uniform = 0;
  const size_t certified = reprove_certified_cells(r, a.model(), uniform);
  std::printf("takeover-v3: %zu certified cells re-proved, %zu of one level at any speed\n", certified, uniform);
  const Regions ri = load_regions(resolve_path("models/takeover-v2-ibp.regions.json"));
  const Model mi = load_model(resolve_path("models/takeover-v2-ibp.model.json"));
  ASSERT_FLOAT_EQ(ri.radius, 0.02f);
  size_t uniform_ibp = 0;
  EXPECT_GT(reprove_certified_cells(ri, mi, uniform_ibp), 100u);  // the shipped IBP cells exist
  EXPECT_GT(uniform_ibp, 0u);
}

TEST(DnnAttentiveness, UniformLevelOfASetAndRobustLevelOfAnInput) {
  const LabelInfo li = tiny_model().labels;  // time classes 1.8 / 2.8 / 5.3 s, quality 0.3 / 0.65 / 0.8
  AttentivenessThresholds t;
  t.semi_max_time_s = {6.0, 5.0};
  t.attentive_min_quality = 0.6;
  t.semi_min_quality = 0.2;
  EXPECT_EQ(uniform_level({2, 1, 4}, li, 60, 60, t), Level::Attentive);
  EXPECT_EQ(uniform_level({2, 3, 6}, li, 30, 60, t), Level::Attentive);    // fast or medium, medium or high quality
  EXPECT_EQ(uniform_level({2, 3, 7}, li, 30, 60, t), Level::Unknown);      // low quality makes it S
  EXPECT_EQ(uniform_level({1, 7, 7}, li, 0, 300, t), Level::Inattentive);  // no intention: I whatever else
  EXPECT_EQ(uniform_level({3, 1, 4}, li, 60, 60, t), Level::Unknown);
  // A slow take-over: S at 30 km/h, I at 60: one level only on a narrow speed range.
  EXPECT_EQ(uniform_level({2, 4, 4}, li, 30, 35, t), Level::Semi);
  EXPECT_EQ(uniform_level({2, 4, 4}, li, 52, 60, t), Level::Inattentive);
  EXPECT_EQ(uniform_level({2, 4, 4}, li, 30, 60, t), Level::Unknown);
  // robust_level: the cell [0.9, 1.1) in input 0 holds {yes} x {slow} x {high}; speed sd
  // 10 km/h and radius 0.05: +-0.5 km/h.
  Regions r = band_regions("tiny-v1", dec(1, 2, 2));
  Input x = Input::Zero();
  x(0) = 1.0f;
  EXPECT_TRUE(robust_level(r, x, true, 35.0, 10.0, li, t));
  EXPECT_TRUE(robust_level(r, x, true, 59.0, 10.0, li, t));
  // At 40 km/h the S limit is 5.67 s; it reaches 5.3 s at 51 km/h: within 0.5 km/h not robust.
  EXPECT_TRUE(robust_level(r, x, true, 50.0, 10.0, li, t));
  EXPECT_FALSE(robust_level(r, x, true, 51.0, 10.0, li, t));
  EXPECT_TRUE(robust_level(r, x, true, 50.9, 1.0, li, t));   // +-0.05 km/h does not reach the limit
  EXPECT_TRUE(robust_level(r, x, false, 0.0, 10.0, li, t));  // unknown speed: the fastest, I
  x(0) = 1.2f;
  EXPECT_FALSE(robust_level(r, x, true, 35.0, 10.0, li, t));  // outside the certified cell
}
