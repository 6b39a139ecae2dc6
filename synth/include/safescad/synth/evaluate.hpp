// Exact evaluation of the three objectives R{x}[C<=T] from the initial state, for one
// controller's reachable CTMC. Two independent methods plus a simulator:
//  - deviation (the fast default): the chain is irreducible on its reachable set, so
//      integral_0^T e^{Qt} r dt = T g 1 + h - e^{QT} h,   g = pi r,  h = D r (deviation matrix),
//    solved on the idle states only (every active state has one exit, so it is eliminated
//    exactly). The remainder (e^{QT} h)(s0) is bounded through a certified lower bound on
//    the spectral gap of the additive reversibilisation (Cholesky certificate); when that is
//    too weak, through the Dobrushin ergodicity coefficient of an entrywise lower bound of
//    e^{Qt} (truncated series + squaring, single-precision kernels, rounding covered);
//    failing both, computed by uniformisation.
//  - uniformisation with Fox-Glynn-style truncation and rigorous tail bounds.
//  - Monte Carlo simulation (tests only: confidence intervals).
// Every result carries the bound it achieved; settings are passed per call.
#pragma once
#include <array>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "safescad/synth/design_space.hpp"

namespace safescad::synth {

/// A chain shape a method cannot handle (e.g. reachable part not irreducible).
class UnsupportedChain : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Method { deviation, uniformisation };
const char* method_name(Method m);

struct EvalSettings {
  Method method = Method::deviation;  ///< numerical method
  /// Target for the certified truncation bound, relative to each value (absolute when the
  /// value is 0). The result reports the bound actually achieved.
  double epsilon = 1e-10;
  /// deviation: when the gap certificate is too weak, compute the remainder by
  /// uniformisation (slow, rigorous) instead of refusing; also for reducible chains.
  bool fallback = true;
};

struct Evaluation {
  std::array<double, 3> value{};  ///< nuisance, progress (km), risk over [0, T]
  std::array<double, 3> bound{};  ///< certified bound on |value - exact| from truncation
  Method method = Method::deviation;
  bool fallback_used = false;  ///< deviation: remainder computed by uniformisation
  /// deviation: how the remainder was bounded: "gap" (Cholesky certificate), "dobrushin"
  /// (ergodicity coefficient of a certified lower bound of e^{Qt}) or "uniformisation".
  const char* remainder = "gap";
  int states = 0;            ///< reachable states
  double gap_certified = 0;  ///< deviation: certified decay rate of the remainder (1/s)
  double gap_needed = 0;     ///< deviation: decay rate the epsilon target asked for (1/s)
  /// deviation: |T (g from the Poisson solve - g from pi r)|, an a-posteriori indicator of
  /// floating-point error (not part of the certified bound).
  std::array<double, 3> rounding_indicator{};
  int uniformisation_steps = 0;
  /// deviation, remainder "dobrushin": squarings of the lower bound of e^{Q tau} it took.
  int dobrushin_squarings = 0;
  double max_relative_bound() const noexcept;
};

/// With an MRM model (spec.mrm): the expected number of MRMs started in [0, T] and the risk
/// without the risk_mrm impulses (what the loop's journey account accrues), from the same
/// chain by the same method, each with its certified bound.
struct MrmMeasures {
  double mrms = 0, mrms_bound = 0;
  double risk_state = 0, risk_state_bound = 0;
  const char* remainder = "gap";
};

/// Reusable workspace; one per thread (not thread-safe).
class Evaluator {
 public:
  explicit Evaluator(const DesignSpace& ds);
  ~Evaluator();
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;
  Evaluation evaluate(const Options& o, const EvalSettings& settings = {});
  Evaluation evaluate_chain(const ReachableChain& ch, const EvalSettings& settings = {});
  /// Throws std::invalid_argument when the design space has no MRM model.
  MrmMeasures mrm_measures(const Options& o, const EvalSettings& settings = {});

 private:
  struct Work;
  const DesignSpace& ds_;
  Work* w_;
};

/// Uniformisation on its own (the independent second method).
Evaluation evaluate_uniformisation(const ReachableChain& ch, double T, double epsilon);

/// Poisson(lambda) weights with rigorous tail bounds (Fox-Glynn style window).
struct PoissonWindow {
  int left = 0, right = 0;       ///< window [left, right]
  std::vector<double> p;         ///< p[k - left], normalised so the window plus tails sum to 1
  double left_tail = 0;          ///< bound on sum_{k<left} p_k
  double right_tail = 0;         ///< bound on sum_{k>right} p_k
  double right_tail_excess = 0;  ///< bound on sum_{k>right} P(N > k)
};
PoissonWindow poisson_window(double lambda, double epsilon);

/// (e^{Qt} v)(s0) by uniformisation, with the bound on its truncation error.
struct TransientValue {
  double value = 0, bound = 0;
  int steps = 0;
};
TransientValue transient_at_initial(const ReachableChain& ch, const std::vector<double>& v, double t, double epsilon);

struct MonteCarloResult {
  std::array<double, 3> mean{}, stddev{};  ///< per objective, over the runs
  std::array<double, 3> half_width(double z) const noexcept;
  long runs = 0;
};
MonteCarloResult simulate(const ReachableChain& ch, double T, long runs, uint64_t seed);

/// Certified upper bound on the Dobrushin ergodicity coefficient delta(e^{Qt}) =
/// max_{i,j} (1/2) sum_k |e^{Qt}_ik - e^{Qt}_jk| of the chain (the deviation method's second
/// remainder tier, without its early stop): from an entrywise lower bound of e^{Q tau},
/// tau = 2^j / Lambda <= t, with rounding accounted for. 1 when nothing better is certified.
/// `squarings`, when given, receives the number of squarings done.
double dobrushin_coefficient_bound(const ReachableChain& ch, double t, int* squarings = nullptr);

/// Strongly connected on its reachable set (every state reaches the initial state).
bool irreducible(const ReachableChain& ch);

}  // namespace safescad::synth
