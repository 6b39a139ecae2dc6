// The design space: from a spec, the CTMC of any candidate controller (option vector),
// restricted to the part reachable from the initial state (A, 00, 0, idle). States,
// transitions and parameter order follow shared/reference/default-instance.md:
//   state (l, k, c) with k = index(a, v), c in {idle, active};
//   global id = (l * C + k) * 2 + c, C = 2^m q;
//   options[(l - 1) * C + k] is the next combination chosen in (l, k, active), l != A.
// With a perception model in the spec the state also carries the reported level r
// (docs/synthesis.md, "Perception"): state (l, r, k, c), global id ((l n + r) C + k) 2 + c;
// the driver moves by the true level l, the controller acts on r (option (r - 1) C + k),
// the timer runs while r is not attentive, and every change of r wakes the controller.
// With an MRM model (spec.mrm, docs/synthesis.md "Minimum-risk manoeuvres") the state also
// carries the take-over timer's Erlang phase j (0..k-1; it runs while the level execute sees,
// the reported one with a perception model, is the last level n-1): global id = base + N0 j
// with base the id above and N0 its count; and the MRM states (l, r), id N0 k + l R + r.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "safescad/synth/spec.hpp"

namespace safescad::synth {

using Options = std::vector<uint16_t>;

/// The reachable CTMC of one controller. Local state 0 is the initial state; idle states
/// come first (0 .. idle_count-1), active states after. Off-diagonal transitions in CSR form.
/// "Active" here means eliminable: an active state with a single exit. With an MRM model the
/// active states whose take-over timer runs (two exits: decision and timer phase) and the
/// MRM states are in the first block with the idle ones.
struct ReachableChain {
  std::vector<int> global;  ///< global state id per local state
  int idle_count = 0;
  std::vector<int> row_begin;                 ///< size states()+1
  std::vector<int> col;                       ///< target local state
  std::vector<double> rate;                   ///< transition rate (> 0)
  std::vector<double> exit;                   ///< total exit rate per local state
  std::vector<int> successor;                 ///< active states: their single target; idle: -1
  std::array<std::vector<double>, 3> reward;  ///< state reward rate per objective
  /// With an MRM model: the rate at which an MRM starts from each state (its expected
  /// count over [0, T] is the integral of this "reward"); the risk reward includes
  /// risk_mrm times it (the per-MRM impulse as a rate). Empty without an MRM model.
  std::vector<double> mrm_rate;
  int states() const noexcept { return static_cast<int>(global.size()); }
};

class DesignSpace {
 public:
  explicit DesignSpace(Spec spec);
  const Spec& spec() const noexcept { return spec_; }
  const Dimensions& dims() const noexcept { return spec_.dims; }
  int combinations() const noexcept { return C_; }
  int option_count() const noexcept { return (spec_.dims.levels - 1) * C_; }
  int state_count() const noexcept { return mrm_ ? mrm_base_ + spec_.dims.levels * R_ : base_count_; }
  /// Perfect perception: (level, combination, active). With a perception model this is the
  /// state whose reported level equals the true one.
  int state_id(int level, int combination, bool active) const noexcept {
    return state_id(level, level, combination, active);
  }
  int state_id(int level, int reported, int combination, bool active) const noexcept {
    return ((level * R_ + (perceived_ ? reported : 0)) * C_ + combination) * 2 + (active ? 1 : 0);
  }
  int level_of(int id) const noexcept { return base_of(id) / level_block_; }
  /// The level the controller acts on: the reported one (the true one without a model).
  int reported_of(int id) const noexcept { return perceived_ ? (base_of(id) / 2 / C_) % R_ : level_of(id); }
  /// The alert/speed combination; in an MRM state the MRM's conditions (all alerts, speed q-1).
  int combination_of(int id) const noexcept { return (base_of(id) / 2) % C_; }
  bool active(int id) const noexcept { return base_of(id) & 1; }
  /// Whether the spec's MRM model is part of the chain.
  bool has_mrm() const noexcept { return mrm_; }
  int mrm_phases() const noexcept { return K_; }
  bool is_mrm(int id) const noexcept { return mrm_ && id >= mrm_base_; }
  /// The take-over timer's phase (0 without an MRM model and in MRM states).
  int phase_of(int id) const noexcept { return mrm_ && id < mrm_base_ ? id / base_count_ : 0; }
  /// With an MRM model: the state (l, r, k, c) in timer phase j, and the MRM state (l, r).
  int state_id(int level, int reported, int combination, bool active, int phase) const noexcept {
    return state_id(level, reported, combination, active) + phase * base_count_;
  }
  int mrm_state_id(int level, int reported) const noexcept {
    return mrm_base_ + level * R_ + (perceived_ ? reported : 0);
  }
  /// Whether the spec's perception model is part of the chain.
  bool perceived() const noexcept { return perceived_; }
  std::string state_name(int id) const;

  /// Throws std::invalid_argument naming the entry when options are malformed.
  void check(const Options& o) const;
  /// The reachable chain (BFS from the initial state).
  ReachableChain build(const Options& o) const;
  /// The same into `ch`, reusing its storage (the evaluator's hot path).
  void build_into(const Options& o, ReachableChain& ch) const;
  /// The full generator over all states (every state, whatever is reachable), dense,
  /// row-major state_count() x state_count(): for tests of the construction itself.
  std::vector<double> full_generator(const Options& o) const;
  /// A key equal for two option vectors iff they agree on every option the chain can
  /// reach (options never reached do not change any value): the memoisation key.
  std::string equivalence_key(const Options& o) const;
  /// A 128-bit fingerprint of equivalence_key() (no allocation): the search's memo key. Two
  /// different keys collide with probability about 2^-128.
  std::array<uint64_t, 2> equivalence_fingerprint(const Options& o) const;
  /// Which options are reachable (one flag per option).
  std::vector<bool> reachable_options(const Options& o) const;
  /// The option a state decides with (-1: none; an active state whose acting level is not
  /// attentive decides with option (reported - 1) C + combination).
  int option_of(int id) const noexcept {
    return !is_mrm(id) && active(id) && reported_of(id) != 0 ? (reported_of(id) - 1) * C_ + combination_of(id) : -1;
  }
  /// The targets of every transition out of state `id` under `o` (into `out`, cleared);
  /// only option_of(id) of `o` is read. For enumerations over partial controllers.
  void successors(int id, const Options& o, std::vector<int>& out) const;
  /// The initial state (A, 00, 0, idle).
  int initial_state() const noexcept { return state_id(0, 0, false); }

 private:
  template <class F>
  void for_each_transition(int id, const Options& o, F&& f) const;
  template <class F>
  void perceived_transitions(int id, const Options& o, F&& f) const;
  template <class F>
  void mrm_transitions(int id, const Options& o, F&& f) const;
  template <class G>
  void step_redraws(int v, int l, int r, double kappa, G&& go) const;
  int perfect_id(int level, int combination, bool active) const noexcept {
    return (level * C_ + combination) * 2 + (active ? 1 : 0);
  }
  /// The state without its timer phase; an MRM state maps to (l, r, C-1, idle).
  int base_of(int id) const noexcept {
    if (!mrm_) return id;
    if (id < mrm_base_) return id % base_count_;
    return ((id - mrm_base_) * C_ + C_ - 1) * 2;
  }
  /// In the second (eliminated) block of a reachable chain: single exit.
  bool eliminable(int id) const noexcept {
    if (!mrm_) return id & 1;
    if (id >= mrm_base_ || !(base_of(id) & 1)) return false;
    return (perceived_ ? reported_of(id) : level_of(id)) != spec_.dims.levels - 1;
  }
  Spec spec_;
  int C_;
  bool perceived_ = false;
  bool hold_ = false;                  // perception: a true change leaves the report (on_change = "hold")
  bool step_ = false;                  // perception: redraws move the report one level (on_change = "step")
  int R_ = 1;                          // reported levels tracked: n with a perception model, else 1
  int level_block_ = 1;                // 2 C R: states per true level (one division in level_of)
  std::vector<double> driver_;         // [(from * n + to) * C + k]
  std::vector<double> confusion_;      // normalised P(r | l, v): [(v * n + l) * n + r]
  std::vector<double> redraw_;         // [v * n + l]
  std::vector<double> step_fraction_;  // on_change = "step": per speed, P(one level) for a draw >= 2 levels away
  bool mrm_ = false;                   // the take-over window and its MRM are in the chain
  int K_ = 0;                          // Erlang phases of the window
  double nu_ = 0;                      // phase rate K / tau
  int base_count_ = 0;                 // N0 = n R C 2: states of one phase
  int mrm_base_ = 0;                   // N0 K: id of the first MRM state
};

/// "o1,o2,...": parses a controller option list; errors name the position and value.
Options parse_options(const std::string& text, const DesignSpace& ds);
std::string format_options(const Options& o);

}  // namespace safescad::synth
