// synth_bench: prints the synthesiser's performance numbers.
//   synth_bench                 evaluation cost, sort cost, search 100 x 100, scaling table
//   synth_bench --paper [G]     also the paper's budget: population 7000 x G generations (G = 1000)
//   synth_bench --quick         smaller samples
//   synth_bench --mrm           only the MRM-aware design space: Erlang error and cost vs phases k
//   synth_bench --help          usage
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>

#include "safescad/synth/commands.hpp"
#include "safescad/synth/complete.hpp"
#include "safescad/synth/rng.hpp"
#include "safescad/synth/search.hpp"

using namespace safescad::synth;
using Clock = std::chrono::steady_clock;

namespace {
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct EvalStats {
  double median = 0, p99 = 0, max_rel = 0;
  std::map<std::string, int> tiers;
  std::map<std::string, std::vector<double>> tier_us;
  long squarings = 0;  // Dobrushin tier
  int n = 0;
};

EvalStats time_evaluations(const DesignSpace& ds, const std::vector<Options>& cs) {
  Evaluator ev(ds);
  std::vector<double> us;
  EvalStats s{};
  for (int rep = 0; rep < 2; ++rep) {  // first pass warms caches and allocations
    us.clear();
    for (const auto& o : cs) {
      const auto t0 = Clock::now();
      const Evaluation e = ev.evaluate(o);
      us.push_back(since(t0) * 1e6);
      if (rep == 1) {
        s.max_rel = std::max(s.max_rel, e.max_relative_bound());
        const std::string tier = e.method == Method::uniformisation ? "uniformisation" : e.remainder;
        ++s.tiers[tier];
        s.tier_us[tier].push_back(us.back());
        s.squarings += e.dobrushin_squarings;
      }
    }
  }
  std::sort(us.begin(), us.end());
  s.n = static_cast<int>(us.size());
  s.median = us[us.size() / 2];
  s.p99 = us[std::min(us.size() - 1, us.size() * 99 / 100)];
  return s;
}

std::vector<Options> random_controllers(const DesignSpace& ds, int n, uint64_t seed) {
  Rng r(seed);
  std::vector<Options> cs(static_cast<size_t>(n), Options(static_cast<size_t>(ds.option_count())));
  for (auto& o : cs)
    for (auto& x : o) x = static_cast<uint16_t>(r.below(static_cast<uint32_t>(ds.combinations())));
  return cs;
}

void print_eval(const char* what, const EvalStats& s) {
  std::printf("  %-34s n=%d median %.2f us  p99 %.2f us  max certified relative bound %.2e  [", what, s.n, s.median,
              s.p99, s.max_rel);
  for (const auto& [k, v] : s.tiers) {
    auto t = s.tier_us.at(k);
    std::sort(t.begin(), t.end());
    std::printf(" %s %d (median %.1f us, max %.1f us", k.c_str(), v, t[t.size() / 2], t.back());
    if (k == "dobrushin") std::printf(", %.1f squarings on average", static_cast<double>(s.squarings) / v);
    std::printf(")");
  }
  std::printf(" ]\n");
}

SearchResult run_search(const DesignSpace& ds, int pop, int gens, uint64_t seed) {
  SearchSettings st;
  st.population = pop;
  st.generations = gens;
  st.seed = seed;
  st.threads = 2;
  return nsga2(ds, st);
}

// The MRM-aware design space (docs/synthesis.md, "Minimum-risk manoeuvres"): for the three
// shipped controllers and tau 15 s / 600 s, the values and the expected MRM count by number
// of Erlang phases k, the extrapolation k -> infinity (error ~ c / k: 2 f(2k) - f(k)) and
// the evaluation time (median of repeated evaluations, deviation method, epsilon 1e-10).
void mrm_bench() {
  const Spec base = load_spec_file(default_spec_path());
  const std::pair<const char*, Options> ctl[] = {
      {"default", Options{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1}},
      {"low-nuisance", Options{1, 1, 1, 4, 7, 0, 4, 0, 5, 1, 1, 3, 6, 5, 5, 7}},
      {"low-risk", Options{4, 1, 1, 2, 4, 3, 6, 4, 7, 6, 5, 7, 6, 4, 7, 7}}};
  const int ks[] = {1, 5, 15, 30, 60, 120, 240};
  for (const double mu : {2.0, 100.0 / 3.0})
    for (const double tau : {15.0, 600.0})
      for (const auto& [name, o] : ctl) {
        std::printf("== MRM model, %s controller, tau %g s, mu %.4g /s\n", name, tau, mu);
        std::printf(
            "  | k | states | MRMs | nuisance | progress | risk (with impulses) | risk without | eval median (us) | "
            "tier |\n");
        std::vector<std::array<double, 5>> v;
        for (int k : ks) {
          Spec s = base;
          s.planning_rate = number(mu);
          s.mrm = Mrm{number(tau), k};
          const DesignSpace ds(s);
          Evaluator ev(ds);
          Evaluation e = ev.evaluate(o);
          const MrmMeasures m = ev.mrm_measures(o);
          std::vector<double> us;
          const int reps = k <= 30 ? 41 : k <= 60 ? 11 : 5;
          for (int r = 0; r < reps; ++r) {
            const auto t0 = Clock::now();
            e = ev.evaluate(o);
            us.push_back(since(t0) * 1e6);
          }
          std::sort(us.begin(), us.end());
          v.push_back({m.mrms, e.value[0], e.value[1], e.value[2], m.risk_state});
          std::printf("  | %d | %d | %.5f | %.3f | %.4f | %.2f | %.2f | %.0f | %s |\n", k, e.states, m.mrms, e.value[0],
                      e.value[1], e.value[2], m.risk_state, us[us.size() / 2],
                      e.method == Method::uniformisation ? "uniformisation" : e.remainder);
        }
        const auto& a = v[v.size() - 2];
        const auto& b = v.back();
        std::printf("  | extrapolated (2 f(240) - f(120)) | | %.5f | %.3f | %.4f | %.2f | %.2f | | |\n",
                    2 * b[0] - a[0], 2 * b[1] - a[1], 2 * b[2] - a[2], 2 * b[3] - a[3], 2 * b[4] - a[4]);
      }
}

// The completed search (seeds + NSGA-II + Pareto local search) as the search command runs
// it by default (commands.hpp), on a design space.
SearchResult run_complete(const DesignSpace& ds, int pop, int gens, uint64_t seed, long budget, double* seed_build,
                          int archive_limit = 10000) {
  SearchSettings st;
  st.archive_limit = archive_limit;
  st.population = pop;
  st.generations = gens;
  st.seed = seed;
  st.threads = 2;
  const Seeds sd = structural_seeds(ds);
  st.seeds = sd.all;
  st.local_search_budget = budget;
  if (seed_build) *seed_build = sd.seconds;
  return nsga2(ds, st);
}

// Distance of searched fronts to the exact front on enumerable instances, and the cost of
// the completion steps on the default instance.
void complete_bench(const std::vector<uint64_t>& seeds, long budget) {
  struct Inst {
    const char* name;
    Spec spec;
  };
  std::vector<Inst> insts = {{"scaled (3,1,2)", make_scaled_spec(3, 1, 2)},
                             {"scaled (2,2,2)", make_scaled_spec(2, 2, 2)},
                             {"scaled (2,1,3)", make_scaled_spec(2, 1, 3)},
                             {"scaled (4,1,1)", make_scaled_spec(4, 1, 1)}};
  for (auto& in : insts) {
    const DesignSpace ds(in.spec);
    const Normalisation norm = Normalisation::from_spec(ds.spec());
    ExhaustiveSettings ex;
    const ExhaustiveResult exact = exhaustive_front(ds, ex);
    std::printf(
        "== %s: %ld controllers up to equivalence (%d^%d option vectors), exhaustive %.2f s, exact front %zu, "
        "hypervolume %.9f\n",
        in.name, exact.controllers, ds.combinations(), ds.option_count(), exact.seconds, exact.front.size(),
        exact.hypervolume);
    for (uint64_t seed : seeds) {
      const SearchResult plain = run_search(ds, 100, 100, seed);
      const FrontComparison a = compare_to_exact(exact.front, plain.front, norm);
      double build = 0;
      const SearchResult done = run_complete(ds, 100, 100, seed, budget, &build);
      const FrontComparison b = compare_to_exact(exact.front, done.front, norm);
      std::printf(
          "  seed %llu: NSGA-II 100x100 %.3f s, %ld paid: found %d/%d (%.2f %%), hv ratio %.7f (front box %.6f) | "
          "completed %.3f s (seeds %.3f + %.3f s, local %.3f s, %s), %ld paid: found %d/%d (%.2f %%), hv ratio %.7f "
          "(front box %.6f)\n",
          static_cast<unsigned long long>(seed), plain.stats.seconds, plain.stats.unique_evaluations, a.found_points,
          a.exact_points, 100 * a.fraction, a.hv_ratio, a.hv_ratio_front_box, done.stats.seconds + build, build,
          done.seconds_seeding, done.local.seconds, done.local.converged ? "converged" : "budget spent",
          done.stats.unique_evaluations, b.found_points, b.exact_points, 100 * b.fraction, b.hv_ratio,
          b.hv_ratio_front_box);
      {  // the completed search held to 10,000 paid evaluations in all (local search gets what the seeded NSGA-II left)
        const long p0 = run_complete(ds, 100, 100, seed, 0, nullptr).stats.unique_evaluations;
        const SearchResult ten = run_complete(ds, 100, 100, seed, std::max(0L, 10000 - p0), nullptr);
        const FrontComparison t = compare_to_exact(exact.front, ten.front, norm);
        std::printf(
            "    10,000 paid evaluations (seeded NSGA-II %ld + local search): %.3f s, %ld paid: found %d/%d (%.2f %%), "
            "hv ratio %.7f (front box %.6f)\n",
            p0, ten.stats.seconds, ten.stats.unique_evaluations, t.found_points, t.exact_points, 100 * t.fraction,
            t.hv_ratio, t.hv_ratio_front_box);
      }
      if (exact.front.size() > 10000) {  // above the default cap: the same with a cap that holds it
        const int cap = static_cast<int>(2 * exact.front.size());
        const SearchResult big = run_complete(ds, 100, 100, seed, budget, nullptr, cap);
        const FrontComparison d = compare_to_exact(exact.front, big.front, norm);
        std::printf(
            "    with --archive-limit %d: completed %.3f s, %ld paid: found %d/%d (%.2f %%), hv ratio %.7f (front box "
            "%.6f)\n",
            cap, big.stats.seconds, big.stats.unique_evaluations, d.found_points, d.exact_points, 100 * d.fraction,
            d.hv_ratio, d.hv_ratio_front_box);
      }
    }
  }
  if (std::getenv("SYNTH_BENCH_EXACT_ONLY")) return;
  for (auto [n, m, q] : {std::tuple{3, 2, 2}, {3, 3, 2}, {4, 2, 3}}) {
    const DesignSpace ds =
        n == 3 && m == 2 ? DesignSpace(load_spec_file(default_spec_path())) : DesignSpace(make_scaled_spec(n, m, q));
    std::printf("== %s (%d,%d,%d): plain NSGA-II 100 x 100 against the completed search\n",
                n == 3 && m == 2 ? "default instance" : "scaled", n, m, q);
    for (uint64_t seed : seeds) {
      const SearchResult plain = run_search(ds, 100, 100, seed);
      double build = 0;
      const SearchResult done = run_complete(ds, 100, 100, seed, budget, &build);
      // Hand-written families: are they weakly dominated?
      const Seeds sd = structural_seeds(ds);
      Evaluator ev(ds);
      const Normalisation norm = Normalisation::from_spec(ds.spec());
      int plain_miss = 0, done_miss = 0;
      for (const auto& o : sd.all) {
        const Evaluation e = ev.evaluate(o);
        plain_miss += !weakly_dominated_by(plain.front, e.value, e.bound, norm).dominated;
        done_miss += !weakly_dominated_by(done.front, e.value, e.bound, norm).dominated;
      }
      std::printf(
          "  seed %llu: plain %.3f s, %ld paid, front %zu, hv %.7f, %d of %zu family controllers undominated | "
          "completed %.3f s "
          "(building seeds %.3f s, evaluating %ld seeds %.3f s, local search %.3f s / %ld paid / %s), %ld paid, front "
          "%zu, hv %.7f, %d undominated\n",
          static_cast<unsigned long long>(seed), plain.stats.seconds, plain.stats.unique_evaluations,
          plain.front.size(), plain.stats.hypervolume, plain_miss, sd.all.size(), done.stats.seconds + build, build,
          done.seed_count, done.seconds_seeding, done.local.seconds, done.local.unique_evaluations,
          done.local.converged ? "converged" : "budget spent", done.stats.unique_evaluations, done.front.size(),
          done.stats.hypervolume, done_miss);
    }
  }
}

constexpr const char* kUsage =
    "usage: synth_bench [--quick] [--paper [G]] [--complete [SEEDS...]] [--mrm] [--help]\n"
    "Prints the synthesiser's performance numbers (docs/synthesis.md, \"Measured numbers\"):\n"
    "evaluation cost of random and Pareto-front controllers of the default instance (median,\n"
    "p99, per remainder tier), the non-dominated sort, search 100 x 100 and the scaling table.\n"
    "  --quick      smaller samples (2,000 instead of 20,000 random controllers)\n"
    "  --paper [G]  also the paper's budget: population 7000 x G generations (default 1000)\n"
    "  --complete [--budget B] [SEEDS...]  only the completed front: exhaustive fronts of small instances against\n"
    "               the plain and the completed search (default seeds 11 12 13), and the cost of seeding\n"
    "               and local search on the default, (3,3,2) and (4,2,3) instances\n"
    "  --write-scaled-spec N M Q FILE  write make_scaled_spec(N, M, Q) as a spec file\n"
    "  --mrm        only the MRM-aware design space: Erlang approximation error and cost vs phases\n"
    "  --help, -h   this text\n";
}  // namespace

int main(int argc, char** argv) {
  bool quick = false, paper = false;
  int paper_generations = 1000;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (!std::strcmp(argv[i], "--quick")) {
      quick = true;
    } else if (!std::strcmp(argv[i], "--write-scaled-spec") && i + 4 < argc) {
      // The synthetic instances as spec files, for the command line (safescad-synth --spec).
      const Spec sp = make_scaled_spec(std::atoi(argv[i + 1]), std::atoi(argv[i + 2]), std::atoi(argv[i + 3]));
      std::FILE* f = std::fopen(argv[i + 4], "w");
      if (!f || std::fputs(spec_to_toml(sp).c_str(), f) < 0 || std::fclose(f) != 0) {
        std::fprintf(stderr, "synth_bench: %s: cannot write\n", argv[i + 4]);
        return 2;
      }
      return 0;
    } else if (!std::strcmp(argv[i], "--complete")) {
      std::vector<uint64_t> seeds;
      long budget = kDefaultLocalSearchBudget;
      for (int k = i + 1; k < argc; ++k) {
        if (!std::strcmp(argv[k], "--budget") && k + 1 < argc)
          budget = std::strtol(argv[++k], nullptr, 10);
        else
          seeds.push_back(std::strtoull(argv[k], nullptr, 10));
      }
      if (seeds.empty()) seeds = {11, 12, 13};
      std::printf("== local-search budget %ld paid evaluations\n", budget);
      complete_bench(seeds, budget);
      return 0;
    } else if (!std::strcmp(argv[i], "--mrm")) {
      mrm_bench();
      return 0;
    } else if (!std::strcmp(argv[i], "--paper")) {
      paper = true;
      if (i + 1 < argc && argv[i + 1][0] != '-') {
        char* end = nullptr;
        const long g = std::strtol(argv[i + 1], &end, 10);
        if (*end != '\0' || g < 1 || g > 1000000) {
          std::fprintf(stderr, "synth_bench: --paper: '%s' is not a generation count (1..1000000)\n%s", argv[i + 1],
                       kUsage);
          return 2;
        }
        paper_generations = static_cast<int>(g);
        ++i;
      }
    } else {
      std::fprintf(stderr, "synth_bench: unknown option '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {  // the machine is shared: say how busy it was
    char line[128] = {};
    if (std::fgets(line, sizeof line, f)) std::printf("== load average (1, 5, 15 min, ...): %s", line);
    std::fclose(f);
  }
  const DesignSpace ds(load_spec_file(default_spec_path()));
  std::printf("== evaluation, default instance (epsilon 1e-10 relative, deviation method)\n");
  print_eval("random controllers", time_evaluations(ds, random_controllers(ds, quick ? 2000 : 20000, 1)));
  {
    const SearchResult r = run_search(ds, 200, 100, 7);
    std::vector<Options> front;
    for (const auto& x : r.front) front.push_back(x.options);
    print_eval("Pareto-front controllers", time_evaluations(ds, front));
    // The independent method for comparison.
    const auto t0 = Clock::now();
    Evaluator ev(ds);
    EvalSettings u;
    u.method = Method::uniformisation;
    const int k = 20;
    for (int i = 0; i < k; ++i) (void)ev.evaluate(front[static_cast<size_t>(i) % front.size()], u);
    std::printf("  %-34s %.0f us per evaluation\n", "uniformisation (reference method)", since(t0) * 1e6 / k);
  }

  std::printf("== non-dominated sort of N = 14000 points (7000 parents + 7000 offspring)\n");
  {
    Rng r(3);
    std::vector<Point> f(14000);
    for (auto& p : f) {
      const double a = r.uniform(), b = r.uniform();
      p = {a, b * (1 - a), (1 - a) * (1 - b) + 0.01 * r.uniform()};
    }
    auto t0 = Clock::now();
    const auto fast = nondominated_ranks(f);
    const double tf = since(t0);
    t0 = Clock::now();
    const auto naive = nondominated_ranks_naive(f);
    const double tn = since(t0);
    std::vector<int> all(f.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    t0 = Clock::now();
    (void)crowding_distance(f, all);
    const double tc = since(t0);
    std::printf("  fast %.2f ms, textbook O(MN^2) %.0f ms, same ranks: %s; crowding of all %.2f ms\n", tf * 1e3,
                tn * 1e3, fast == naive ? "yes" : "NO", tc * 1e3);
  }

  std::printf("== search, default instance, 2 threads\n");
  {
    std::vector<double> ts;
    SearchResult last;
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      last = run_search(ds, 100, 100, seed);
      ts.push_back(last.stats.seconds);
      std::printf("  100 x 100 seed %llu: %.3f s, %ld evaluations (%ld paid), front %zu, hypervolume %.6f\n",
                  static_cast<unsigned long long>(seed), last.stats.seconds, last.stats.evaluations,
                  last.stats.unique_evaluations, last.front.size(), last.stats.hypervolume);
    }
    std::sort(ts.begin(), ts.end());
    std::printf("  100 x 100 median %.3f s\n", ts[1]);
    // Baseline with the same budget: 10,100 uniformly random controllers.
    Evaluator ev(ds);
    std::vector<Point> pts;
    const Normalisation norm = Normalisation::from_spec(ds.spec());
    for (const auto& o : random_controllers(ds, 10100, 99)) pts.push_back(norm(ev.evaluate(o).value));
    const auto rank = nondominated_ranks(pts);
    std::vector<Point> front;
    for (size_t i = 0; i < pts.size(); ++i)
      if (rank[i] == 0) front.push_back(pts[i]);
    std::printf("  random sampling, same budget (10100): front %zu, hypervolume %.6f\n", front.size(),
                hypervolume3(front, {1, 1, 1}));
  }
  if (paper) {
    SearchSettings st;
    st.population = 7000;
    st.generations = paper_generations;
    st.seed = 1;
    st.threads = 2;
    int last_print = 0;
    st.on_generation = [&](const SearchProgress& p) {
      if (p.generation - last_print >= 100 || p.generation == p.generations) {
        last_print = p.generation;
        std::printf("  7000 x %d: generation %d at %.1f s, paid %ld, hypervolume %.6f\n", p.generations, p.generation,
                    p.seconds, p.unique_evaluations, p.hypervolume);
        std::fflush(stdout);
      }
    };
    // As the search command runs it by default: structural seeds and the local search.
    const Seeds sd = structural_seeds(ds);
    st.seeds = sd.all;
    st.local_search_budget = kDefaultLocalSearchBudget;
    const auto t0 = Clock::now();
    const SearchResult r = nsga2(ds, st);
    const double wall = since(t0);
    std::printf("  7000 x %d: %.1f s, %ld evaluations (%ld paid), front %zu, hypervolume %.6f, archive epsilon %g\n",
                paper_generations, wall + sd.seconds, r.stats.evaluations, r.stats.unique_evaluations, r.front.size(),
                r.stats.hypervolume, r.archive_epsilon);
    std::printf(
        "    of which: seeds built %.3f s, evaluated %.3f s (%ld, %ld paid); NSGA-II evaluation batches %.1f s, "
        "selection and sorting %.1f s, variation %.1f s; local search %.2f s (%ld neighbours, %ld paid, %s)\n",
        sd.seconds, r.seconds_seeding, r.seed_count, r.seed_unique_evaluations, r.stats.seconds_evaluating,
        r.stats.seconds_selecting, r.stats.seconds_varying, r.local.seconds, r.local.evaluations,
        r.local.unique_evaluations, r.local.converged ? "converged" : "budget spent");
  }

  std::printf("== scaling (synthetic instances of make_scaled_spec; search 100 x 100, 2 threads)\n");
  std::printf(
      "  | (n,m,q) | states | parameters | eval median (us) | eval p99 (us) | search 100x100 (s) | front | hypervolume "
      "|\n");
  for (auto [n, m, q] : {std::tuple{3, 2, 2}, {3, 3, 2}, {3, 3, 3}, {4, 3, 3}}) {
    const DesignSpace d(make_scaled_spec(n, m, q));
    const EvalStats s = time_evaluations(d, random_controllers(d, quick ? 300 : 2000, 5));
    const SearchResult r = run_search(d, 100, 100, 1);
    std::printf("  | (%d,%d,%d) | %d | %d | %.1f | %.1f | %.2f | %zu | %.6f |\n", n, m, q, d.state_count(),
                d.option_count(), s.median, s.p99, r.stats.seconds, r.front.size(), r.stats.hypervolume);
  }
  return 0;
}
