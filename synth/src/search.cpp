#include "safescad/synth/search.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <memory_resource>
#include <numeric>
#include <unordered_map>

#include "safescad/synth/complete.hpp"
#include "safescad/synth/rng.hpp"
#include "safescad/thread_pool.hpp"

namespace safescad::synth {

bool dominates(const Point& a, const Point& b) noexcept {
  bool strict = false;
  for (int i = 0; i < 3; ++i) {
    if (a[i] > b[i]) return false;
    if (a[i] < b[i]) strict = true;
  }
  return strict;
}

namespace {
// Two-dimensional staircase of mutually non-dominated (y, z): y ascending, z descending.
class Staircase {
 public:
  explicit Staircase(std::pmr::memory_resource* mr = std::pmr::get_default_resource()) : s_(mr) {}
  /// Some member q has q.y <= y and q.z <= z.
  bool covers(double y, double z) const {
    auto it = s_.upper_bound(y);
    if (it == s_.begin()) return false;
    --it;
    return it->second <= z;
  }
  void insert(double y, double z) {
    auto it = s_.lower_bound(y);
    while (it != s_.end() && it->second >= z) it = s_.erase(it);
    s_.emplace_hint(it, y, z);
  }

 private:
  std::pmr::map<double, double> s_;
};
}  // namespace

std::vector<int> nondominated_ranks(const std::vector<Point>& f) {
  std::vector<char> copies;
  return nondominated_ranks(f, copies);
}

std::vector<int> nondominated_ranks(const std::vector<Point>& f, std::vector<char>& copies) {
  const size_t n = f.size();
  copies.assign(n, 0);
  std::vector<int> order(n), rank(n, 0);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return f[a] < f[b] || (f[a] == f[b] && a < b); });
  // Points in lexicographic order: an earlier point can dominate a later one, never the
  // reverse. A point belongs to the first front none of whose earlier members covers it in
  // the last two objectives; "covered by front k" is monotone in k, so binary search.
  std::pmr::monotonic_buffer_resource arena(n * 64 + 1024);
  std::vector<Staircase> fronts;
  for (size_t i = 0; i < n; ++i) {
    const int p = order[i];
    if (i > 0 && f[order[i - 1]] == f[p]) {
      rank[p] = rank[order[i - 1]];
      copies[static_cast<size_t>(p)] = 1;
      continue;
    }
    int lo = 0, hi = static_cast<int>(fronts.size());
    while (lo < hi) {
      const int mid = (lo + hi) / 2;
      if (fronts[mid].covers(f[p][1], f[p][2]))
        lo = mid + 1;
      else
        hi = mid;
    }
    if (lo == static_cast<int>(fronts.size())) fronts.emplace_back(&arena);
    fronts[lo].insert(f[p][1], f[p][2]);
    rank[p] = lo;
  }
  return rank;
}

std::vector<int> nondominated_ranks_naive(const std::vector<Point>& f) {
  const size_t n = f.size();
  std::vector<int> count(n, 0), rank(n, 0);
  std::vector<std::vector<int>> dominated(n);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j)
      if (dominates(f[i], f[j])) {
        dominated[i].push_back(static_cast<int>(j));
        ++count[j];
      }
  std::vector<int> cur;
  for (size_t i = 0; i < n; ++i)
    if (count[i] == 0) cur.push_back(static_cast<int>(i));
  int r = 0;
  while (!cur.empty()) {
    std::vector<int> next;
    for (int i : cur) {
      rank[static_cast<size_t>(i)] = r;
      for (int j : dominated[static_cast<size_t>(i)])
        if (--count[static_cast<size_t>(j)] == 0) next.push_back(j);
    }
    cur.swap(next);
    ++r;
  }
  return rank;
}

std::vector<double> crowding_distance(const std::vector<Point>& f, const std::vector<int>& members) {
  const size_t n = members.size();
  std::vector<double> d(n, 0.0);
  // Distinct points only; later copies of a point get 0.
  std::vector<int> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(),
            [&](int a, int b) { return f[members[a]] < f[members[b]] || (f[members[a]] == f[members[b]] && a < b); });
  std::vector<int> uniq;
  for (size_t i = 0; i < n; ++i)
    if (i == 0 || f[members[idx[i]]] != f[members[idx[i - 1]]]) uniq.push_back(idx[i]);
  if (uniq.size() <= 2) {
    for (int u : uniq) d[static_cast<size_t>(u)] = std::numeric_limits<double>::infinity();
    return d;
  }
  std::vector<int> s = uniq;
  for (int o = 0; o < 3; ++o) {
    std::sort(s.begin(), s.end(), [&](int a, int b) {
      const double fa = f[members[a]][o], fb = f[members[b]][o];
      return fa < fb || (fa == fb && a < b);
    });
    const double lo = f[members[s.front()]][o], hi = f[members[s.back()]][o];
    d[static_cast<size_t>(s.front())] = d[static_cast<size_t>(s.back())] = std::numeric_limits<double>::infinity();
    if (hi <= lo) continue;
    for (size_t i = 1; i + 1 < s.size(); ++i)
      d[static_cast<size_t>(s[i])] += (f[members[s[i + 1]]][o] - f[members[s[i - 1]]][o]) / (hi - lo);
  }
  return d;
}

double hypervolume3(std::vector<Point> pts, const Point& ref) {
  pts.erase(std::remove_if(pts.begin(), pts.end(),
                           [&](const Point& p) { return !(p[0] < ref[0] && p[1] < ref[1] && p[2] < ref[2]); }),
            pts.end());
  std::sort(pts.begin(), pts.end(), [](const Point& a, const Point& b) { return a[2] < b[2]; });
  // Sweep in the third objective; keep the 2-D staircase of (x, y) and its dominated area.
  std::map<double, double> st;  // x ascending, y descending
  double area = 0, volume = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double x = pts[i][0], y = pts[i][1];
    auto it = st.upper_bound(x);
    const bool covered = it != st.begin() && std::prev(it)->second <= y;
    if (!covered) {
      double h = it == st.begin() ? ref[1] : std::prev(it)->second;  // current boundary at x
      double t = x, added = 0;
      auto jt = st.lower_bound(x);
      while (jt != st.end() && jt->second >= y) {
        added += (jt->first - t) * (h - y);
        t = jt->first;
        h = jt->second;
        jt = st.erase(jt);
      }
      const double right = jt == st.end() ? ref[0] : jt->first;
      added += (right - t) * (h - y);
      st.emplace_hint(jt, x, y);
      area += added;
    }
    const double znext = i + 1 < pts.size() ? pts[i + 1][2] : ref[2];
    volume += area * (znext - pts[i][2]);
  }
  return volume;
}

Normalisation Normalisation::from_spec(const Spec& s) {
  const double T = s.journey_length.value;
  auto mx = [](const std::vector<Number>& v) {
    double m = 0;
    for (const auto& x : v) m = std::max(m, x.value);
    return m;
  };
  double pmin = s.progress[0].value;
  for (const auto& x : s.progress) pmin = std::min(pmin, x.value);
  const double pmax = mx(s.progress);
  Normalisation n;
  n.offset = {0, -pmax * T, 0};
  n.scale = {std::max(mx(s.nuisance) * T, 1e-300), std::max((pmax - pmin) * T, 1e-300),
             std::max(mx(s.risk) * T, 1e-300)};
  return n;
}

Point Normalisation::operator()(const std::array<double, 3>& v) const noexcept {
  const Point f{v[0], -v[1], v[2]};
  Point out;
  for (int i = 0; i < 3; ++i) out[i] = (f[i] - offset[i]) / scale[i];
  return out;
}

namespace {
// The project's pool (common/core), in chunks of 8: one batch holds hundreds of cheap
// fingerprints or evaluations, so a chunk amortises the hand-out.
constexpr int kChunk = 8;

struct Cached {
  std::array<double, 3> value;
  std::array<float, 3> bound;  // rounded up below
};
Cached make_cached(const Evaluation& e) {
  Cached c{e.value, {}};
  for (int o = 0; o < 3; ++o)
    c.bound[o] =
        e.bound[o] > 0 ? std::nextafter(static_cast<float>(e.bound[o]), std::numeric_limits<float>::infinity()) : 0.0f;
  return c;
}
std::array<double, 3> widen(const std::array<float, 3>& b) { return {b[0], b[1], b[2]}; }

// Open-addressing table from 128-bit fingerprints to values. Grows up to 2^21 slots; when
// that fills up it starts afresh (recent controllers are the ones offspring repeat).
class Memo {
 public:
  Memo() : slots_(size_t{1} << 12) {}
  const Cached* find(const std::array<uint64_t, 2>& k) const {
    const size_t mask = slots_.size() - 1;
    for (size_t i = k[0] & mask;; i = (i + 1) & mask) {
      const Slot& s = slots_[i];
      if (!s.used) return nullptr;
      if (s.key == k) return &s.value;
    }
  }
  void insert(const std::array<uint64_t, 2>& k, const Cached& v) {
    if (size_ * 10 >= slots_.size() * 7) {
      if (slots_.size() < kMaxSlots) {
        std::vector<Slot> old(slots_.size() * 2);
        old.swap(slots_);
        size_ = 0;
        for (const Slot& s : old)
          if (s.used) place(s.key, s.value);
      } else {
        std::fill(slots_.begin(), slots_.end(), Slot{});
        size_ = 0;
      }
    }
    place(k, v);
  }

 private:
  static constexpr size_t kMaxSlots = size_t{1} << 21;
  struct Slot {
    std::array<uint64_t, 2> key{};
    Cached value{};
    bool used = false;
  };
  void place(const std::array<uint64_t, 2>& k, const Cached& v) {
    const size_t mask = slots_.size() - 1;
    for (size_t i = k[0] & mask;; i = (i + 1) & mask) {
      Slot& s = slots_[i];
      if (!s.used) {
        s = Slot{k, v, true};
        ++size_;
        return;
      }
      if (s.key == k) return;
    }
  }
  std::vector<Slot> slots_;
  size_t size_ = 0;
};

// Evaluates a batch with memoisation on the equivalence of controllers. Deterministic: the
// values of a controller do not depend on which thread computes them.
class BatchEvaluator {
 public:
  BatchEvaluator(const DesignSpace& ds, const EvalSettings& st, ThreadPool& pool,
                 std::shared_ptr<const PopulationSpace> population)
      : ds_(ds), st_(st), pool_(pool), pop_(std::move(population)) {
    for (int t = 0; t < pool.threads(); ++t) {
      if (pop_)
        pev_.push_back(std::make_unique<PopulationEvaluator>(*pop_));
      else
        ev_.push_back(std::make_unique<Evaluator>(ds));
    }
  }
  void evaluate(std::vector<Individual>& batch) {
    const int n = static_cast<int>(batch.size());
    keys_.resize(static_cast<size_t>(n));
    pool_.run(
        n,
        [&](int, int i) {
          const Options& o = batch[static_cast<size_t>(i)].options;
          keys_[static_cast<size_t>(i)] = pop_ ? pop_->equivalence_fingerprint(o) : ds_.equivalence_fingerprint(o);
        },
        kChunk);
    std::vector<int> miss;  // first index of each key not yet known
    std::vector<int> slot(static_cast<size_t>(n), -1);
    pending_.clear();
    pending_.reserve(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
      const auto& k = keys_[static_cast<size_t>(i)];
      if (const Cached* c = cache_.find(k)) {
        batch[static_cast<size_t>(i)].value = c->value;
        batch[static_cast<size_t>(i)].bound = widen(c->bound);
        continue;
      }
      auto [it, fresh] = pending_.emplace(k, static_cast<int>(miss.size()));
      if (fresh) miss.push_back(i);
      slot[static_cast<size_t>(i)] = it->second;
    }
    results_.resize(miss.size());
    pool_.run(
        static_cast<int>(miss.size()),
        [&](int t, int j) {
          const Options& o = batch[static_cast<size_t>(miss[static_cast<size_t>(j)])].options;
          const Evaluation e =
              pop_ ? pev_[static_cast<size_t>(t)]->evaluate(o, st_) : ev_[static_cast<size_t>(t)]->evaluate(o, st_);
          results_[static_cast<size_t>(j)] = make_cached(e);
        },
        kChunk);
    for (size_t j = 0; j < miss.size(); ++j) {
      cache_.insert(keys_[static_cast<size_t>(miss[j])], results_[j]);
      for (int o = 0; o < 3; ++o) {
        const double v = std::abs(results_[j].value[o]);
        if (results_[j].bound[o] > 0) max_rel_ = std::max(max_rel_, v > 0 ? results_[j].bound[o] / v : 1.0);
      }
    }
    for (int i = 0; i < n; ++i)
      if (slot[static_cast<size_t>(i)] >= 0) {
        batch[static_cast<size_t>(i)].value = results_[static_cast<size_t>(slot[static_cast<size_t>(i)])].value;
        batch[static_cast<size_t>(i)].bound = widen(results_[static_cast<size_t>(slot[static_cast<size_t>(i)])].bound);
      }
    requested_ += n;
    unique_ += static_cast<long>(miss.size());
  }
  long requested() const { return requested_; }
  long unique() const { return unique_; }
  double max_relative_bound() const { return max_rel_; }

 private:
  const DesignSpace& ds_;
  EvalSettings st_;
  ThreadPool& pool_;
  std::shared_ptr<const PopulationSpace> pop_;
  std::vector<std::unique_ptr<Evaluator>> ev_;
  std::vector<std::unique_ptr<PopulationEvaluator>> pev_;
  Memo cache_;
  struct KeyHash {
    size_t operator()(const std::array<uint64_t, 2>& k) const noexcept { return static_cast<size_t>(k[0]); }
  };
  std::unordered_map<std::array<uint64_t, 2>, int, KeyHash> pending_;  // misses of this batch
  std::vector<std::array<uint64_t, 2>> keys_;
  std::vector<Cached> results_;
  long requested_ = 0, unique_ = 0;
  double max_rel_ = 0;
};

// Environmental selection: distinct points first, by (rank, -crowding); copies of an
// already-kept point only fill what is left. Sets rank/crowd of the survivors.
void select(std::vector<Individual>& pool, size_t keep, std::vector<int>& rank_out, std::vector<double>& crowd_out) {
  std::vector<Point> f(pool.size());
  for (size_t i = 0; i < pool.size(); ++i) f[i] = pool[i].f();
  std::vector<char> copy;
  const std::vector<int> rank = nondominated_ranks(f, copy);
  int fronts = 0;
  for (int r : rank) fronts = std::max(fronts, r + 1);
  std::vector<std::vector<int>> members(static_cast<size_t>(fronts));
  std::vector<int> copies;
  for (size_t i = 0; i < pool.size(); ++i) {
    if (copy[i])
      copies.push_back(static_cast<int>(i));
    else
      members[static_cast<size_t>(rank[i])].push_back(static_cast<int>(i));
  }
  std::vector<double> crowd(pool.size(), 0);
  std::vector<int> order;
  order.reserve(keep);
  // Whole fronts while they fit; the front that does not fit by crowding distance; only
  // crowding of the fronts actually compared matters, the others get theirs for tournaments.
  for (const auto& m : members) {
    if (order.size() >= keep) break;
    const auto d = crowding_distance(f, m);
    for (size_t k = 0; k < m.size(); ++k) crowd[static_cast<size_t>(m[k])] = d[k];
    if (order.size() + m.size() <= keep) {
      order.insert(order.end(), m.begin(), m.end());
      continue;
    }
    std::vector<int> s = m;
    std::sort(s.begin(), s.end(), [&](int a, int b) { return crowd[a] > crowd[b] || (crowd[a] == crowd[b] && a < b); });
    s.resize(keep - order.size());
    order.insert(order.end(), s.begin(), s.end());
  }
  if (order.size() < keep) {
    std::sort(copies.begin(), copies.end(),
              [&](int a, int b) { return rank[a] < rank[b] || (rank[a] == rank[b] && a < b); });
    for (size_t k = 0; k < copies.size() && order.size() < keep; ++k) order.push_back(copies[k]);
  }
  std::vector<Individual> next;
  next.reserve(order.size());
  rank_out.clear();
  crowd_out.clear();
  for (int i : order) {
    next.push_back(std::move(pool[static_cast<size_t>(i)]));
    rank_out.push_back(rank[static_cast<size_t>(i)] + (copy[static_cast<size_t>(i)] ? fronts : 0));
    crowd_out.push_back(crowd[static_cast<size_t>(i)]);
  }
  pool.swap(next);
}

std::vector<Individual> first_front(const std::vector<Individual>& pop) {
  std::vector<Point> f(pop.size());
  for (size_t i = 0; i < pop.size(); ++i) f[i] = pop[i].f();
  const auto rank = nondominated_ranks(f);
  std::vector<int> idx;
  for (size_t i = 0; i < pop.size(); ++i)
    if (rank[i] == 0) idx.push_back(static_cast<int>(i));
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return f[a] < f[b] || (f[a] == f[b] && a < b); });
  std::vector<Individual> out;
  for (size_t k = 0; k < idx.size(); ++k)
    if (k == 0 || f[idx[k]] != f[idx[k - 1]]) out.push_back(pop[static_cast<size_t>(idx[k])]);
  return out;
}

// The non-dominated members of a ∪ b, one per distinct point, in lexicographic order.
std::vector<Individual> merge_front(std::vector<Individual>&& a, const std::vector<Individual>& b) {
  const size_t na = a.size();
  std::vector<const Individual*> all;
  all.reserve(na + b.size());
  for (const auto& x : a) all.push_back(&x);
  for (const auto& x : b) all.push_back(&x);
  std::vector<Point> f(all.size());
  for (size_t i = 0; i < all.size(); ++i) f[i] = all[i]->f();
  std::vector<int> order(all.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int x, int y) { return f[x] < f[y] || (f[x] == f[y] && x < y); });
  std::pmr::monotonic_buffer_resource arena(order.size() * 64 + 1024);
  Staircase st(&arena);
  std::vector<Individual> out;
  for (size_t k = 0; k < order.size(); ++k) {
    const int p = order[k];
    if (k > 0 && f[order[k - 1]] == f[p]) continue;
    if (st.covers(f[p][1], f[p][2])) continue;
    st.insert(f[p][1], f[p][2]);
    out.push_back(static_cast<size_t>(p) < na ? std::move(a[static_cast<size_t>(p)]) : *all[static_cast<size_t>(p)]);
  }
  return out;
}

// The epsilon-grid archive (docs/synthesis.md "Archive"): keeps one member per occupied box
// of side eps (spec-normalised objectives), eps = 2^-j the finest dyadic grid, not finer than
// the one already in use, with at most `keep` occupied boxes. In each box the member with
// the smallest sum of normalised objectives (nearest the box's lower corner) stays, so
// every member dropped is within eps in every objective of the one kept in its box. Dyadic
// grids nest, so a coarser grid later merges whole boxes. Original order kept.
// `protect`: points (minimisation form) of which, when some member weakly dominates one, a
// member that does is always kept (the seeds: no hand-written controller the search was
// given is left undominated by the cap).
void thin(std::vector<Individual>& front, size_t keep, const Normalisation& norm, double& eps,
          const std::vector<Point>& protect = {}) {
  if (front.size() <= keep) return;
  std::vector<Point> f(front.size());
  for (size_t i = 0; i < front.size(); ++i) f[i] = norm(front[i].value);
  using Box = std::array<int64_t, 3>;
  auto box_of = [&](size_t i, double e) {
    Box b;
    for (int o = 0; o < 3; ++o) b[o] = static_cast<int64_t>(std::floor(f[i][o] / e));
    return b;
  };
  double e = eps > 0 ? eps : std::ldexp(1.0, -30);
  std::map<Box, size_t> best;
  for (;; e *= 2) {
    best.clear();
    for (size_t i = 0; i < front.size(); ++i) {
      auto [it, fresh] = best.emplace(box_of(i, e), i);
      if (!fresh) {
        const size_t j = it->second;
        if (f[i][0] + f[i][1] + f[i][2] < f[j][0] + f[j][1] + f[j][2]) it->second = i;
      }
    }
    if (best.size() <= keep) break;
  }
  eps = e;
  std::vector<size_t> order;
  order.reserve(best.size());
  for (const auto& [b, i] : best) order.push_back(i);
  std::sort(order.begin(), order.end());
  if (!protect.empty()) {
    // The front is in lexicographic order of f, so a point's weak dominators are a prefix.
    std::vector<char> kept(front.size(), 0);
    for (size_t i : order) kept[i] = 1;
    for (const Point& p : protect) {
      long any = -1;
      bool covered = false;
      for (size_t i = 0; i < front.size() && !covered; ++i) {
        const Point q = front[i].f();
        if (q[0] > p[0]) break;
        if (q[1] <= p[1] && q[2] <= p[2]) {
          if (kept[i])
            covered = true;
          else if (any < 0)
            any = static_cast<long>(i);
        }
      }
      if (!covered && any >= 0) {
        kept[static_cast<size_t>(any)] = 1;
        order.push_back(static_cast<size_t>(any));
      }
    }
    std::sort(order.begin(), order.end());
  }
  std::vector<Individual> out;
  out.reserve(order.size());
  for (size_t i : order) out.push_back(std::move(front[i]));
  front.swap(out);
}

double front_hv(const std::vector<Individual>& front, const Normalisation& norm) {
  std::vector<Point> p;
  p.reserve(front.size());
  for (const auto& ind : front) p.push_back(norm(ind.value));
  return hypervolume3(std::move(p), {1, 1, 1});
}
}  // namespace

struct BatchEvaluation::Impl {
  Impl(const DesignSpace& ds, const EvalSettings& eval, int threads, std::shared_ptr<const PopulationSpace> pop)
      : pool(threads), be(ds, eval, pool, std::move(pop)) {}
  ThreadPool pool;
  BatchEvaluator be;
};
BatchEvaluation::BatchEvaluation(const DesignSpace& ds, const EvalSettings& eval, int threads,
                                 std::shared_ptr<const PopulationSpace> population)
    : p_(new Impl(ds, eval, threads, std::move(population))) {}
BatchEvaluation::~BatchEvaluation() { delete p_; }
void BatchEvaluation::evaluate(std::vector<Individual>& batch) { p_->be.evaluate(batch); }
long BatchEvaluation::requested() const { return p_->be.requested(); }
long BatchEvaluation::unique() const { return p_->be.unique(); }
double BatchEvaluation::max_relative_bound() const { return p_->be.max_relative_bound(); }
void BatchEvaluation::parallel_for(int n, const std::function<void(int, int)>& fn) { p_->pool.run(n, fn, kChunk); }
int BatchEvaluation::threads() const { return p_->pool.threads(); }

std::vector<Individual> nondominated_union(std::vector<Individual>&& a, const std::vector<Individual>& b) {
  return merge_front(std::move(a), b);
}
double front_hypervolume(const std::vector<Individual>& front, const Normalisation& norm) {
  return front_hv(front, norm);
}
void epsilon_grid_thin(std::vector<Individual>& front, size_t keep, const Normalisation& norm, double& eps) {
  thin(front, keep, norm, eps);
}

SearchResult nsga2(const DesignSpace& ds, const SearchSettings& st) {
  const auto t0 = std::chrono::steady_clock::now();
  const int L = ds.option_count();
  const uint32_t C = static_cast<uint32_t>(ds.combinations());
  const size_t N = static_cast<size_t>(std::max(2, st.population + (st.population & 1)));
  const double pm = st.mutation_probability < 0 ? 1.0 / L : st.mutation_probability;
  const Normalisation norm = Normalisation::from_spec(ds.spec());
  Rng rng(st.seed);
  BatchEvaluation batch(ds, st.eval, st.threads, st.drivers);
  BatchEvaluation& be = batch;
  double archive_eps = 0;
  const size_t cap = static_cast<size_t>(std::max(1, st.archive_limit));
  std::vector<Point> protect;  // the seeds' points, once evaluated
  auto capped = [&](std::vector<Individual>& a) {
    if (a.size() * 4 > cap * 5) thin(a, cap, norm, archive_eps, protect);
  };

  std::vector<Individual> pop(N);
  for (auto& ind : pop) {
    ind.options.resize(static_cast<size_t>(L));
    for (auto& g : ind.options) g = static_cast<uint16_t>(rng.below(C));
  }
  be.evaluate(pop);
  std::vector<Individual> archive;
  if (st.archive) archive = merge_front({}, pop);
  // Seeds: evaluated like any member; they enter the archive and compete with the random
  // population for the N places (no random draw depends on them).
  std::vector<Individual> seeded(st.seeds.size());
  double seconds_seeding = 0;
  long seed_paid = 0;
  if (!st.seeds.empty()) {
    const auto s0 = std::chrono::steady_clock::now();
    for (size_t i = 0; i < st.seeds.size(); ++i) {
      ds.check(st.seeds[i]);
      seeded[i].options = st.seeds[i];
    }
    const long before = be.unique();
    be.evaluate(seeded);
    seed_paid = be.unique() - before;
    for (const auto& x : seeded) protect.push_back(x.f());
    if (st.archive) {
      archive = merge_front(std::move(archive), seeded);
      capped(archive);
    }
    for (auto& x : seeded) pop.push_back(std::move(x));
    seconds_seeding = std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count();
  }
  std::vector<int> rank;
  std::vector<double> crowd;
  select(pop, N, rank, crowd);

  auto better = [&](size_t a, size_t b) {  // crowded comparison
    if (rank[a] != rank[b]) return rank[a] < rank[b];
    return crowd[a] > crowd[b];
  };
  auto tournament = [&]() -> size_t {
    const size_t a = rng.below(static_cast<uint32_t>(N)), b = rng.below(static_cast<uint32_t>(N));
    return better(b, a) ? b : a;
  };
  SearchProgress prog;
  prog.generations = st.generations;
  auto lap = [last = std::chrono::steady_clock::now()](double& acc) mutable {
    const auto now = std::chrono::steady_clock::now();
    acc += std::chrono::duration<double>(now - last).count();
    last = now;
  };
  double ignore = 0;
  lap(ignore);
  for (int gen = 1; gen <= st.generations; ++gen) {
    std::vector<Individual> kids(N);
    for (size_t k = 0; k < N; k += 2) {
      const Options& p1 = pop[tournament()].options;
      const Options& p2 = pop[tournament()].options;
      Options c1 = p1, c2 = p2;
      if (rng.uniform() < st.crossover_probability)
        for (int i = 0; i < L; ++i)
          if (rng.next() & 1) std::swap(c1[static_cast<size_t>(i)], c2[static_cast<size_t>(i)]);
      for (Options* c : {&c1, &c2})
        for (auto& g : *c)
          if (rng.uniform() < pm) g = static_cast<uint16_t>(rng.below(C));
      kids[k].options = std::move(c1);
      kids[k + 1].options = std::move(c2);
    }
    lap(prog.seconds_varying);
    be.evaluate(kids);
    lap(prog.seconds_evaluating);
    if (st.archive) {
      archive = merge_front(std::move(archive), kids);
      capped(archive);
    }
    for (auto& k : kids) pop.push_back(std::move(k));
    select(pop, N, rank, crowd);
    lap(prog.seconds_selecting);
    if (st.on_generation) {
      prog.generation = gen;
      prog.evaluations = be.requested();
      prog.unique_evaluations = be.unique();
      if (gen == 1 || gen % std::max(1, st.hypervolume_every) == 0 || gen == st.generations) {
        const auto front = st.archive ? archive : first_front(pop);
        prog.front_size = static_cast<int>(front.size());
        prog.hypervolume = front_hv(front, norm);
      }
      prog.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      st.on_generation(prog);
      lap(ignore);
    }
  }
  SearchResult res;
  res.front = st.archive ? std::move(archive) : first_front(pop);
  res.population = std::move(pop);
  if (st.local_search_budget > 0)
    res.local = pareto_local_search(ds, res.front, batch, st.local_search_budget, st.local_search_pairs,
                                    [&](std::vector<Individual>& a) { capped(a); });
  res.archive_epsilon = archive_eps;
  res.seed_count = static_cast<long>(st.seeds.size());
  res.seed_unique_evaluations = seed_paid;
  res.seconds_seeding = seconds_seeding;
  prog.generation = st.generations;
  prog.evaluations = be.requested();
  prog.unique_evaluations = be.unique();
  prog.front_size = static_cast<int>(res.front.size());
  prog.hypervolume = front_hv(res.front, norm);
  prog.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res.stats = prog;
  res.max_relative_bound = be.max_relative_bound();
  return res;
}

int choose_default(const std::vector<Individual>& front, const Choice& c) {
  std::vector<int> ok;
  for (size_t i = 0; i < front.size(); ++i) {
    const auto& v = front[i].value;
    if (!std::isnan(c.max_nuisance) && v[0] > c.max_nuisance) continue;
    if (!std::isnan(c.min_progress) && v[1] < c.min_progress) continue;
    if (!std::isnan(c.max_risk) && v[2] > c.max_risk) continue;
    ok.push_back(static_cast<int>(i));
  }
  if (ok.empty()) return -1;
  Point lo{}, hi{};
  for (int o = 0; o < 3; ++o) {
    lo[o] = std::numeric_limits<double>::infinity();
    hi[o] = -lo[o];
  }
  for (int i : ok)
    for (int o = 0; o < 3; ++o) {
      const double f = front[static_cast<size_t>(i)].f()[o];
      lo[o] = std::min(lo[o], f);
      hi[o] = std::max(hi[o], f);
    }
  int best = ok[0];
  double bestd = std::numeric_limits<double>::infinity();
  for (int i : ok) {
    double d = 0;
    for (int o = 0; o < 3; ++o) {
      const double f = front[static_cast<size_t>(i)].f()[o];
      const double x = hi[o] > lo[o] ? (f - lo[o]) / (hi[o] - lo[o]) : 0;
      d += x * x;
    }
    if (d < bestd) {
      bestd = d;
      best = i;
    }
  }
  return best;
}

}  // namespace safescad::synth
