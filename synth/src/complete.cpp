#include "safescad/synth/complete.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <set>
#include <unordered_set>

#include <Eigen/Dense>

namespace safescad::synth {

namespace {
struct OptionsHash {
  size_t operator()(const Options& o) const noexcept {
    uint64_t h = 0x9e3779b97f4a7c15ull;
    for (uint16_t v : o) h = (h ^ v) * 0x100000001b3ull + (h >> 29);
    return static_cast<size_t>(h);
  }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The first option, in BFS order from the initial state, that the chain reaches through
// fixed options only and that is not fixed itself; -1 when every reachable option is fixed.
// States deciding with an unfixed option are not expanded, so only fixed options steer the
// search and the result is a function of the fixed part alone.
int first_open_option(const DesignSpace& ds, const Options& o, const std::vector<char>& fixed, std::vector<char>& seen,
                      std::vector<int>& queue, std::vector<int>& next) {
  std::fill(seen.begin(), seen.end(), 0);
  queue.clear();
  const int s0 = ds.initial_state();
  queue.push_back(s0);
  seen[static_cast<size_t>(s0)] = 1;
  for (size_t h = 0; h < queue.size(); ++h) {
    const int g = queue[h];
    const int opt = ds.option_of(g);
    if (opt >= 0 && !fixed[static_cast<size_t>(opt)]) return opt;
    ds.successors(g, o, next);
    for (int t : next)
      if (!seen[static_cast<size_t>(t)]) {
        seen[static_cast<size_t>(t)] = 1;
        queue.push_back(t);
      }
  }
  return -1;
}
}  // namespace

void enumerate_controllers(const DesignSpace& ds, const std::function<bool(const Options&)>& visit) {
  const int L = ds.option_count(), C = ds.combinations();
  Options o(static_cast<size_t>(L), 0);
  std::vector<char> fixed(static_cast<size_t>(L), 0), seen(static_cast<size_t>(ds.state_count()));
  std::vector<int> queue, next;
  // Depth-first over the options in the order the chain discovers them: each leaf is one
  // equivalence class (its reachable options fixed, the rest 0), each class one leaf.
  std::function<bool()> rec = [&]() -> bool {
    const int j = first_open_option(ds, o, fixed, seen, queue, next);
    if (j < 0) return visit(o);
    fixed[static_cast<size_t>(j)] = 1;
    bool go = true;
    for (int c = 0; c < C && go; ++c) {
      o[static_cast<size_t>(j)] = static_cast<uint16_t>(c);
      go = rec();
    }
    fixed[static_cast<size_t>(j)] = 0;
    o[static_cast<size_t>(j)] = 0;
    return go;
  };
  rec();
}

long count_controllers(const DesignSpace& ds, long limit) {
  long n = 0;
  enumerate_controllers(ds, [&](const Options&) { return ++n <= limit; });
  return n;
}

ExhaustiveResult exhaustive_front(const DesignSpace& ds, const ExhaustiveSettings& s) {
  const auto t0 = std::chrono::steady_clock::now();
  const long count = count_controllers(ds, s.max_controllers);
  if (count > s.max_controllers) {
    const double raw = std::pow(static_cast<double>(ds.combinations()), ds.option_count());
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g", raw);
    throw DesignSpaceTooLarge("--exhaustive: the design space has more than " + std::to_string(s.max_controllers) +
                              " controllers up to chain equivalence (" + std::to_string(ds.combinations()) + "^" +
                              std::to_string(ds.option_count()) + " = " + buf +
                              " option vectors); raise --max-controllers or search without --exhaustive");
  }
  ExhaustiveResult r;
  BatchEvaluation be(ds, s.eval, s.threads);
  std::vector<Individual> batch;
  batch.reserve(8192);
  auto flush = [&] {
    be.evaluate(batch);
    r.front = nondominated_union(std::move(r.front), batch);
    batch.clear();
  };
  enumerate_controllers(ds, [&](const Options& o) {
    batch.push_back(Individual{o, {}, {}});
    if (batch.size() == 8192) flush();
    return true;
  });
  flush();
  r.controllers = count;
  r.max_relative_bound = be.max_relative_bound();
  r.hypervolume = front_hypervolume(r.front, Normalisation::from_spec(ds.spec()));
  r.seconds = seconds_since(t0);
  return r;
}

FrontComparison compare_to_exact(const std::vector<Individual>& exact, const std::vector<Individual>& searched,
                                 const Normalisation& norm, double tol) {
  FrontComparison c;
  c.exact_points = static_cast<int>(exact.size());
  auto same = [&](const Individual& a, const Individual& b) {
    for (int o = 0; o < 3; ++o)
      if (std::abs(a.value[o] - b.value[o]) > tol * std::max({std::abs(a.value[o]), std::abs(b.value[o]), 1e-300}))
        return false;
    return true;
  };
  // Both fronts are sorted by (nuisance, -progress, risk); a tolerance window in nuisance.
  for (const auto& e : exact) {
    auto lo = std::lower_bound(searched.begin(), searched.end(), e.value[0] - tol * std::abs(e.value[0]) - 1e-300,
                               [](const Individual& x, double v) { return x.value[0] < v; });
    bool found = false;
    for (auto it = lo; it != searched.end() && it->value[0] <= e.value[0] + tol * std::abs(e.value[0]) + 1e-300; ++it)
      if (same(*it, e)) {
        found = true;
        break;
      }
    c.found_points += found;
  }
  c.fraction = c.exact_points ? static_cast<double>(c.found_points) / c.exact_points : 1.0;
  const double he = front_hypervolume(exact, norm);
  c.hv_ratio = he > 0 ? front_hypervolume(searched, norm) / he : 1.0;
  // The exact front's own box.
  Point lo, hi;
  lo.fill(std::numeric_limits<double>::infinity());
  hi.fill(-std::numeric_limits<double>::infinity());
  for (const auto& e : exact)
    for (int o = 0; o < 3; ++o) {
      lo[o] = std::min(lo[o], e.f()[o]);
      hi[o] = std::max(hi[o], e.f()[o]);
    }
  auto boxed = [&](const std::vector<Individual>& f) {
    std::vector<Point> p;
    for (const auto& x : f) {
      Point q;
      for (int o = 0; o < 3; ++o) q[o] = hi[o] > lo[o] ? (x.f()[o] - lo[o]) / (hi[o] - lo[o]) : 0;
      p.push_back(q);
    }
    return hypervolume3(std::move(p), {1.1, 1.1, 1.1});
  };
  const double be = boxed(exact);
  c.hv_ratio_front_box = be > 0 ? boxed(searched) / be : 1.0;
  return c;
}

std::vector<Options> stateless_controllers(const DesignSpace& ds, long limit) {
  const int n = ds.dims().levels, C = ds.combinations();
  double count = std::pow(static_cast<double>(C), n - 1);
  if (count > static_cast<double>(limit)) return {};
  std::vector<Options> out;
  std::vector<int> choice(static_cast<size_t>(n - 1), 0);
  for (;;) {
    Options o(static_cast<size_t>(ds.option_count()));
    for (int l = 1; l < n; ++l)
      for (int k = 0; k < C; ++k)
        o[static_cast<size_t>((l - 1) * C + k)] = static_cast<uint16_t>(choice[static_cast<size_t>(l - 1)]);
    out.push_back(std::move(o));
    int d = 0;
    while (d < n - 1 && ++choice[static_cast<size_t>(d)] == C) choice[static_cast<size_t>(d++)] = 0;
    if (d == n - 1) break;
  }
  return out;
}

std::vector<Options> ladder_controllers(const DesignSpace& ds) {
  const int n = ds.dims().levels, m = ds.dims().alerts, q = ds.dims().speeds, C = ds.combinations();
  std::vector<int> perm(static_cast<size_t>(m));
  std::iota(perm.begin(), perm.end(), 0);
  std::set<Options> seen;
  std::vector<Options> out;
  constexpr int kRules = 12;  // 3 alert rules x 4 speed rules
  do {
    std::vector<uint32_t> rung(static_cast<size_t>(m + 1), 0);
    for (int i = 0; i < m; ++i)
      rung[static_cast<size_t>(i + 1)] = rung[static_cast<size_t>(i)] | (1u << (m - 1 - perm[static_cast<size_t>(i)]));
    auto rung_of = [&](uint32_t a) {
      int r = 0;
      for (int i = 1; i <= m; ++i)
        if ((rung[static_cast<size_t>(i)] & ~a) == 0) r = i;
      return r;
    };
    auto target = [&](int rule, int k) {
      const uint32_t a = static_cast<uint32_t>(k / q);
      const int v = k % q, r = rung_of(a), alert_rule = rule / 4, speed_rule = rule % 4;
      const int nr = alert_rule == 0 ? std::min(r + 1, m) : alert_rule == 1 ? std::max(r - 1, 0) : r;
      const int nv = speed_rule == 0 ? v : speed_rule == 1 ? std::min(v + 1, q - 1) : speed_rule == 2 ? q - 1 : 0;
      return static_cast<int>(rung[static_cast<size_t>(nr)]) * q + nv;
    };
    std::vector<int> rule(static_cast<size_t>(n - 1), 0);
    for (;;) {
      Options o(static_cast<size_t>(ds.option_count()));
      for (int l = 1; l < n; ++l)
        for (int k = 0; k < C; ++k)
          o[static_cast<size_t>((l - 1) * C + k)] = static_cast<uint16_t>(target(rule[static_cast<size_t>(l - 1)], k));
      if (seen.insert(o).second) out.push_back(std::move(o));
      int d = 0;
      while (d < n - 1 && ++rule[static_cast<size_t>(d)] == kRules) rule[static_cast<size_t>(d++)] = 0;
      if (d == n - 1) break;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return out;
}

WeightedSumSeeds weighted_sum_controllers(const DesignSpace& ds, int divisions) {
  WeightedSumSeeds out;
  if (ds.perceived()) {
    out.skipped =
        "perception-aware design space: the controller acts on the reported level, not the true one in the state (a "
        "POMDP)";
    return out;
  }
  if (ds.has_mrm()) {
    out.skipped = "MRM-aware design space: the controller does not observe the take-over timer's phase in the state";
    return out;
  }
  if (divisions <= 0) {
    out.skipped = "no weight vectors asked for";
    return out;
  }
  const Spec& sp = ds.spec();
  const int n = ds.dims().levels, C = ds.combinations(), S = ds.state_count();
  const Normalisation norm = Normalisation::from_spec(sp);
  const int s0 = ds.initial_state();
  std::set<Options> seen;
  for (int i = 0; i <= divisions; ++i)
    for (int j = 0; i + j <= divisions; ++j) {
      const std::array<double, 3> w{static_cast<double>(i) / divisions, static_cast<double>(j) / divisions,
                                    static_cast<double>(divisions - i - j) / divisions};
      // Cost rate per state in minimisation form, spec-normalised.
      Eigen::VectorXd c(S);
      for (int s = 0; s < S; ++s) {
        const int l = ds.level_of(s), k = ds.combination_of(s);
        c[s] = w[0] * sp.reward(Objective::nuisance, l, k) / norm.scale[0] -
               w[1] * sp.reward(Objective::progress, l, k) / norm.scale[1] +
               w[2] * sp.reward(Objective::risk, l, k) / norm.scale[2];
      }
      // Long-run average cost, policy iteration. The action of active state (l, k) moves it
      // to (l, k', idle) at rate mu whatever k, so the improvement step picks per level the
      // k' of least bias h(l, k', idle): the optimal policies are stateless controllers.
      std::vector<int> t(static_cast<size_t>(n - 1), 0);
      bool ok = true;
      for (int it = 0; it < 100; ++it) {
        ++out.iterations;
        Options o(static_cast<size_t>(ds.option_count()));
        for (int l = 1; l < n; ++l)
          for (int k = 0; k < C; ++k)
            o[static_cast<size_t>((l - 1) * C + k)] = static_cast<uint16_t>(t[static_cast<size_t>(l - 1)]);
        const std::vector<double> q = ds.full_generator(o);
        Eigen::MatrixXd M =
            Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(q.data(), S, S);
        M.col(s0).setConstant(-1.0);  // unknown g in place of h(s0) = 0: Q h - g 1 = -c
        const Eigen::PartialPivLU<Eigen::MatrixXd> lu(M);
        Eigen::VectorXd x = lu.solve(-c);
        const double res = (M * x + c).lpNorm<Eigen::Infinity>();
        if (!x.allFinite() || !(res <= 1e-9 * std::max(1.0, c.lpNorm<Eigen::Infinity>()))) {
          ok = false;  // singular: the policy's chain is not unichain
          break;
        }
        x[s0] = 0;
        bool changed = false;
        for (int l = 1; l < n; ++l) {
          int best = t[static_cast<size_t>(l - 1)];
          double hb = x[ds.state_id(l, best, false)];
          for (int k = 0; k < C; ++k) {
            const double h = x[ds.state_id(l, k, false)];
            if (h < hb - 1e-12 * std::max(1.0, std::abs(hb))) {
              hb = h;
              best = k;
            }
          }
          changed = changed || best != t[static_cast<size_t>(l - 1)];
          t[static_cast<size_t>(l - 1)] = best;
        }
        if (!changed) {
          if (seen.insert(o).second) out.controllers.push_back(o);
          break;
        }
      }
      ++out.weights;
      out.failed += !ok;
    }
  return out;
}

Seeds structural_seeds(const DesignSpace& ds, const SeedSettings& s) {
  const auto t0 = std::chrono::steady_clock::now();
  Seeds out;
  std::set<Options> seen;
  auto add = [&](std::vector<Options>&& v, long& count) {
    for (auto& o : v)
      if (seen.insert(o).second) {
        out.all.push_back(std::move(o));
        ++count;
      }
  };
  add(stateless_controllers(ds, s.stateless_limit), out.stateless);
  if (s.ladders) add(ladder_controllers(ds), out.ladders);
  if (s.weight_divisions > 0) {
    WeightedSumSeeds w = weighted_sum_controllers(ds, s.weight_divisions);
    out.weighted_skipped = w.skipped;
    add(std::move(w.controllers), out.weighted);
  } else {
    out.weighted_skipped = "not asked for";
  }
  out.seconds = seconds_since(t0);
  return out;
}

LocalSearchStats pareto_local_search(const DesignSpace& ds, std::vector<Individual>& front, BatchEvaluation& be,
                                     long budget, bool pairs,
                                     const std::function<void(std::vector<Individual>&)>& cap) {
  const auto t0 = std::chrono::steady_clock::now();
  LocalSearchStats st;
  const long paid0 = be.unique();
  const int C = ds.combinations();
  // Members are tracked by their option vectors (hashing them costs far less than the
  // reachability search of a fingerprint; the front is rescanned every round).
  std::unordered_set<Options, OptionsHash> explored;
  // Neighbourhoods of members one option apart overlap; a raw vector is requested once.
  std::unordered_set<Options, OptionsHash> tried;
  auto push = [&](std::vector<Individual>& batch, Options&& z) {
    if (tried.insert(z).second) batch.push_back(Individual{std::move(z), {}, {}});
  };
  for (;;) {
    const long paid = be.unique() - paid0;
    if (paid >= budget || st.evaluations >= 20 * budget) break;
    // A batch grows with the front (every round rescans and re-merges the front), up to
    // what the budget has left.
    const size_t target = static_cast<size_t>(
        std::clamp<long>(std::min<long>(static_cast<long>(front.size()) * 8, budget - paid), 2048, 65536));
    std::vector<Individual> batch;
    int picked = 0;
    for (size_t i = 0; i < front.size() && batch.size() < target; ++i) {
      if (explored.count(front[i].options)) continue;
      ++picked;
      const Options& x = front[i].options;
      explored.insert(x);
      const std::vector<bool> rx = ds.reachable_options(x);
      for (size_t j = 0; j < x.size(); ++j) {
        if (!rx[j]) continue;
        for (int c = 0; c < C; ++c) {
          if (c == x[j]) continue;
          Options y = x;
          y[j] = static_cast<uint16_t>(c);
          if (pairs) {
            const std::vector<bool> ry = ds.reachable_options(y);
            for (size_t k = 0; k < y.size(); ++k)
              if (ry[k] && !rx[k]) {  // the first option the move opens: try all its values
                for (int c2 = 0; c2 < C; ++c2)
                  if (c2 != y[k]) {
                    Options z = y;
                    z[k] = static_cast<uint16_t>(c2);
                    push(batch, std::move(z));
                  }
                break;
              }
          }
          push(batch, std::move(y));
        }
      }
    }
    if (picked == 0) {
      st.converged = true;
      break;
    }
    st.evaluations += static_cast<long>(batch.size());
    be.evaluate(batch);
    ++st.rounds;
    st.explored += picked;
    std::unordered_set<Options, OptionsHash> before;
    before.reserve(front.size());
    for (const auto& m : front) before.insert(m.options);
    front = nondominated_union(std::move(front), batch);
    if (cap) cap(front);
    for (const auto& m : front) st.entered += !before.count(m.options);
  }
  st.unique_evaluations = be.unique() - paid0;
  st.seconds = seconds_since(t0);
  return st;
}

DominanceVerdict weakly_dominated_by(const std::vector<Individual>& front, const std::array<double, 3>& value,
                                     const std::array<double, 3>& bound, const Normalisation& norm) {
  DominanceVerdict v;
  const Point x{value[0], -value[1], value[2]};
  double best = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < front.size(); ++i) {
    const Point f = front[i].f();
    bool weak = true, eq = true;
    double least = std::numeric_limits<double>::infinity();
    for (int o = 0; o < 3; ++o) {
      const double slack = bound[o] + front[i].bound[o];
      if (f[o] > x[o] + slack) weak = false;
      if (std::abs(f[o] - x[o]) > slack) eq = false;
      least = std::min(least, (x[o] - f[o]) / norm.scale[o]);
    }
    if (weak && least > best) {
      best = least;
      v.dominated = true;
      v.equal = eq;
      v.member = static_cast<int>(i);
      v.improvement = {value[0] - front[i].value[0], front[i].value[1] - value[1], value[2] - front[i].value[2]};
    }
  }
  return v;
}

}  // namespace safescad::synth
