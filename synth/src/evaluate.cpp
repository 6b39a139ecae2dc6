#include "safescad/synth/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/LU>

#include "dobrushin_kernels.hpp"
#include "safescad/synth/rng.hpp"

namespace safescad::synth {

const char* method_name(Method m) { return m == Method::deviation ? "deviation" : "uniformisation"; }

double Evaluation::max_relative_bound() const noexcept {
  double r = 0;
  for (int o = 0; o < 3; ++o)
    if (bound[o] > 0)
      r = std::max(r, value[o] != 0 ? bound[o] / std::abs(value[o]) : std::numeric_limits<double>::infinity());
  return r;
}

bool irreducible(const ReachableChain& ch) {
  // Every state reaches the initial state: backward search over reversed edges.
  const int n = ch.states();
  thread_local std::vector<int> count, rev, fill, stack;
  thread_local std::vector<char> seen;
  count.assign(static_cast<size_t>(n) + 1, 0);
  rev.resize(ch.col.size());
  for (int c : ch.col) ++count[static_cast<size_t>(c) + 1];
  for (int i = 0; i < n; ++i) count[static_cast<size_t>(i) + 1] += count[static_cast<size_t>(i)];
  fill.assign(count.begin(), count.end() - 1);
  for (int i = 0; i < n; ++i)
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t)
      rev[static_cast<size_t>(fill[static_cast<size_t>(ch.col[static_cast<size_t>(t)])]++)] = i;
  seen.assign(static_cast<size_t>(n), 0);
  stack.assign(1, 0);
  seen[0] = 1;
  int reached = 1;
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    for (int t = count[static_cast<size_t>(j)]; t < count[static_cast<size_t>(j) + 1]; ++t) {
      const int i = rev[static_cast<size_t>(t)];
      if (!seen[static_cast<size_t>(i)]) {
        seen[static_cast<size_t>(i)] = 1;
        ++reached;
        stack.push_back(i);
      }
    }
  }
  return reached == n;
}

// ---------------------------------------------------------------------------------------
// Poisson weights. The window [left, right] is grown from the mode with the ratio
// recurrences; outside it, the ratios p_{k+1}/p_k = lambda/(k+1) (right) and
// p_{k-1}/p_k = k/lambda (left) are bounded by their value at the window edge, so the tails
// are bounded by geometric series. Normalising by the window sum removes the error of the
// starting value.
PoissonWindow poisson_window(double lambda, double epsilon) {
  PoissonWindow w;
  const int mode = static_cast<int>(std::floor(lambda));
  std::vector<double> right{1.0}, left;
  // Unnormalised, relative to p_mode = 1. p_mode itself ~ 1/sqrt(2 pi lambda). lgamma_r:
  // std::lgamma writes the global signgam, a data race between the search's evaluation
  // threads (found by ThreadSanitizer, docs/sanitizers.md).
  int sign = 0;
  const double pm = std::exp(-lambda + mode * std::log(std::max(lambda, 1e-300)) - ::lgamma_r(mode + 1.0, &sign));
  const double eps_rel = epsilon / std::max(pm, 1e-300);
  int k = mode;
  for (;;) {
    const double rho = lambda / (k + 1.0);
    if (rho < 1) {
      const double tail = right.back() * rho / (1 - rho);
      const double excess = right.back() * rho * rho / ((1 - rho) * (1 - rho));
      if (tail * (k + 2.0) <= eps_rel && excess <= eps_rel) break;
    }
    right.push_back(right.back() * rho);
    ++k;
  }
  w.right = k;
  k = mode;
  double cur = 1.0;
  while (k > 0) {
    const double rho = k / lambda;  // p_{k-1} / p_k, decreasing to the left
    if (rho < 1 && cur * rho / (1 - rho) * (k + 1.0) <= eps_rel) break;
    cur *= rho;
    left.push_back(cur);
    --k;
  }
  w.left = k;
  w.p.reserve(left.size() + right.size());
  for (auto it = left.rbegin(); it != left.rend(); ++it) w.p.push_back(*it);
  for (double v : right) w.p.push_back(v);
  double total = 0;
  for (auto it = w.p.rbegin(); it != w.p.rend(); ++it) total += *it;  // small to large (right part)
  for (double& v : w.p) v /= total;
  const double pl = w.p.front(), pr = w.p.back();
  if (w.left > 0) {
    const double rho = w.left / lambda;
    w.left_tail = pl * rho / (1 - rho);
  }
  const double rho = lambda / (w.right + 1.0);
  w.right_tail = pr * rho / (1 - rho);
  w.right_tail_excess = pr * rho * rho / ((1 - rho) * (1 - rho));
  return w;
}

namespace {
// u <- P u for the uniformised chain P = I + Q / Lambda.
void step(const ReachableChain& ch, double inv_lambda, const double* u, double* out) {
  const int n = ch.states();
  for (int i = 0; i < n; ++i) {
    double acc = 0;
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t)
      acc += ch.rate[static_cast<size_t>(t)] * (u[ch.col[static_cast<size_t>(t)]] - u[i]);
    out[i] = u[i] + acc * inv_lambda;
  }
}
double max_exit(const ReachableChain& ch) {
  double m = 0;
  for (double e : ch.exit) m = std::max(m, e);
  return m;
}
}  // namespace

TransientValue transient_at_initial(const ReachableChain& ch, const std::vector<double>& v, double t, double epsilon) {
  TransientValue out;
  const double lambda = max_exit(ch);
  double vmax = 0;
  for (double x : v) vmax = std::max(vmax, std::abs(x));
  if (lambda == 0 || vmax == 0) {
    out.value = v[0];
    return out;
  }
  const PoissonWindow w = poisson_window(lambda * t, std::min(1e-20, epsilon));
  const int n = ch.states();
  std::vector<double> a(v), b(static_cast<size_t>(n));
  double acc = 0;
  for (int k = 0; k <= w.right; ++k) {
    if (k >= w.left) acc += w.p[static_cast<size_t>(k - w.left)] * a[0];
    if (k < w.right) {
      step(ch, 1.0 / lambda, a.data(), b.data());
      a.swap(b);
    }
  }
  out.value = acc;
  out.bound = vmax * (w.left_tail + w.right_tail);
  out.steps = w.right;
  return out;
}

Evaluation evaluate_uniformisation(const ReachableChain& ch, double T, double epsilon) {
  Evaluation e;
  e.method = Method::uniformisation;
  e.states = ch.states();
  const double lambda = max_exit(ch);
  if (lambda == 0) {
    for (int o = 0; o < 3; ++o) e.value[o] = T * ch.reward[o][0];
    return e;
  }
  // integral_0^T e^{Qt} dt = (1/Lambda) sum_k P(N(Lambda T) > k) P^k.
  const PoissonWindow w = poisson_window(lambda * T, std::min(1e-20, epsilon));
  // P(N > k) for k in the window, by summing the window from the right (small terms first).
  std::vector<double> tail(w.p.size());
  double s = 0;
  for (size_t i = w.p.size(); i-- > 0;) {
    tail[i] = s;  // P(N > left + i), without the right tail beyond the window
    s += w.p[i];
  }
  const int n = ch.states();
  std::array<std::vector<double>, 3> a, b;
  double rmax[3] = {0, 0, 0};
  for (int o = 0; o < 3; ++o) {
    a[o] = ch.reward[o];
    b[o].resize(static_cast<size_t>(n));
    for (double x : a[o]) rmax[o] = std::max(rmax[o], std::abs(x));
  }
  double acc[3] = {0, 0, 0};
  for (int k = 0; k <= w.right; ++k) {
    const double wk = k < w.left ? 1.0 : tail[static_cast<size_t>(k - w.left)];
    for (int o = 0; o < 3; ++o) {
      if (rmax[o] == 0) continue;
      acc[o] += wk * a[o][0];
      if (k < w.right) {
        step(ch, 1.0 / lambda, a[o].data(), b[o].data());
        a[o].swap(b[o]);
      }
    }
  }
  // Dropped: for k < left, P(N <= k) <= left_tail; in the window, the right tail mass;
  // beyond the window, sum_{k > right} P(N > k).
  const double dropped = w.left * w.left_tail + (w.right + 1.0) * w.right_tail + w.right_tail_excess;
  for (int o = 0; o < 3; ++o) {
    e.value[o] = acc[o] / lambda;
    e.bound[o] = rmax[o] * dropped / lambda;
  }
  e.uniformisation_steps = w.right;
  return e;
}

// ---------------------------------------------------------------------------------------
// The Dobrushin tier: the bound is computed here, its kernels (series terms, clamping,
// single-precision squaring) are in dobrushin_kernels.cpp.
namespace {
// Start of the squarings, a = Lambda tau0 (1: see the count N below), and the number of
// series terms there (measured: a = 0.25 ... 2 with the matching K cost the same to within
// 5 %).
constexpr double kDobrushinStart = 1.0;
constexpr int kDobrushinTerms = 12;
static_assert(kDobrushinStart == 1.0, "dobrushin_bound counts the steps N for a = 1");

struct DobrushinWork {
  std::vector<double> cur, next, acc, coef, diag;
  std::vector<float> A, B, colmin;
};

// Bound on delta(e^{QT}), the Dobrushin ergodicity coefficient, from an entrywise lower
// bound L <= e^{Q tau}: delta(e^{Q tau}) <= 1 - sum_k min_i L_ik, and delta is
// submultiplicative, so delta(e^{QT}) <= delta(e^{Q tau})^floor(T / tau).
//  - L starts at tau0 = a / Lambda as the uniformisation series
//    e^{-a} sum_{k <= K} a^k P^k / k!, P = I + Q / Lambda (sparse products): every term is
//    >= 0, so truncation only lowers it (a = 1, K = 12: the dropped mass is < 1e-10 per row;
//    after j squarings it costs at most 2^j 1e-10 of beta);
//  - then it is squared until good (products of nonnegative lower bounds are lower bounds).
// The series in double, the squarings in single precision (the bound needs only a few
// digits). Rounding: every computed entry is a sum of at most n + 1 nonnegative products,
// with coefficients themselves rounded, so it is at most (1 + (n + 4) u) times the exact
// value of the same formula (no underflow, see kTiny/kTinyD); each step is deflated by
// 1 - 4 (n + 2) eps (eps = 2u, per precision) below that, so L stays a lower bound in
// floating point. The sum of the column minima, 1 - beta, the powers and
// the number of steps N tau0 <= T are rounded the safe way explicitly. Stops as soon as
// `good(bound)` holds; returns the best bound found and the number of squarings in
// `squarings`.
template <class Good>
double dobrushin_bound(const ReachableChain& ch, double T, DobrushinWork& w, Good&& good, int& squarings) {
  const int n = ch.states();
  const int ld = (n + 15) / 16 * 16, rows = (n + 3) / 4 * 4;
  const size_t nn = static_cast<size_t>(rows) * static_cast<size_t>(ld);
  double lambda = 0;
  for (double e : ch.exit) lambda = std::max(lambda, e);
  squarings = 0;
  if (!(lambda > 0)) return 1.0;
  const double eps = std::numeric_limits<double>::epsilon();
  const float epsf = std::numeric_limits<float>::epsilon();
  const double deflate = 1.0 - 4.0 * (n + 2) * eps;  // the series (double)
  // The squarings (float): exact, 1 - (n + 2) 2^-21.
  const float deflate_f = static_cast<float>(1.0 - 4.0 * (n + 2) * static_cast<double>(epsf));
  // a <= Lambda T also after rounding (tau0 <= T); then N = 1 when a < kDobrushinStart.
  const double a = std::min(kDobrushinStart, lambda * T * (1.0 - 4.0 * eps));
  const int terms = kDobrushinTerms;
  w.cur.assign(nn, 0.0);
  w.next.assign(nn, 0.0);
  for (int i = 0; i < n; ++i) w.cur[static_cast<size_t>(i) * static_cast<size_t>(ld) + static_cast<size_t>(i)] = 1.0;
  w.acc = w.cur;
  const size_t nnz = ch.rate.size();
  w.coef.resize(nnz);
  w.diag.resize(static_cast<size_t>(n));
  for (int k = 1; k <= terms; ++k) {
    // Term k = (a / k) P term_{k-1}, deflated. The diagonal of P is taken 2 eps below the
    // computed 1 - exit / Lambda (which may cancel); coefficients below kTinyD are dropped.
    const double s = a / k * deflate;
    for (size_t t = 0; t < nnz; ++t) {
      const double c = ch.rate[t] / lambda * s;
      w.coef[t] = c < detail::kTinyD ? 0.0 : c;
    }
    for (int i = 0; i < n; ++i) {
      const double c = std::max(0.0, 1.0 - ch.exit[static_cast<size_t>(i)] / lambda - 2 * eps) * s;
      w.diag[static_cast<size_t>(i)] = c < detail::kTinyD ? 0.0 : c;
    }
    detail::series_term(n, ld, ch.row_begin.data(), ch.col.data(), w.coef.data(), w.diag.data(), w.cur.data(),
                        w.next.data(), w.acc.data());
    w.cur.swap(w.next);
  }
  // The sum of the K + 1 terms and e^{-a} (exp within an ulp), then the rounding to float
  // (half an ulp up at most) and the product with final_scale in float: 2 eps_f lower.
  const double final_scale = std::exp(-a) * (1.0 - 4.0 * (terms + 4) * eps);
  const float to_float = 1.0f - 2.0f * epsf;
  w.A.resize(nn);
  w.B.assign(nn, 0.0f);
  w.colmin.resize(static_cast<size_t>(ld));
  for (size_t r = 0; r < nn; ++r) w.A[r] = static_cast<float>(w.acc[r] * final_scale) * to_float;
  detail::clamp_rows(n, ld, w.A.data(), w.colmin.data());
  // t = N tau0 + r, N = floor(T Lambda / a) rounded down safely; at level j (tau_j = 2^j
  // tau0), N = q_j 2^j + sum_{i<j} bit_i 2^i, so delta(e^{QT}) <= delta_j^q_j prod_{i<j}
  // delta_i^bit_i: the lower levels pay for the part of T that q_j tau_j leaves over.
  double N = 1.0;
  if (a == kDobrushinStart) {  // a = 1: N = floor of the exact product Lambda T (= p + err)
    const double p = lambda * T, err = std::fma(lambda, T, -p);
    N = std::floor(p);
    if (N - p > err) N -= 1;  // N - p is exact
  }
  double low = 1.0, best = 1.0;
  for (int j = 0;; ++j) {
    double beta = 0;
    for (int k = 0; k < n; ++k) beta += static_cast<double>(w.colmin[static_cast<size_t>(k)]);
    beta *= 1.0 - 4.0 * (n + 2) * eps;  // the double sum of n floats
    // Upwards: 1 - beta rounded to nearest, then one ulp up; pow within an ulp, then 4 up;
    // never below the smallest normal number (pow's accuracy ends there).
    const double delta = std::min(1.0, std::nextafter(1.0 - beta, 2.0));
    const double q = std::floor(std::ldexp(N, -j));  // exact
    const double b = std::max(std::pow(delta, q) * low * (1.0 + 8.0 * eps), std::numeric_limits<double>::min());
    best = std::min(best, std::min(1.0, b));
    if (good(best) || j >= 64 || q < 2) break;
    if (q - 2 * std::floor(q / 2) != 0)
      low = std::max(low * delta * (1.0 + 4.0 * eps), std::numeric_limits<double>::min());
    detail::square_f(n, rows, ld, w.A.data(), w.B.data(), deflate_f, w.colmin.data());
    w.A.swap(w.B);
    ++squarings;
  }
  return best;
}
}  // namespace

double dobrushin_coefficient_bound(const ReachableChain& ch, double t, int* squarings) {
  thread_local DobrushinWork w;
  int sq = 0;
  const double b = dobrushin_bound(
      ch, t, w, [](double) { return false; }, sq);
  if (squarings) *squarings = sq;
  return b;
}

namespace {
// Stationary vector (unnormalised) of the idle chain G_ij = sum of rates i -> x with
// successor(x) = j, by Grassmann-Taksar-Heyman elimination (no subtractions).
void gth_stationary(const ReachableChain& ch, Eigen::MatrixXd& A, Eigen::VectorXd& pi) {
  const int n = ch.idle_count;
  A.setZero(n, n);
  for (int i = 0; i < n; ++i)
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t) {
      const int x = ch.col[static_cast<size_t>(t)];
      const int j =
          x < n ? x : ch.successor[static_cast<size_t>(x)];  // idle -> idle (perception) or via an active state
      if (j != i) A(i, j) += ch.rate[static_cast<size_t>(t)];
    }
  for (int k = n - 1; k > 0; --k) {
    double s = 0;
    for (int j = 0; j < k; ++j) s += A(k, j);
    if (!(s > 0)) throw UnsupportedChain("deviation method: GTH elimination found a closed class (not irreducible)");
    for (int i = 0; i < k; ++i) A(i, k) /= s;
    for (int i = 0; i < k; ++i)
      if (A(i, k) != 0)
        for (int j = 0; j < k; ++j)
          if (j != i) A(i, j) += A(i, k) * A(k, j);
  }
  pi.resize(n);
  pi(0) = 1;
  for (int k = 1; k < n; ++k) {
    double x = 0;
    for (int i = 0; i < k; ++i) x += pi(i) * A(i, k);
    pi(k) = x;
  }
}
}  // namespace

struct Evaluator::Work {
  Eigen::MatrixXd M, rhs, Y, A;
  DobrushinWork dob;
  Eigen::VectorXd pi, e0, e0w;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  std::vector<double> pif, sq;
  std::array<std::vector<double>, 3> hf;
  ReachableChain chain, mrm_chain;
};

Evaluator::Evaluator(const DesignSpace& ds) : ds_(ds), w_(new Work) {}
Evaluator::~Evaluator() { delete w_; }

Evaluation Evaluator::evaluate(const Options& o, const EvalSettings& settings) {
  ds_.build_into(o, w_->chain);
  return evaluate_chain(w_->chain, settings);
}

MrmMeasures Evaluator::mrm_measures(const Options& o, const EvalSettings& settings) {
  if (!ds_.has_mrm()) throw std::invalid_argument("MRM measures: the spec has no [mrm] model");
  ReachableChain& ch = w_->mrm_chain;
  ds_.build_into(o, ch);
  // Objective 0 becomes the MRM count (its start rate as a reward), objective 2 the state
  // risk alone (the impulse rate taken out again); progress is left as it is.
  for (size_t i = 0; i < ch.mrm_rate.size(); ++i) {
    ch.reward[2][i] = ds_.spec().reward(Objective::risk, ds_.level_of(ch.global[i]), ds_.combination_of(ch.global[i]));
    ch.reward[0][i] = ch.mrm_rate[i];
  }
  const Evaluation e = evaluate_chain(ch, settings);
  MrmMeasures m;
  m.mrms = e.value[0];
  m.mrms_bound = e.bound[0];
  m.risk_state = e.value[2];
  m.risk_state_bound = e.bound[2];
  m.remainder = e.method == Method::deviation ? e.remainder : "none (uniformisation)";
  return m;
}

Evaluation Evaluator::evaluate_chain(const ReachableChain& ch, const EvalSettings& st) {
  const double T = ds_.spec().journey_length.value;
  if (st.method == Method::uniformisation) return evaluate_uniformisation(ch, T, st.epsilon);
  if (!irreducible(ch)) {
    if (!st.fallback)
      throw UnsupportedChain("deviation method: the reachable chain (" + std::to_string(ch.states()) +
                             " states) is not irreducible; use uniformisation");
    Evaluation e = evaluate_uniformisation(ch, T, st.epsilon);
    e.fallback_used = true;
    return e;
  }
  Work& w = *w_;
  const int ni = ch.idle_count, ns = ch.states();
  Evaluation e;
  e.method = Method::deviation;
  e.states = ns;

  // Poisson equation Q h = g 1 - r with h(s0) = 0, active states eliminated exactly:
  // h_x = h_succ(x) + (r_x - g) / mu_x. Unknowns: h over idle states but s0, and g (column 0).
  // Idle -> idle transitions (a true level change the analyser does not report) enter M
  // directly.
  w.M.setZero(ni, ni);
  w.rhs.setZero(ni, 3);
  w.e0.setZero(ni);
  for (int i = 0; i < ni; ++i) {
    double wi = 1;
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t) {
      const int x = ch.col[static_cast<size_t>(t)];
      const double q = ch.rate[static_cast<size_t>(t)];
      if (x < ni) {
        w.M(i, x) += q;
        w.M(i, i) -= q;
        continue;
      }
      const double mux = ch.exit[static_cast<size_t>(x)];
      const int j = ch.successor[static_cast<size_t>(x)];
      w.M(i, j) += q;
      w.M(i, i) -= q;
      wi += q / mux;
      for (int o = 0; o < 3; ++o) w.rhs(i, o) -= q * ch.reward[o][static_cast<size_t>(x)] / mux;
    }
    for (int o = 0; o < 3; ++o) w.rhs(i, o) -= ch.reward[o][static_cast<size_t>(i)];
    w.e0(i) = -wi;
  }
  w.M.col(0) = w.e0;
  w.e0w = w.e0;
  w.lu.compute(w.M);
  w.Y.noalias() = w.lu.solve(w.rhs);
  w.e0.setZero();
  w.e0(0) = -1;
  // pi M = -e0^T: the stationary distribution on the idle states (same factorisation).
  w.pi.noalias() = w.lu.transpose().solve(w.e0);

  bool pi_ok = true;
  for (int i = 0; i < ni; ++i) pi_ok = pi_ok && w.pi(i) > 0 && std::isfinite(w.pi(i));
  if (!pi_ok) {
    // Probabilities below the rounding level of the LU solve: recompute them with the
    // subtraction-free GTH elimination on the idle chain (entrywise accurate), then
    // normalise by sum_i pi_i w_i = 1 (the active states' share).
    gth_stationary(ch, w.A, w.pi);
    double z = 0;
    for (int i = 0; i < ni; ++i) z += w.pi(i) * -w.e0w(i);
    w.pi /= z;
  }
  w.pif.assign(static_cast<size_t>(ns), 0.0);
  for (int i = 0; i < ni; ++i) w.pif[static_cast<size_t>(i)] = w.pi(i);
  for (int i = 0; i < ni; ++i)
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t) {
      const int x = ch.col[static_cast<size_t>(t)];
      if (x >= ni)
        w.pif[static_cast<size_t>(x)] += w.pi(i) * ch.rate[static_cast<size_t>(t)] / ch.exit[static_cast<size_t>(x)];
    }
  // A probability that underflows to exactly 0 (GTH is subtraction-free, so it is >= 0) is
  // allowed: such a state (e.g. an MRM chain's controller still undecided after hundreds of
  // seconds, e^{-1000}) adds nothing to the value, but rules out the gap certificate, which
  // divides by sqrt(pi); the Dobrushin and uniformisation tiers do not use pi.
  bool pi_zero = false;
  for (int i = 0; i < ns; ++i) {
    const double p = w.pif[static_cast<size_t>(i)];
    if (p == 0 && i > 0) {
      pi_zero = true;
      continue;
    }
    if (!(p > 0) || !std::isfinite(p))
      throw UnsupportedChain("deviation method: stationary solve failed (pi[" + std::to_string(i) +
                             "] = " + std::to_string(p) + ")");
  }

  std::array<double, 3> K{}, g{};
  for (int o = 0; o < 3; ++o) {
    auto& h = w.hf[o];
    h.resize(static_cast<size_t>(ns));
    g[o] = w.Y(0, o);
    h[0] = 0;
    for (int i = 1; i < ni; ++i) h[static_cast<size_t>(i)] = w.Y(i, o);
    double c = 0, g2 = 0;
    for (int x = ni; x < ns; ++x)
      h[static_cast<size_t>(x)] = h[static_cast<size_t>(ch.successor[static_cast<size_t>(x)])] +
                                  (ch.reward[o][static_cast<size_t>(x)] - g[o]) / ch.exit[static_cast<size_t>(x)];
    for (int i = 0; i < ns; ++i) {
      c += w.pif[static_cast<size_t>(i)] * h[static_cast<size_t>(i)];
      g2 += w.pif[static_cast<size_t>(i)] * ch.reward[o][static_cast<size_t>(i)];
    }
    // value = T g + h_centred(s0) - (e^{QT} h_centred)(s0), h_centred = h - c, h(s0) = 0.
    e.value[o] = T * g[o] - c + 0.0;  // + 0.0: no "-0" for rewards that are never earned
    e.rounding_indicator[o] = T * std::abs(g[o] - g2);
    double norm2 = 0;
    for (int i = 0; i < ns; ++i) {
      h[static_cast<size_t>(i)] -= c;
      norm2 += w.pif[static_cast<size_t>(i)] * h[static_cast<size_t>(i)] * h[static_cast<size_t>(i)];
    }
    // (e^{QT} h)(s0) = <f, e^{QT} h>_pi with f = 1_{s0} / pi_0 - 1 (pi e^{QT} h = 0), so
    // |remainder| <= ||f||_pi ||e^{QT} h||_pi <= sqrt((1 - pi_0) / pi_0) e^{-gap T} ||h||_pi.
    K[o] = std::sqrt(norm2 * std::max(0.0, 1.0 - w.pif[0]) / w.pif[0]);
  }

  // Which decay rate is needed so that every remainder bound meets epsilon.
  double s_need = 0;
  std::array<double, 3> target{};
  for (int o = 0; o < 3; ++o) {
    target[o] = st.epsilon * std::max(std::abs(e.value[o]), std::numeric_limits<double>::min());
    if (K[o] > target[o]) s_need = std::max(s_need, std::log(K[o] / target[o]) / T);
  }
  bool certified = true;
  double s_cert = 0;
  e.gap_needed = s_need;
  if (s_need > 0 && pi_zero) {
    certified = false;  // no gap certificate with a zero probability: the next tier
  } else if (s_need > 0) {
    // Certificate: A = -S_hat - s I + (s + c) u u^T positive definite, u = sqrt(pi), where
    // S_hat = Pi^{1/2} ((Q + Q*) / 2) Pi^{-1/2} is the symmetrised additive reversibilisation
    // (u is its null vector). Then <x, Q x>_pi <= -s ||x||_pi^2 for pi x = 0. A margin covers
    // rounding in forming A and in the Cholesky factorisation.
    s_cert = s_need * (1 + 1e-6);
    double dmax = 0;
    for (double x : ch.exit) dmax = std::max(dmax, x);
    const double margin = 64.0 * ns * std::numeric_limits<double>::epsilon() * dmax;
    w.sq.resize(static_cast<size_t>(ns));
    for (int i = 0; i < ns; ++i) w.sq[static_cast<size_t>(i)] = std::sqrt(w.pif[static_cast<size_t>(i)]);
    const double cshift = s_cert + dmax;
    // The matrix lives in the top-left corner of a buffer that only grows, and is factorised
    // in place: chains above ~128 states would otherwise allocate (mmap) and free it on
    // every evaluation, which costs milliseconds in page faults on this VM.
    if (w.A.rows() < ns) w.A.resize(ns, ns);
    auto A = w.A.topLeftCorner(ns, ns);
    for (int j = 0; j < ns; ++j)
      for (int i = 0; i < ns; ++i) A(i, j) = cshift * w.sq[static_cast<size_t>(i)] * w.sq[static_cast<size_t>(j)];
    for (int i = 0; i < ns; ++i) {
      A(i, i) += ch.exit[static_cast<size_t>(i)] - s_cert - margin;
      for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t) {
        const int j = ch.col[static_cast<size_t>(t)];
        // -(pi_i Q_ij) / (2 sqrt(pi_i pi_j)) into both (i, j) and (j, i).
        const double v =
            0.5 * ch.rate[static_cast<size_t>(t)] * w.sq[static_cast<size_t>(i)] / w.sq[static_cast<size_t>(j)];
        A(i, j) -= v;
        A(j, i) -= v;
      }
    }
    const Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(A);
    certified = llt.info() == Eigen::Success;
  }
  if (certified) {
    e.gap_certified = s_cert;
    for (int o = 0; o < 3; ++o) e.bound[o] = K[o] * std::exp(-s_cert * T);
    return e;
  }
  // Second tier: |remainder| <= delta(e^{QT}) osc(h), osc = max h - min h.
  std::array<double, 3> osc{};
  for (int o = 0; o < 3; ++o) {
    const auto [mn, mx] = std::minmax_element(w.hf[o].begin(), w.hf[o].end());
    osc[o] = *mx - *mn;
  }
  auto good = [&](double delta) {
    for (int o = 0; o < 3; ++o)
      if (delta * osc[o] > target[o] && K[o] > target[o]) return false;
    return true;
  };
  int squarings = 0;
  const double delta = dobrushin_bound(ch, T, w.dob, good, squarings);
  if (good(delta)) {
    e.remainder = "dobrushin";
    e.gap_certified = 0;
    e.dobrushin_squarings = squarings;
    for (int o = 0; o < 3; ++o) e.bound[o] = std::min(K[o], delta * osc[o]);
    return e;
  }
  if (!st.fallback)
    throw UnsupportedChain("deviation method: cannot certify a decay rate of " + std::to_string(s_need) +
                           "/s for the remainder; use uniformisation or allow the fallback");
  e.remainder = "uniformisation";
  // Compute the remainder itself, rigorously truncated.
  e.fallback_used = true;
  for (int o = 0; o < 3; ++o) {
    if (K[o] <= target[o]) {
      e.bound[o] = K[o];
      continue;
    }
    const TransientValue r = transient_at_initial(ch, w.hf[o], T, target[o]);
    e.value[o] -= r.value;
    e.bound[o] = r.bound;
    e.uniformisation_steps = std::max(e.uniformisation_steps, r.steps);
  }
  return e;
}

// ---------------------------------------------------------------------------------------
std::array<double, 3> MonteCarloResult::half_width(double z) const noexcept {
  std::array<double, 3> h{};
  for (int o = 0; o < 3; ++o) h[o] = z * stddev[o] / std::sqrt(static_cast<double>(runs));
  return h;
}

MonteCarloResult simulate(const ReachableChain& ch, double T, long runs, uint64_t seed) {
  MonteCarloResult res;
  res.runs = runs;
  Rng rng(seed);
  std::array<double, 3> sum{}, sum2{};
  for (long r = 0; r < runs; ++r) {
    std::array<double, 3> acc{};
    double t = 0;
    int s = 0;
    for (;;) {
      const double ex = ch.exit[static_cast<size_t>(s)];
      const double hold = ex > 0 ? rng.exponential(ex) : std::numeric_limits<double>::infinity();
      const double dt = std::min(hold, T - t);
      for (int o = 0; o < 3; ++o) acc[o] += ch.reward[o][static_cast<size_t>(s)] * dt;
      t += hold;
      if (t >= T) break;
      double u = rng.uniform() * ex;
      int next = ch.col[static_cast<size_t>(ch.row_begin[static_cast<size_t>(s) + 1] - 1)];
      for (int k = ch.row_begin[static_cast<size_t>(s)]; k < ch.row_begin[static_cast<size_t>(s) + 1]; ++k) {
        u -= ch.rate[static_cast<size_t>(k)];
        if (u < 0) {
          next = ch.col[static_cast<size_t>(k)];
          break;
        }
      }
      s = next;
    }
    for (int o = 0; o < 3; ++o) {
      sum[o] += acc[o];
      sum2[o] += acc[o] * acc[o];
    }
  }
  for (int o = 0; o < 3; ++o) {
    res.mean[o] = sum[o] / static_cast<double>(runs);
    const double var =
        (sum2[o] - sum[o] * sum[o] / static_cast<double>(runs)) / static_cast<double>(std::max(1L, runs - 1));
    res.stddev[o] = std::sqrt(std::max(0.0, var));
  }
  return res;
}

}  // namespace safescad::synth
