// NSGA-II bookkeeping and search invariants: the fast sort equals the textbook one,
// crowding, hypervolume against brute force, front members mutually non-dominated,
// reproducibility for a seed whatever the thread count, the default choice rule.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "safescad/synth/rng.hpp"
#include "safescad/synth/search.hpp"

using namespace safescad::synth;

namespace {
std::vector<Point> random_points(size_t n, uint64_t seed, int grid) {
  Rng r(seed);
  std::vector<Point> f(n);
  for (auto& p : f)
    for (auto& x : p) x = grid > 0 ? static_cast<double>(r.below(static_cast<uint32_t>(grid))) : r.uniform();
  return f;
}
// Brute-force hypervolume by coordinate compression (small sets only).
double brute_hv(const std::vector<Point>& pts, const Point& ref) {
  std::vector<double> c[3];
  for (int d = 0; d < 3; ++d) {
    for (const auto& p : pts) c[d].push_back(std::min(p[d], ref[d]));
    c[d].push_back(ref[d]);
    std::sort(c[d].begin(), c[d].end());
    c[d].erase(std::unique(c[d].begin(), c[d].end()), c[d].end());
  }
  double v = 0;
  for (size_t i = 0; i + 1 < c[0].size(); ++i)
    for (size_t j = 0; j + 1 < c[1].size(); ++j)
      for (size_t k = 0; k + 1 < c[2].size(); ++k) {
        const Point mid{(c[0][i] + c[0][i + 1]) / 2, (c[1][j] + c[1][j + 1]) / 2, (c[2][k] + c[2][k + 1]) / 2};
        bool dom = false;
        for (const auto& p : pts) dom = dom || (p[0] <= mid[0] && p[1] <= mid[1] && p[2] <= mid[2]);
        if (dom) v += (c[0][i + 1] - c[0][i]) * (c[1][j + 1] - c[1][j]) * (c[2][k + 1] - c[2][k]);
      }
  return v;
}
const DesignSpace& ds() {
  static const DesignSpace d(load_spec_file(default_spec_path()));
  return d;
}
}  // namespace

TEST(Search, FastSortEqualsTextbookSort) {
  for (int grid : {0, 5, 20}) {
    for (size_t n : {size_t{1}, size_t{2}, size_t{50}, size_t{600}}) {
      const auto f = random_points(n, 100 + n + static_cast<size_t>(grid), grid);
      EXPECT_EQ(nondominated_ranks(f), nondominated_ranks_naive(f)) << "n " << n << " grid " << grid;
    }
  }
  // A correlated cloud with many fronts.
  auto f = random_points(400, 9, 0);
  for (auto& p : f) p[1] = p[0] + 0.1 * p[1], p[2] = p[0] + 0.1 * p[2];
  EXPECT_EQ(nondominated_ranks(f), nondominated_ranks_naive(f));
}

TEST(Search, CrowdingDistance) {
  std::vector<Point> f = {{0, 3, 1}, {1, 2, 1}, {2, 1, 1}, {3, 0, 1}, {1, 2, 1}};
  const auto d = crowding_distance(f, {0, 1, 2, 3, 4});
  EXPECT_TRUE(std::isinf(d[0]));
  EXPECT_TRUE(std::isinf(d[3]));
  EXPECT_NEAR(d[1], 2.0 / 3 + 2.0 / 3, 1e-12);
  EXPECT_NEAR(d[2], 2.0 / 3 + 2.0 / 3, 1e-12);
  EXPECT_EQ(d[4], 0);  // copy of point 1
}

TEST(Search, HypervolumeMatchesBruteForce) {
  EXPECT_DOUBLE_EQ(hypervolume3({{0.5, 0.5, 0.5}}, {1, 1, 1}), 0.125);
  EXPECT_DOUBLE_EQ(hypervolume3({}, {1, 1, 1}), 0);
  EXPECT_DOUBLE_EQ(hypervolume3({{1.5, 0, 0}}, {1, 1, 1}), 0);
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    const auto pts = random_points(6 + seed * 3, seed, seed % 2 ? 0 : 7);
    std::vector<Point> scaled = pts;
    if (seed % 2 == 0)
      for (auto& p : scaled)
        for (auto& x : p) x /= 7;
    EXPECT_NEAR(hypervolume3(scaled, {1, 1, 1}), brute_hv(scaled, {1, 1, 1}), 1e-12) << seed;
  }
}

TEST(Search, FrontIsMutuallyNonDominatedAndReproducible) {
  SearchSettings st;
  st.population = 40;
  st.generations = 15;
  st.seed = 42;
  st.threads = 2;
  const SearchResult a = nsga2(ds(), st);
  ASSERT_FALSE(a.front.empty());
  for (const auto& x : a.front)
    for (const auto& y : a.front) EXPECT_FALSE(dominates(x.f(), y.f()));
  // Every population member is dominated by or equal to some front member.
  for (const auto& p : a.population) {
    bool covered = false;
    for (const auto& x : a.front) covered = covered || dominates(x.f(), p.f()) || x.f() == p.f();
    EXPECT_TRUE(covered);
  }
  // Front values are the exact values of the controllers.
  Evaluator ev(ds());
  for (const auto& x : a.front) {
    const Evaluation e = ev.evaluate(x.options);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(e.value[k], x.value[k]);
  }
  st.threads = 1;
  const SearchResult b = nsga2(ds(), st);
  ASSERT_EQ(a.front.size(), b.front.size());
  for (size_t i = 0; i < a.front.size(); ++i) {
    EXPECT_EQ(a.front[i].options, b.front[i].options);
    EXPECT_EQ(a.front[i].value, b.front[i].value);
  }
  EXPECT_EQ(a.stats.unique_evaluations, b.stats.unique_evaluations);
  EXPECT_LT(a.stats.unique_evaluations, a.stats.evaluations);  // memoisation pays off
  EXPECT_LE(a.max_relative_bound, 1e-10);
  st.seed = 43;
  const SearchResult c = nsga2(ds(), st);
  bool differs = c.front.size() != a.front.size();
  for (size_t i = 0; !differs && i < a.front.size(); ++i) differs = a.front[i].options != c.front[i].options;
  EXPECT_TRUE(differs);
}

TEST(Search, ArchiveVersusPopulationFront) {
  SearchSettings st;
  st.population = 30;
  st.generations = 20;
  st.seed = 8;
  st.archive = false;
  const SearchResult pop = nsga2(ds(), st);
  EXPECT_LE(pop.front.size(), 30u);
  // Population front: members come from the final population.
  for (const auto& x : pop.front) {
    bool found = false;
    for (const auto& p : pop.population) found = found || p.options == x.options;
    EXPECT_TRUE(found);
  }
  st.archive = true;
  const SearchResult arc = nsga2(ds(), st);
  EXPECT_GE(arc.front.size(), pop.front.size());
  EXPECT_GE(arc.stats.hypervolume, pop.stats.hypervolume);
  // Every population-front point is weakly dominated by the archive.
  for (const auto& x : pop.front) {
    bool covered = false;
    for (const auto& a : arc.front) covered = covered || dominates(a.f(), x.f()) || a.f() == x.f();
    EXPECT_TRUE(covered);
  }
  st.archive_limit = 20;
  const SearchResult capped = nsga2(ds(), st);
  EXPECT_LE(capped.front.size(), 25u);
  for (const auto& x : capped.front)
    for (const auto& y : capped.front) EXPECT_FALSE(dominates(x.f(), y.f()));
}

TEST(Search, MoreGenerationsDoNotLoseHypervolume) {
  SearchSettings st;
  st.population = 30;
  st.seed = 5;
  st.generations = 2;
  const double h2 = nsga2(ds(), st).stats.hypervolume;
  st.generations = 25;
  std::vector<double> hv;
  st.on_generation = [&](const SearchProgress& p) { hv.push_back(p.hypervolume); };
  const double h25 = nsga2(ds(), st).stats.hypervolume;
  EXPECT_GE(h25, h2);
  ASSERT_EQ(hv.size(), 25u);
  // (Not monotone per generation: once the first front outgrows the population, crowding
  // truncation may drop members. Over many generations it must still improve.)
  EXPECT_GT(hv.back(), hv.front());
}

TEST(Search, ChooseDefault) {
  std::vector<Individual> front(3);
  front[0].value = {0, 240, 10000};
  front[1].value = {100, 238, 1000};
  front[2].value = {1000, 200, 100};
  EXPECT_EQ(choose_default(front, {}), 1);  // knee
  Choice c;
  c.max_nuisance = 50;
  EXPECT_EQ(choose_default(front, c), 0);
  c = Choice{};
  c.max_risk = 500;
  EXPECT_EQ(choose_default(front, c), 2);
  c.min_progress = 230;
  EXPECT_EQ(choose_default(front, c), -1);
}
