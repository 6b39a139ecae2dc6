// Complete fronts (docs/synthesis.md, "Complete fronts"): the enumeration is exactly one
// controller per equivalence class, the exhaustive front is refused on large spaces, the
// default search reaches the exact front of enumerable instances, every hand-written
// stateless controller and ladder is weakly dominated by the default search's front on
// the default, a (3,3,2) and a four-level three-speed instance, the weighted-sum seeds,
// the epsilon-grid cap's guarantee and the `dominated` command.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/synth/commands.hpp"
#include "safescad/synth/complete.hpp"
#include "safescad/synth/export.hpp"
#include "safescad/synth/rng.hpp"

using namespace safescad::synth;
namespace fs = std::filesystem;

namespace {
fs::path tmp(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("synth-complete-test-" + name);
  fs::remove_all(p);
  return p;
}
const DesignSpace& default_ds() {
  static const DesignSpace d(load_spec_file(default_spec_path()));
  return d;
}
// The search as `safescad-synth search` runs it by default (100 x 100, seed 1, structural
// seeds, local search with the default budget).
SearchResult default_search(const DesignSpace& ds, uint64_t seed = 1, int archive_limit = 10000) {
  SearchSettings st;
  st.archive_limit = archive_limit;
  st.seed = seed;
  st.seeds = structural_seeds(ds).all;
  st.local_search_budget = kDefaultLocalSearchBudget;
  return nsga2(ds, st);
}
bool is_stateless(const DesignSpace& ds, const Options& o) {
  const int C = ds.combinations();
  for (int l = 1; l < ds.dims().levels; ++l)
    for (int k = 1; k < C; ++k)
      if (o[static_cast<size_t>((l - 1) * C + k)] != o[static_cast<size_t>((l - 1) * C)]) return false;
  return true;
}
void expect_families_dominated(const DesignSpace& ds, const SearchResult& r) {
  const Normalisation norm = Normalisation::from_spec(ds.spec());
  Evaluator ev(ds);
  std::vector<Options> family = stateless_controllers(ds, 1000000);
  for (auto& o : ladder_controllers(ds)) family.push_back(std::move(o));
  ASSERT_FALSE(family.empty());
  int undominated = 0;
  for (const auto& o : family) {
    const Evaluation e = ev.evaluate(o);
    if (!weakly_dominated_by(r.front, e.value, e.bound, norm).dominated) {
      ++undominated;
      ADD_FAILURE() << ds.spec().id << ": " << format_options(o) << " is not weakly dominated by the front";
    }
  }
  EXPECT_EQ(undominated, 0) << "of " << family.size();
}
}  // namespace

TEST(Complete, EnumerationIsOneControllerPerEquivalenceClass) {
  // Brute force over all 4^8 option vectors of the (3,1,2) instance.
  const DesignSpace ds(make_scaled_spec(3, 1, 2));
  std::set<std::string> keys;
  Options o(static_cast<size_t>(ds.option_count()), 0);
  for (long code = 0; code < 65536; ++code) {
    long c = code;
    for (auto& x : o) {
      x = static_cast<uint16_t>(c % 4);
      c /= 4;
    }
    keys.insert(ds.equivalence_key(o));
  }
  std::set<std::string> seen;
  long n = 0;
  enumerate_controllers(ds, [&](const Options& x) {
    ++n;
    EXPECT_TRUE(seen.insert(ds.equivalence_key(x)).second) << "class visited twice: " << format_options(x);
    const auto used = ds.reachable_options(x);
    for (size_t i = 0; i < x.size(); ++i)
      if (!used[i]) {
        EXPECT_EQ(x[i], 0);
      }
    return true;
  });
  EXPECT_EQ(static_cast<size_t>(n), keys.size());
  EXPECT_EQ(seen, keys);
  EXPECT_EQ(count_controllers(ds, 100), 101);  // counting stops at limit + 1
  // A perception-aware space enumerates too (classes are of its own chains).
  Spec ps = make_scaled_spec(2, 1, 2);
  ps.perception = identity_perception(ps, 0.1);
  const DesignSpace pds(ps);
  std::set<std::string> pk;
  enumerate_controllers(pds, [&](const Options& x) { return pk.insert(pds.equivalence_key(x)).second; });
  EXPECT_EQ(static_cast<long>(pk.size()), count_controllers(pds, 1000000));
}

TEST(Complete, ExhaustiveRefusesALargeSpaceNamingItsSize) {
  ExhaustiveSettings ex;
  ex.max_controllers = 1000;
  try {
    exhaustive_front(default_ds(), ex);
    FAIL() << "the default instance was enumerated";
  } catch (const DesignSpaceTooLarge& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("more than 1000 controllers"), std::string::npos) << m;
    EXPECT_NE(m.find("8^16"), std::string::npos) << m;
  }
}

// The goal of issue 13 on instances small enough to know the exact front.
TEST(Complete, DefaultSearchReachesTheExactFrontOfEnumerableInstances) {
  for (auto [n, m, q] : {std::tuple{3, 1, 2}, {2, 2, 2}, {2, 1, 3}, {4, 1, 1}}) {
    const DesignSpace ds(make_scaled_spec(n, m, q));
    const ExhaustiveResult exact = exhaustive_front(ds, {});
    for (const auto& x : exact.front)
      for (const auto& y : exact.front) ASSERT_FALSE(dominates(x.f(), y.f()));
    // The (3,1,2) exact front has 12,861 points (of 32,821 controllers): more than the
    // default archive cap of 10,000, which then keeps its documented epsilon-grid instead.
    const int cap = exact.front.size() > 10000 ? 20000 : 10000;
    const SearchResult r = default_search(ds, 1, cap);
    const FrontComparison c = compare_to_exact(exact.front, r.front, Normalisation::from_spec(ds.spec()));
    EXPECT_GE(c.fraction, 0.99) << ds.spec().id << ": " << c.found_points << " of " << c.exact_points;
    EXPECT_GE(c.hv_ratio, 0.9999) << ds.spec().id;
    // Nothing the search found beats the exact front.
    for (const auto& x : r.front)
      for (const auto& e : exact.front) ASSERT_FALSE(dominates(x.f(), e.f())) << ds.spec().id;
  }
}

TEST(Complete, HandWrittenFamiliesAreDominatedOnTheDefaultInstance) {
  const SearchResult r = default_search(default_ds());
  expect_families_dominated(default_ds(), r);
  // The examples of the issue: one alert at S, both at I, with and without slowing down.
  const DesignSpace& ds = default_ds();
  const Normalisation norm = Normalisation::from_spec(ds.spec());
  Evaluator ev(ds);
  for (const char* c :
       {"4,4,4,4,4,4,4,4,6,6,6,6,6,6,6,6", "4,4,4,4,4,4,4,4,7,7,7,7,7,7,7,7", "2,2,2,2,2,2,2,2,6,6,6,6,6,6,6,6"}) {
    const Options o = parse_options(c, ds);
    const Evaluation e = ev.evaluate(o);
    EXPECT_TRUE(weakly_dominated_by(r.front, e.value, e.bound, norm).dominated) << c;
  }
}

TEST(Complete, HandWrittenFamiliesAreDominatedOnThreeAlertsAndFourLevelsThreeSpeeds) {
  for (auto [n, m, q] : {std::tuple{3, 3, 2}, {4, 2, 3}}) {
    const DesignSpace ds(make_scaled_spec(n, m, q));
    expect_families_dominated(ds, default_search(ds));
  }
}

TEST(Complete, SeedFamilies) {
  const DesignSpace& ds = default_ds();
  const auto sl = stateless_controllers(ds, 1000);
  EXPECT_EQ(sl.size(), 64u);  // 8 options at S x 8 at I
  for (const auto& o : sl) EXPECT_TRUE(is_stateless(ds, o));
  EXPECT_TRUE(stateless_controllers(ds, 63).empty());
  const auto lad = ladder_controllers(ds);
  EXPECT_LE(lad.size(), 2u * 12 * 12);
  std::set<Options> ls(lad.begin(), lad.end());
  EXPECT_EQ(ls.size(), lad.size());
  // Escalate at S and I over acoustic -> acoustic+haptic, keeping the speed: from 00 (k = 0)
  // to 10 (k = 4), from 10 to 11 (k = 6), from 11 staying (k = 6); speed kept.
  Options esc(16);
  for (int l = 0; l < 2; ++l)
    for (int k = 0; k < 8; ++k) {
      const int a = k / 2, v = k % 2;
      const int rung = a == 3 ? 2 : (a & 2) ? 1 : 0;  // ladder 0 < {a1} < {a1, a2}
      const int next = std::min(rung + 1, 2);
      esc[static_cast<size_t>(l * 8 + k)] = static_cast<uint16_t>((next == 0 ? 0 : next == 1 ? 2 : 3) * 2 + v);
    }
  EXPECT_TRUE(ls.count(esc)) << format_options(esc);
  for (const auto& o : lad) ds.check(o);
  // Weighted-sum optima: stateless (the CTMDP's improvement step picks one target per
  // level), and among them the risk-only one is the most cautious stateless controller.
  const WeightedSumSeeds w = weighted_sum_controllers(ds, 8);
  EXPECT_TRUE(w.skipped.empty());
  EXPECT_EQ(w.weights, 45);
  EXPECT_EQ(w.failed, 0);
  ASSERT_GE(w.controllers.size(), 3u);
  for (const auto& o : w.controllers) EXPECT_TRUE(is_stateless(ds, o)) << format_options(o);
  // Every weighted-sum seed is weakly Pareto-optimal among the stateless controllers for
  // the long run: none is dominated by a stateless one by more than the finite-horizon
  // transient allows (checked on the exact 4 h values: not strictly dominated at all).
  Evaluator ev(ds);
  std::vector<Individual> st;
  for (const auto& o : sl) st.push_back(Individual{o, ev.evaluate(o).value, {}});
  const auto sf = nondominated_union({}, st);
  int on_front = 0;
  for (const auto& o : w.controllers) {
    const auto v = ev.evaluate(o).value;
    for (const auto& x : sf) on_front += x.value == v;
  }
  EXPECT_GE(on_front, static_cast<int>(w.controllers.size()) - 1);
  // Refused where an MDP policy is not a controller.
  Spec ps = ds.spec();
  ps.perception = identity_perception(ps, 0.1);
  EXPECT_NE(weighted_sum_controllers(DesignSpace(ps)).skipped.find("perception"), std::string::npos);
  Spec ms = ds.spec();
  ms.mrm = Mrm{number(15), 5};
  EXPECT_NE(weighted_sum_controllers(DesignSpace(ms)).skipped.find("MRM"), std::string::npos);
  // Seeding stays correct there: stateless and ladders are still controllers, evaluated
  // exactly in the MRM-aware chain.
  const DesignSpace mds(ms);
  const Seeds sd = structural_seeds(mds);
  EXPECT_EQ(sd.weighted, 0);
  EXPECT_GT(sd.stateless, 0);
  SearchSettings s;
  s.population = 10;
  s.generations = 1;
  s.seeds = sd.all;
  const SearchResult r = nsga2(mds, s);
  Evaluator mev(mds);
  for (const auto& x : r.front) EXPECT_EQ(mev.evaluate(x.options).value, x.value);
}

TEST(Complete, LocalSearchOnlyImprovesAndConverges) {
  const DesignSpace ds(make_scaled_spec(2, 1, 3));
  SearchSettings st;
  st.population = 10;
  st.generations = 2;
  const SearchResult base = nsga2(ds, st);
  st.local_search_budget = 1000000;
  const SearchResult r = nsga2(ds, st);
  EXPECT_TRUE(r.local.converged);
  EXPECT_GT(r.local.entered, 0);
  EXPECT_GE(r.stats.hypervolume, base.stats.hypervolume);
  for (const auto& x : base.front) {
    bool covered = false;
    for (const auto& y : r.front) covered = covered || dominates(y.f(), x.f()) || y.f() == x.f();
    EXPECT_TRUE(covered);
  }
  // Converged: no single-option neighbour of any member enters the front.
  Evaluator ev(ds);
  for (const auto& x : r.front) {
    const auto used = ds.reachable_options(x.options);
    for (size_t j = 0; j < x.options.size(); ++j)
      for (int c = 0; used[j] && c < ds.combinations(); ++c) {
        Options y = x.options;
        y[j] = static_cast<uint16_t>(c);
        const auto v = ev.evaluate(y).value;
        const Point f{v[0], -v[1], v[2]};
        for (const auto& z : r.front) ASSERT_FALSE(dominates(f, z.f()));
      }
  }
  // Thread count does not change the result.
  st.threads = 1;
  const SearchResult one = nsga2(ds, st);
  ASSERT_EQ(one.front.size(), r.front.size());
  for (size_t i = 0; i < r.front.size(); ++i) EXPECT_EQ(one.front[i].options, r.front[i].options);
}

TEST(Complete, EpsilonGridCapKeepsAMemberWithinEpsilonOfEveryDroppedOne) {
  const DesignSpace ds(make_scaled_spec(3, 1, 2));
  const ExhaustiveResult exact = exhaustive_front(ds, {});
  const Normalisation norm = Normalisation::from_spec(ds.spec());
  for (size_t keep : {size_t{50}, size_t{500}, size_t{5000}}) {
    std::vector<Individual> f = exact.front;
    double eps = 0;
    epsilon_grid_thin(f, keep, norm, eps);
    EXPECT_LE(f.size(), keep);
    EXPECT_GT(eps, 0);
    for (const auto& p : exact.front) {
      const Point pn = norm(p.value);
      bool near = false;
      for (const auto& k : f) {
        const Point kn = norm(k.value);
        near = near || (kn[0] <= pn[0] + eps && kn[1] <= pn[1] + eps && kn[2] <= pn[2] + eps);
      }
      ASSERT_TRUE(near) << "keep " << keep << " eps " << eps;
    }
  }
  // A search that hits the cap reports its grid; one that does not has the exact front.
  SearchSettings st;
  st.population = 30;
  st.generations = 20;
  st.archive_limit = 20;
  const SearchResult r = nsga2(default_ds(), st);
  EXPECT_LE(r.front.size(), 25u);
  EXPECT_GT(r.archive_epsilon, 0);
  st.archive_limit = 100000;
  EXPECT_EQ(nsga2(default_ds(), st).archive_epsilon, 0);
}

TEST(Complete, DominatedCommand) {
  const DesignSpace& ds = default_ds();
  // A one-member front written like search does: the stateless "acoustic at S, both and
  // slow at I" controller.
  const Options member = parse_options("4,4,4,4,4,4,4,4,7,7,7,7,7,7,7,7", ds);
  Evaluator ev(ds);
  const Evaluation e = ev.evaluate(member);
  SearchResult res;
  res.front.push_back(Individual{member, e.value, e.bound});
  const fs::path dir = tmp("front");
  nlohmann::ordered_json meta;
  meta["perception"] = nullptr;
  meta["mrm"] = nullptr;
  write_front(dir.string(), ds, res, 0, meta.dump());
  DominatedOptions o;
  o.front_dir = dir.string();
  o.controllers = {"4,4,4,4,4,4,4,4,7,7,7,7,7,7,7,7"};
  std::ostringstream log;
  EXPECT_EQ(dominated_command(o, log), 0) << log.str();
  EXPECT_NE(log.str().find("weakly dominated by member 0"), std::string::npos) << log.str();
  EXPECT_NE(log.str().find("the same objectives"), std::string::npos) << log.str();
  // Same S options, I without slowing down: more risk and more progress -> not dominated;
  // do-nothing: nuisance 0 -> not dominated.
  o.controllers = {"0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0"};
  std::ostringstream log2;
  EXPECT_EQ(dominated_command(o, log2), 4);
  EXPECT_NE(log2.str().find("NOT weakly dominated"), std::string::npos) << log2.str();
  EXPECT_NE(log2.str().find("--seed-controllers"), std::string::npos) << log2.str();
  // A member beaten with margins: the front of the default search dominates the
  // stateless controller and says by how much.
  {
    const SearchResult r = default_search(ds);
    const fs::path d2 = tmp("front-search");
    write_front(d2.string(), ds, r, -1, meta.dump());
    DominatedOptions o2;
    o2.front_dir = d2.string();
    const fs::path list = tmp("list.txt");
    // The stateless examples are front members themselves; a random controller is beaten.
    Rng rng(5);
    const Normalisation norm = Normalisation::from_spec(ds.spec());
    std::string beaten;
    for (int k = 0; k < 100 && beaten.empty(); ++k) {
      Options x(16);
      for (auto& v : x) v = static_cast<uint16_t>(rng.below(8));
      const Evaluation ex = ev.evaluate(x);
      const DominanceVerdict d = weakly_dominated_by(r.front, ex.value, ex.bound, norm);
      if (d.dominated && !d.equal) beaten = format_options(x);
    }
    ASSERT_FALSE(beaten.empty());
    std::ofstream(list)
        << "# hand-written\n4,4,4,4,4,4,4,4,6,6,6,6,6,6,6,6\n\n2,2,2,2,2,2,2,2,6,6,6,6,6,6,6,6  # haptic at S\n"
        << beaten << "\n";
    o2.controllers_path = list.string();
    std::ostringstream log3;
    EXPECT_EQ(dominated_command(o2, log3), 0) << log3.str();
    EXPECT_NE(log3.str().find("3 of 3 controllers weakly dominated"), std::string::npos) << log3.str();
    EXPECT_NE(log3.str().find(" less ("), std::string::npos) << log3.str();
  }
  // Bad input names what is wrong.
  auto message = [](const DominatedOptions& x) {
    std::ostringstream l;
    try {
      dominated_command(x, l);
    } catch (const std::exception& ex) {
      return std::string(ex.what());
    }
    return std::string("no error");
  };
  DominatedOptions bad = o;
  bad.controllers = {"4,4"};
  EXPECT_NE(message(bad).find("--controller 4,4"), std::string::npos) << message(bad);
  bad.controllers.clear();
  EXPECT_NE(message(bad).find("exactly one of"), std::string::npos);
  bad.controllers_path = (dir / "missing.txt").string();
  EXPECT_NE(message(bad).find("missing.txt"), std::string::npos);
  const fs::path badlist = tmp("bad.txt");
  std::ofstream(badlist) << "0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0\n0,0,9\n";
  bad.controllers_path = badlist.string();
  EXPECT_NE(message(bad).find("bad.txt:2"), std::string::npos) << message(bad);
  bad = o;
  bad.front_dir = (dir / "nowhere").string();
  EXPECT_NE(message(bad).find("front.json"), std::string::npos);
  const fs::path other = tmp("other.toml");
  Spec s332 = make_scaled_spec(3, 2, 2);
  s332.id = "other-instance";
  std::ofstream(other) << spec_to_toml(s332);
  bad = o;
  bad.spec_path = other.string();
  EXPECT_NE(message(bad).find("other-instance"), std::string::npos) << message(bad);
  bad = o;
  bad.mrm.window = 15;
  EXPECT_NE(message(bad).find("MRM model"), std::string::npos) << message(bad);
}
