#include "safescad/synth/design_space.hpp"

#include <stdexcept>

namespace safescad::synth {

DesignSpace::DesignSpace(Spec spec) : spec_(std::move(spec)), C_(spec_.dims.combinations()) {
  validate_spec(spec_);
  const int n = spec_.dims.levels;
  driver_.resize(static_cast<size_t>(n * n * C_));
  for (int f = 0; f < n; ++f)
    for (int t = 0; t < n; ++t)
      for (int k = 0; k < C_; ++k)
        driver_[static_cast<size_t>((f * n + t) * C_ + k)] = f == t ? 0 : spec_.driver_rate(f, t, k);
  if (const auto& p = spec_.perception) {
    perceived_ = true;
    hold_ = p->hold_on_change;
    step_ = p->step_on_change;
    R_ = n;
    const int q = spec_.dims.speeds;
    confusion_.resize(static_cast<size_t>(q * n * n));
    redraw_.resize(static_cast<size_t>(q * n));
    step_fraction_.resize(static_cast<size_t>(q));
    for (int v = 0; v < q; ++v) step_fraction_[static_cast<size_t>(v)] = p->step_fraction_at(v);
    for (int v = 0; v < q; ++v)
      for (int l = 0; l < n; ++l) {
        redraw_[static_cast<size_t>(v * n + l)] = p->redraw_rate(n, v, l);
        for (int r = 0; r < n; ++r) confusion_[static_cast<size_t>((v * n + l) * n + r)] = p->probability(n, v, l, r);
      }
  }
  level_block_ = 2 * C_ * R_;
  base_count_ = n * R_ * C_ * 2;
  if (const auto& m = spec_.mrm) {
    mrm_ = true;
    K_ = m->phases;
    nu_ = K_ / m->window.value;
    mrm_base_ = base_count_ * K_;
    if (static_cast<double>(mrm_base_) + n * R_ > 5e7)
      throw std::invalid_argument("mrm.phases = " + std::to_string(K_) + ": the design space would have " +
                                  std::to_string(static_cast<double>(base_count_) * K_) + " states (at most 5e7)");
  }
}

std::string DesignSpace::state_name(int id) const {
  if (is_mrm(id))
    return "(" + spec_.level_names[static_cast<size_t>(level_of(id))] + "," +
           (perceived_ ? "reported " + spec_.level_names[static_cast<size_t>(reported_of(id))] + "," : std::string()) +
           "MRM)";
  return "(" + spec_.level_names[static_cast<size_t>(level_of(id))] + "," +
         (perceived_ ? "reported " + spec_.level_names[static_cast<size_t>(reported_of(id))] + "," : std::string()) +
         spec_.combination_name(combination_of(id)) + "," + (active(id) ? "active" : "idle") + ")";
}

void DesignSpace::check(const Options& o) const {
  if (static_cast<int>(o.size()) != option_count())
    throw std::invalid_argument("controller has " + std::to_string(o.size()) +
                                " options, the spec needs (n-1)*2^m*q = " + std::to_string(option_count()));
  for (size_t i = 0; i < o.size(); ++i)
    if (o[i] >= C_)
      throw std::invalid_argument("controller option " + std::to_string(i + 1) + " = " + std::to_string(o[i]) +
                                  " is not a combination index 0.." + std::to_string(C_ - 1));
}

// on_change = "step": a redraw (rate kappa) draws x from row (v, l). A draw one level away
// moves the report there; a draw two or more levels away moves it one level towards x with
// probability f (the step fraction at v) and straight to x with 1 - f. go(x, rate) in
// ascending order of the new report. f = 1 takes the sums as the one-level rule always did
// (the same rates bit for bit); f = 0 gives the rates of "hold" in its order.
template <class G>
void DesignSpace::step_redraws(int v, int l, int r, double kappa, G&& go) const {
  const int n = spec_.dims.levels;
  const double* row = &confusion_[static_cast<size_t>((v * n + l) * n)];
  const double fr = step_fraction_[static_cast<size_t>(v)];
  if (fr == 1) {
    double down = 0, up = 0;
    for (int x = 0; x < n; ++x) {
      const double p = row[x];
      if (p > 0 && x < r) down += p;
      if (p > 0 && x > r) up += p;
    }
    if (down > 0) go(r - 1, kappa * down);
    if (up > 0) go(r + 1, kappa * up);
    return;
  }
  double down = r > 0 ? kappa * row[r - 1] : 0, up = r + 1 < n ? kappa * row[r + 1] : 0;
  for (int x = 0; x < r - 1; ++x) down += kappa * row[x] * fr;
  for (int x = r + 2; x < n; ++x) up += kappa * row[x] * fr;
  for (int x = 0; x < r - 1; ++x)
    if (const double jump = kappa * row[x] * (1 - fr); jump > 0) go(x, jump);
  if (down > 0) go(r - 1, down);
  if (up > 0) go(r + 1, up);
  for (int x = r + 2; x < n; ++x)
    if (const double jump = kappa * row[x] * (1 - fr); jump > 0) go(x, jump);
}

// The perception-aware rules (docs/synthesis.md, "Perception"): the same rules with the
// controller acting on the reported level r (plan/src/controller.cpp: it decides on every
// change of the reported level, on the timer while the level it acted on is not attentive,
// and resets on an attentive report). The order of the transitions is that of the perfect
// case, so that an identity model builds the very same chain (same states, order and rates).
template <class F>
[[gnu::noinline]] void DesignSpace::perceived_transitions(int id, const Options& o, F&& f) const {
  const int n = spec_.dims.levels;
  const int l = level_of(id), k = combination_of(id);
  const double mu = spec_.planning_rate.value;
  const int r = reported_of(id), v = k % spec_.dims.speeds;
  if (!active(id)) {
    // 1. driver change l -> t; the analyser's report is redrawn from row t: a changed
    //    report wakes the controller, an unchanged one does not.
    for (int t = 0; t < n; ++t) {
      const double rate = driver_[static_cast<size_t>((l * n + t) * C_ + k)];
      if (t == l || !(rate > 0)) continue;
      if (hold_) {  // the report lags: unchanged, no wake-up; the redraw below catches up
        f(state_id(t, r, k, false), rate);
        continue;
      }
      for (int x = 0; x < n; ++x) {
        const double p = confusion_[static_cast<size_t>((v * n + t) * n + x)];
        if (p > 0) f(state_id(t, x, k, x != r), rate * p);
      }
    }
    // 2. the report is redrawn while the true level stays (misreport dwell).
    const double kappa = redraw_[static_cast<size_t>(v * n + l)];
    if (kappa > 0 && step_) {  // on_change = "step": one level towards the drawn x (or, at f < 1, to x)
      step_redraws(v, l, r, kappa, [&](int x, double rate) { f(state_id(l, x, k, true), rate); });
    } else if (kappa > 0)
      for (int x = 0; x < n; ++x) {
        const double p = confusion_[static_cast<size_t>((v * n + l) * n + x)];
        if (x != r && p > 0) f(state_id(l, x, k, true), kappa * p);
      }
    // 3. timer while the reported level is not attentive.
    if (r != 0) f(state_id(l, r, k, true), spec_.timer_rate.value);
  } else if (r == 0) {
    f(state_id(l, 0, 0, false), mu);  // attentive (as reported) reset
  } else {
    f(state_id(l, r, o[static_cast<size_t>((r - 1) * C_ + k)], false), mu);  // option of the reported level
  }
}

// The take-over window and the minimum-risk manoeuvre (docs/synthesis.md, "Minimum-risk
// manoeuvres"), as execute/src/executor.cpp runs them: the timer starts when the level
// execute sees (the reported one, as the analyser publishes it; the true one without a
// perception model) becomes the last level n-1 and is reset by any other level; it runs
// whatever the planner does (idle or deciding). Its end starts the MRM: all alerts, speed
// level q-1 with set-point 0; plans are ignored; the MRM ends when the level seen is
// attentive, with alerts off at nominal speed, which is the planner's attentive reset
// (state (l, A, 00/0, active)). The rules of the other states are those of
// for_each_transition / perceived_transitions, with the timer phase carried along.
template <class F>
[[gnu::noinline]] void DesignSpace::mrm_transitions(int id, const Options& o, F&& f) const {
  const int n = spec_.dims.levels, L = n - 1, q = spec_.dims.speeds;
  const double mu = spec_.planning_rate.value;
  const int l = level_of(id), r = reported_of(id);
  if (id >= mrm_base_) {
    const int kM = C_ - 1, vM = q - 1;          // the MRM's conditions: all alerts, lowest speed
    auto go = [&](int t, int x, double rate) {  // the report x attentive ends the MRM
      if (x == 0)
        f(state_id(t, 0, 0, true), rate);
      else
        f(mrm_state_id(t, x), rate);
    };
    for (int t = 0; t < n; ++t) {
      const double rate = driver_[static_cast<size_t>((l * n + t) * C_ + kM)];
      if (t == l || !(rate > 0)) continue;
      if (!perceived_)
        go(t, t, rate);
      else if (hold_)
        go(t, r, rate);
      else
        for (int x = 0; x < n; ++x) {
          const double p = confusion_[static_cast<size_t>((vM * n + t) * n + x)];
          if (p > 0) go(t, x, rate * p);
        }
    }
    if (!perceived_) return;
    const double kappa = redraw_[static_cast<size_t>(vM * n + l)];
    if (!(kappa > 0)) return;
    if (step_) {
      step_redraws(vM, l, r, kappa, [&](int x, double rate) { go(l, x, rate); });
    } else {
      for (int x = 0; x < n; ++x) {
        const double p = confusion_[static_cast<size_t>((vM * n + l) * n + x)];
        if (x != r && p > 0) go(l, x, kappa * p);
      }
    }
    return;
  }
  const int j = id / base_count_, b = id % base_count_;
  const int k = combination_of(id), v = k % q;
  const int seen = perceived_ ? r : l;  // the level execute acts on
  const bool timer = seen == L;
  auto at = [&](int base, int phase) { return base + phase * base_count_; };
  if (!active(id)) {
    for (int t = 0; t < n; ++t) {
      const double rate = driver_[static_cast<size_t>((l * n + t) * C_ + k)];
      if (t == l || !(rate > 0)) continue;
      if (!perceived_) {
        f(state_id(t, t, k, true), rate);  // entering or leaving the last level: phase 0
      } else if (hold_) {
        f(at(state_id(t, r, k, false), j), rate);  // the report (and the timer) unchanged
      } else {
        for (int x = 0; x < n; ++x) {
          const double p = confusion_[static_cast<size_t>((v * n + t) * n + x)];
          if (p > 0) f(at(state_id(t, x, k, x != r), x == r ? j : 0), rate * p);
        }
      }
    }
    if (perceived_) {  // redraws change the report: into or out of the last level, phase 0
      const double kappa = redraw_[static_cast<size_t>(v * n + l)];
      if (kappa > 0 && step_) {
        step_redraws(v, l, r, kappa, [&](int x, double rate) { f(state_id(l, x, k, true), rate); });
      } else if (kappa > 0) {
        for (int x = 0; x < n; ++x) {
          const double p = confusion_[static_cast<size_t>((v * n + l) * n + x)];
          if (x != r && p > 0) f(state_id(l, x, k, true), kappa * p);
        }
      }
    }
    if (seen != 0) f(at(state_id(l, r, k, true), j), spec_.timer_rate.value);
  } else if (seen == 0) {
    f(state_id(l, 0, 0, false), mu);  // attentive reset (the timer is not running: phase 0)
  } else {
    f(at(state_id(l, r, o[static_cast<size_t>((seen - 1) * C_ + k)], false), j), mu);
  }
  if (timer) f(j + 1 < K_ ? at(b, j + 1) : mrm_state_id(l, r), nu_);
}

// The transition rules of default-instance.md, in one place.
template <class F>
void DesignSpace::for_each_transition(int id, const Options& o, F&& f) const {
  const int n = spec_.dims.levels;
  if (mrm_) {
    mrm_transitions(id, o, f);  // out of line, as the perception rules
    return;
  }
  const int l = level_of(id), k = combination_of(id);
  const double mu = spec_.planning_rate.value;
  if (perceived_) {
    perceived_transitions(id, o, f);  // out of line: keeps the perfect-perception path as it was
    return;
  }
  if (!active(id)) {
    // 1. driver change, controller wakes up; timer while not attentive.
    for (int t = 0; t < n; ++t) {
      const double r = driver_[static_cast<size_t>((l * n + t) * C_ + k)];
      if (t != l && r > 0) f(perfect_id(t, k, true), r);
    }
    if (l != 0) f(perfect_id(l, k, true), spec_.timer_rate.value);
  } else if (l == 0) {
    f(perfect_id(0, 0, false), mu);  // attentive reset
  } else {
    f(perfect_id(l, o[static_cast<size_t>((l - 1) * C_ + k)], false), mu);  // controller option
  }
}

ReachableChain DesignSpace::build(const Options& o) const {
  ReachableChain ch;
  build_into(o, ch);
  return ch;
}

void DesignSpace::build_into(const Options& o, ReachableChain& ch) const {
  const int N = state_count();
  thread_local std::vector<int> local, order;
  local.assign(static_cast<size_t>(N), -1);
  order.clear();
  ch.global.clear();
  ch.idle_count = 0;
  ch.row_begin.clear();
  ch.col.clear();
  ch.rate.clear();
  const int s0 = state_id(0, 0, false);
  local[static_cast<size_t>(s0)] = 0;
  order.push_back(s0);
  for (size_t h = 0; h < order.size(); ++h)
    for_each_transition(order[h], o, [&](int to, double) {
      if (local[static_cast<size_t>(to)] < 0) {
        local[static_cast<size_t>(to)] = 0;
        order.push_back(to);
      }
    });
  // Idle states first (BFS order, so the initial state is 0), then active ones.
  for (int pass = 0; pass < 2; ++pass)
    for (int g : order)
      if (eliminable(g) == (pass == 1)) {
        local[static_cast<size_t>(g)] = static_cast<int>(ch.global.size());
        ch.global.push_back(g);
        if (pass == 0) ++ch.idle_count;
      }
  const int ns = ch.states();
  ch.row_begin.reserve(static_cast<size_t>(ns + 1));
  ch.exit.assign(static_cast<size_t>(ns), 0);
  ch.successor.assign(static_cast<size_t>(ns), -1);
  for (auto& r : ch.reward) r.resize(static_cast<size_t>(ns));
  if (mrm_)
    ch.mrm_rate.assign(static_cast<size_t>(ns), 0.0);
  else
    ch.mrm_rate.clear();
  for (int i = 0; i < ns; ++i) {
    const int g = ch.global[static_cast<size_t>(i)];
    ch.row_begin.push_back(static_cast<int>(ch.col.size()));
    for_each_transition(g, o, [&](int to, double r) {
      ch.col.push_back(local[static_cast<size_t>(to)]);
      ch.rate.push_back(r);
      ch.exit[static_cast<size_t>(i)] += r;
      if (mrm_ && to >= mrm_base_ && g < mrm_base_) ch.mrm_rate[static_cast<size_t>(i)] += r;
    });
    // Every eliminable (active) state has exactly one exit, to a first-block state (the
    // evaluator relies on it).
    if (eliminable(g)) ch.successor[static_cast<size_t>(i)] = ch.col.back();
    for (int ob = 0; ob < 3; ++ob)
      ch.reward[static_cast<size_t>(ob)][static_cast<size_t>(i)] =
          spec_.reward(static_cast<Objective>(ob), level_of(g), combination_of(g));
    if (mrm_) {
      if (g >= mrm_base_)
        ch.reward[static_cast<size_t>(Objective::progress)][static_cast<size_t>(i)] = 0;  // set-point 0
      // The per-MRM risk as a rate: E[sum of impulses] = integral of impulse x start rate.
      ch.reward[static_cast<size_t>(Objective::risk)][static_cast<size_t>(i)] +=
          spec_.risk_mrm.value * ch.mrm_rate[static_cast<size_t>(i)];
    }
  }
  ch.row_begin.push_back(static_cast<int>(ch.col.size()));
}

std::vector<double> DesignSpace::full_generator(const Options& o) const {
  const int N = state_count();
  std::vector<double> q(static_cast<size_t>(N) * N, 0.0);
  for (int i = 0; i < N; ++i)
    for_each_transition(i, o, [&](int to, double r) {
      q[static_cast<size_t>(i) * N + to] += r;
      q[static_cast<size_t>(i) * N + i] -= r;
    });
  return q;
}

std::vector<bool> DesignSpace::reachable_options(const Options& o) const {
  std::vector<bool> used(static_cast<size_t>(option_count()), false);
  const int N = state_count();
  thread_local std::vector<char> seen;
  thread_local std::vector<int> stack;
  seen.assign(static_cast<size_t>(N), 0);
  stack.assign(1, state_id(0, 0, false));
  seen[static_cast<size_t>(stack[0])] = 1;
  while (!stack.empty()) {
    const int g = stack.back();
    stack.pop_back();
    if (active(g) && reported_of(g) != 0)
      used[static_cast<size_t>((reported_of(g) - 1) * C_ + combination_of(g))] = true;
    for_each_transition(g, o, [&](int to, double) {
      if (!seen[static_cast<size_t>(to)]) {
        seen[static_cast<size_t>(to)] = 1;
        stack.push_back(to);
      }
    });
  }
  return used;
}

void DesignSpace::successors(int id, const Options& o, std::vector<int>& out) const {
  out.clear();
  for_each_transition(id, o, [&](int to, double) { out.push_back(to); });
}

std::string DesignSpace::equivalence_key(const Options& o) const {
  thread_local std::vector<bool> used;
  used = reachable_options(o);
  std::string key(o.size() * 2, '\0');
  for (size_t i = 0; i < o.size(); ++i) {
    const uint16_t v = used[i] ? o[i] : 0xffff;
    key[2 * i] = static_cast<char>(v & 0xff);
    key[2 * i + 1] = static_cast<char>(v >> 8);
  }
  return key;
}

std::array<uint64_t, 2> DesignSpace::equivalence_fingerprint(const Options& o) const {
  thread_local std::vector<bool> used;
  used = reachable_options(o);
  uint64_t a = 0x243f6a8885a308d3ull, b = 0x13198a2e03707344ull;
  auto mix = [](uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  };
  for (size_t i = 0; i < o.size(); ++i) {
    const uint64_t v = (static_cast<uint64_t>(i) << 17) | (used[i] ? o[i] : 0x1ffffu);
    a = mix(a ^ (v + 0x9e3779b97f4a7c15ull));
    b = mix(b + (v * 0xd6e8feb86659fd93ull) + (b << 6));
  }
  return {a, b};
}

Options parse_options(const std::string& text, const DesignSpace& ds) {
  Options o;
  size_t pos = 0;
  int index = 1;
  while (pos <= text.size()) {
    const size_t comma = text.find(',', pos);
    const std::string part = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    size_t used = 0;
    long v = -1;
    try {
      v = std::stol(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != part.size() || v < 0 || v >= ds.combinations())
      throw std::invalid_argument("--controller: option " + std::to_string(index) + " is \"" + part +
                                  "\", expected a combination index 0.." + std::to_string(ds.combinations() - 1));
    o.push_back(static_cast<uint16_t>(v));
    ++index;
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  ds.check(o);
  return o;
}

std::string format_options(const Options& o) {
  std::string s;
  for (size_t i = 0; i < o.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(o[i]);
  }
  return s;
}

}  // namespace safescad::synth
