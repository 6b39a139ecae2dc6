// The perception-aware design space (docs/synthesis.md, "Perception"): the identity model
// is the perfect-perception chain exactly; a real confusion matrix is evaluated exactly
// (deviation and uniformisation agree) and matches a Monte-Carlo simulation written from
// the model's description, not from the chain builder; bad matrices are rejected with
// errors naming the entry; the spec and JSON forms round-trip.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/synth/evaluate.hpp"
#include "safescad/synth/rng.hpp"
#include "safescad/synth/search.hpp"

using namespace safescad::synth;

namespace {
const Spec& default_spec() {
  static const Spec s = load_spec_file(default_spec_path());
  return s;
}
std::string default_text() {
  std::ifstream in(default_spec_path());
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
double rel(double x, double y) { return std::abs(x - y) / std::max(std::abs(y), 1e-300); }
Number num(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return Number{v, o.str()};
}

// A plausible imperfect analyser for the default instance (rows: true A, S, I; columns:
// reported A, S, I), worse at the nominal speed, with misreport dwell times of 10-50 s.
Perception imperfect(const Spec& s) {
  Perception p;
  p.analyser = "test";
  const double nominal[3][3] = {{0.96, 0.03, 0.01}, {0.07, 0.88, 0.05}, {0.02, 0.10, 0.88}};
  const double reduced[3][3] = {{0.98, 0.015, 0.005}, {0.05, 0.92, 0.03}, {0.01, 0.05, 0.94}};
  for (int v = 0; v < s.dims.speeds; ++v)
    for (int l = 0; l < 3; ++l)
      for (int r = 0; r < 3; ++r) p.confusion.push_back(num(v == 0 ? nominal[l][r] : reduced[l][r]));
  for (double k : {0.1, 0.05, 0.05, 0.02, 0.02, 0.02}) p.redraw.push_back(num(k));
  return p;
}

Spec with(Perception p, Spec s = default_spec()) {
  s.perception = std::move(p);
  return s;
}

std::vector<Options> controllers(int count, uint64_t seed) {
  std::vector<Options> cs = {Options{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1},  // the deployed default
                             Options(16, 0), Options(16, 7), Options{4, 4, 4, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 7, 7}};
  Rng rng(seed);
  for (int i = 0; i < count; ++i) {
    Options o(16);
    for (auto& x : o) x = static_cast<uint16_t>(rng.below(8));
    cs.push_back(o);
  }
  return cs;
}

// Monte Carlo of the perception-aware model straight from its description (docs/
// synthesis.md), without the chain builder: true level l, reported level r, combination k,
// controller active c. Idle: the driver changes l -> t at lambda[l->t](k), and the report
// is redrawn from row t (a changed report wakes the controller); the report is redrawn from
// row l at the redraw rate; the timer wakes the controller while r is not attentive.
// Active: after Exp(mu) the controller resets (r attentive) or applies option[r][k].
MonteCarloResult simulate_model(const Spec& s, const Options& o, double T, long runs, uint64_t seed) {
  const Perception& p = *s.perception;
  const int n = s.dims.levels, q = s.dims.speeds, C = s.dims.combinations();
  const double mu = s.planning_rate.value, theta = s.timer_rate.value;
  Rng rng(seed);
  auto draw = [&](int v, int l) {
    double u = rng.uniform();
    for (int x = 0; x < n - 1; ++x) {
      u -= p.probability(n, v, l, x);
      if (u < 0) return x;
    }
    return n - 1;
  };
  MonteCarloResult res;
  res.runs = runs;
  std::array<double, 3> sum{}, sum2{};
  for (long run = 0; run < runs; ++run) {
    std::array<double, 3> acc{};
    int l = 0, r = 0, k = 0;
    bool c = false;
    double t = 0;
    for (;;) {
      const int v = k % q;
      double rates[16];
      double total = 0;
      if (c) {
        total = mu;
      } else {
        for (int to = 0; to < n; ++to) total += rates[to] = to == l ? 0 : s.driver_rate(l, to, k);
        total += rates[n] = p.redraw_rate(n, v, l);
        total += rates[n + 1] = r != 0 ? theta : 0;
      }
      const double hold = rng.exponential(total);
      const double dt = std::min(hold, T - t);
      for (int ob = 0; ob < 3; ++ob) acc[static_cast<size_t>(ob)] += s.reward(static_cast<Objective>(ob), l, k) * dt;
      t += hold;
      if (t >= T) break;
      if (c) {
        k = r == 0 ? 0 : o[static_cast<size_t>((r - 1) * C + k)];
        c = false;
        continue;
      }
      double u = rng.uniform() * total;
      int event = n + 1;
      for (int e = 0; e <= n + 1; ++e) {
        u -= rates[e];
        if (u < 0 && rates[e] > 0) {
          event = e;
          break;
        }
      }
      if (event < n) {
        l = event;
        if (p.hold_on_change) continue;  // the report lags behind the change
        const int x = draw(v, l);
        if (x != r) r = x, c = true;
      } else if (event == n) {
        int x = draw(v, l);
        // one level towards the draw; a draw two or more levels away only with the step
        // fraction, else straight to it
        if (p.step_on_change && x != r && (std::abs(x - r) == 1 || rng.uniform() < p.step_fraction_at(v)))
          x = r + (x > r ? 1 : -1);
        if (x != r) r = x, c = true;
      } else {
        c = true;
      }
    }
    for (int ob = 0; ob < 3; ++ob) {
      sum[static_cast<size_t>(ob)] += acc[static_cast<size_t>(ob)];
      sum2[static_cast<size_t>(ob)] += acc[static_cast<size_t>(ob)] * acc[static_cast<size_t>(ob)];
    }
  }
  for (int ob = 0; ob < 3; ++ob) {
    const double m = sum[static_cast<size_t>(ob)] / static_cast<double>(runs);
    res.mean[static_cast<size_t>(ob)] = m;
    res.stddev[static_cast<size_t>(ob)] = std::sqrt(std::max(
        0.0, (sum2[static_cast<size_t>(ob)] - sum[static_cast<size_t>(ob)] * m) / static_cast<double>(runs - 1)));
  }
  return res;
}

std::string error_of(const std::string& text) {
  try {
    parse_spec(text, "p.toml");
  } catch (const SpecError& e) {
    return e.what();
  }
  return "";
}
std::string json_error_of(const std::string& text) {
  try {
    parse_perception_json(text, "p.json", default_spec());
  } catch (const SpecError& e) {
    return e.what();
  }
  return "";
}

const char* kPerceptionToml = R"(
[perception]
analyser = "rules"
description = "test matrix"

[perception.redraw_rate]
nominal = [0.1, 0.05, 0.05]
reduced = 0.02

[perception.confusion]
nominal = [[0.96, 0.03, 0.01], [0.07, 0.88, 0.05], [0.02, 0.10, 0.88]]
reduced = [[0.98, 0.015, 0.005], [0.05, 0.92, 0.03], [0.01, 0.05, 0.94]]
)";
std::string perception_spec(const std::string& from = "", const std::string& to = "") {
  std::string t = std::string(kPerceptionToml);
  if (!from.empty()) {
    const auto p = t.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    if (p != std::string::npos) t.replace(p, from.size(), to);
  }
  return default_text() + t;
}
}  // namespace

TEST(Perception, IdentityModelIsThePerfectPerceptionChainExactly) {
  const DesignSpace perfect(default_spec());
  // Any redraw rate: with the identity matrix a redraw never changes the report.
  for (double kappa : {0.0, 0.3}) {
    const DesignSpace id(with(identity_perception(default_spec(), kappa)));
    ASSERT_TRUE(id.perceived());
    EXPECT_TRUE(id.spec().perception->identity(3));
    EXPECT_EQ(id.state_count(), 3 * perfect.state_count());
    Evaluator ep(perfect), ei(id);
    for (const Options& o : controllers(30, 5)) {
      const ReachableChain a = perfect.build(o), b = id.build(o);
      ASSERT_EQ(a.states(), b.states()) << format_options(o);
      EXPECT_EQ(a.idle_count, b.idle_count);
      EXPECT_EQ(a.col, b.col);
      EXPECT_EQ(a.rate, b.rate);
      for (int i = 0; i < a.states(); ++i) {
        EXPECT_EQ(perfect.level_of(a.global[static_cast<size_t>(i)]), id.level_of(b.global[static_cast<size_t>(i)]));
        EXPECT_EQ(id.level_of(b.global[static_cast<size_t>(i)]), id.reported_of(b.global[static_cast<size_t>(i)]));
        EXPECT_EQ(perfect.combination_of(a.global[static_cast<size_t>(i)]),
                  id.combination_of(b.global[static_cast<size_t>(i)]));
      }
      EXPECT_EQ(perfect.reachable_options(o), id.reachable_options(o));
      const Evaluation x = ep.evaluate(o), y = ei.evaluate(o);
      for (int k = 0; k < 3; ++k) {
        if (x.value[k] == 0) {
          EXPECT_EQ(y.value[k], 0);
          continue;
        }
        EXPECT_LE(rel(y.value[k], x.value[k]), 1e-12) << format_options(o) << " objective " << k;
      }
    }
  }
  // The same on a larger instance, and for the second method.
  const Spec scaled = make_scaled_spec(3, 3, 2);
  const DesignSpace ps(scaled), is(with(identity_perception(scaled, 0.1), scaled));
  Options o(32);
  for (size_t i = 0; i < o.size(); ++i) o[i] = static_cast<uint16_t>((i * 5 + 3) % 16);
  const Evaluation x = evaluate_uniformisation(ps.build(o), 14400, 1e-20);
  const Evaluation y = evaluate_uniformisation(is.build(o), 14400, 1e-20);
  for (int k = 0; k < 3; ++k) EXPECT_LE(rel(y.value[k], x.value[k]), 1e-12);
}

TEST(Perception, ChainConstruction) {
  const DesignSpace d(with(imperfect(default_spec())));
  EXPECT_EQ(d.state_count(), 3 * 3 * 8 * 2);
  EXPECT_EQ(d.option_count(), 16);
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const auto q = d.full_generator(o);
  const int N = d.state_count();
  for (int i = 0; i < N; ++i) {
    double s = 0;
    for (int j = 0; j < N; ++j) s += q[static_cast<size_t>(i) * N + j];
    EXPECT_NEAR(s, 0, 1e-15) << d.state_name(i);
  }
  // From (A, reported A, 00/nominal, idle): A->S at 1/900 reported as S wakes the
  // controller, reported as A does not; a redraw to I at 0.1 * 0.01.
  const int s0 = d.state_id(0, 0, 0, false);
  EXPECT_EQ(s0, 0);
  EXPECT_NEAR(q[static_cast<size_t>(s0) * N + d.state_id(1, 1, 0, true)], 0.88 / 900, 1e-18);
  EXPECT_NEAR(q[static_cast<size_t>(s0) * N + d.state_id(1, 0, 0, false)], 0.07 / 900, 1e-18);
  EXPECT_NEAR(q[static_cast<size_t>(s0) * N + d.state_id(0, 2, 0, true)], 0.1 * 0.01, 1e-18);
  EXPECT_EQ(q[static_cast<size_t>(s0) * N + d.state_id(0, 0, 0, true)], 0);  // no timer: reported attentive
  // The controller acts on the reported level: true I reported S uses option S[k].
  const int x = d.state_id(2, 1, 4, true);
  EXPECT_EQ(q[static_cast<size_t>(x) * N + d.state_id(2, 1, o[4], false)], 2);
  // True S reported A: attentive reset.
  EXPECT_EQ(q[static_cast<size_t>(d.state_id(1, 0, 6, true)) * N + d.state_id(1, 0, 0, false)], 2);
  // Timer while the report is not attentive, also when the driver is attentive.
  EXPECT_NEAR(q[static_cast<size_t>(d.state_id(0, 1, 3, false)) * N + d.state_id(0, 1, 3, true)], 0.2, 1e-18);
  // Rewards follow the true level.
  const ReachableChain ch = d.build(o);
  for (int i = 0; i < ch.states(); ++i) {
    const int g = ch.global[static_cast<size_t>(i)];
    EXPECT_EQ(ch.reward[2][static_cast<size_t>(i)],
              d.spec().reward(Objective::risk, d.level_of(g), d.combination_of(g)));
  }
  EXPECT_GT(ch.states(), DesignSpace(default_spec()).build(o).states());
  EXPECT_TRUE(irreducible(ch));
}

TEST(Perception, DeviationAndUniformisationAgree) {
  const DesignSpace d(with(imperfect(default_spec())));
  const DesignSpace perfect(default_spec());
  Evaluator ev(d), ep(perfect);
  for (const Options& o : controllers(6, 17)) {
    const ReachableChain ch = d.build(o);
    const Evaluation e = ev.evaluate_chain(ch);
    const Evaluation u = evaluate_uniformisation(ch, 14400, 1e-20);
    EXPECT_EQ(e.method, Method::deviation);
    const Evaluation p = ep.evaluate(o);
    for (int k = 0; k < 3; ++k) {
      if (u.value[k] == 0) {
        EXPECT_EQ(e.value[k], 0);
        continue;
      }
      EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << format_options(o) << " objective " << k;
      EXPECT_LE(e.bound[k], 1e-10 * std::abs(e.value[k]));
      EXPECT_LE(u.bound[k], 1e-12 * std::abs(u.value[k]));
    }
    // Misreports matter: the values move away from perfect perception.
    EXPECT_GT(rel(e.value[2], p.value[2]), 1e-4) << format_options(o);
    EXPECT_LE(e.value[1], 240.0 + 1e-9);
  }
  // Misreports persisting until the next true level change (no redraw) as well.
  Perception sticky = imperfect(default_spec());
  for (auto& k : sticky.redraw) k = num(0);
  const DesignSpace ds(with(sticky));
  Evaluator es(ds);
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const Evaluation e = es.evaluate(o);
  const Evaluation u = evaluate_uniformisation(ds.build(o), 14400, 1e-20);
  for (int k = 0; k < 3; ++k) EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << k;
}

TEST(Perception, MonteCarloOfTheModelContainsTheExactValues) {
  const Spec s = with(imperfect(default_spec()));
  const DesignSpace d(s);
  Evaluator ev(d);
  for (const Options& o : {Options{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1},
                           Options{2, 1, 2, 7, 5, 1, 3, 7, 1, 1, 1, 7, 1, 3, 2, 6}}) {
    const Evaluation e = ev.evaluate(o);
    const MonteCarloResult mc = simulate_model(s, o, 14400, 20000, 20261215);
    const auto hw = mc.half_width(4.5);  // ~7e-6 chance per interval of a false alarm
    for (int k = 0; k < 3; ++k) {
      EXPECT_LE(std::abs(mc.mean[k] - e.value[k]), hw[k]) << format_options(o) << " objective " << k << ": MC "
                                                          << mc.mean[k] << " +- " << hw[k] << ", exact " << e.value[k];
      EXPECT_LT(hw[k], 0.1 * e.value[k]);
    }
  }
}

TEST(Perception, DetectionLagModel) {
  // on_change = "hold": the report follows a true change only at the redraw (lag) rate.
  Perception lag = imperfect(default_spec());
  lag.hold_on_change = true;
  for (auto& k : lag.redraw) k = num(0.4);  // mean detection lag 2.5 s
  const Spec s = with(lag);
  const DesignSpace d(s);
  const auto q = d.full_generator(Options(16, 0));
  const int N = d.state_count();
  // A->S from (A, reported A, 00/nominal, idle): the report stays A, the controller idle.
  EXPECT_NEAR(q[static_cast<size_t>(d.state_id(0, 0, 0, false)) * N + d.state_id(1, 0, 0, false)], 1.0 / 900, 1e-18);
  EXPECT_EQ(q[static_cast<size_t>(d.state_id(0, 0, 0, false)) * N + d.state_id(1, 1, 0, true)], 0);
  // ... and catches up at 0.4 P(S | S).
  EXPECT_NEAR(q[static_cast<size_t>(d.state_id(1, 0, 0, false)) * N + d.state_id(1, 1, 0, true)], 0.4 * 0.88, 1e-17);
  Evaluator ev(d);
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const Evaluation e = ev.evaluate(o);
  const Evaluation u = evaluate_uniformisation(d.build(o), 14400, 1e-20);
  const MonteCarloResult mc = simulate_model(s, o, 14400, 8000, 7);
  const auto hw = mc.half_width(4.5);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << k;
    EXPECT_LE(std::abs(mc.mean[k] - e.value[k]), hw[k])
        << k << ": MC " << mc.mean[k] << " +- " << hw[k] << ", exact " << e.value[k];
  }
  // Round trips and validation: "hold" needs every redraw rate > 0.
  const Spec t = parse_spec(spec_to_toml(s), "lag.toml");
  EXPECT_TRUE(t.perception->hold_on_change);
  EXPECT_TRUE(parse_perception_json(perception_to_json(lag, s), "lag.json", s).hold_on_change);
  std::string txt = perception_spec("analyser = \"rules\"", "analyser = \"rules\"\non_change = \"hold\"");
  txt.replace(txt.find("reduced = 0.02"), 14, "reduced = 0");
  const std::string e1 = error_of(txt);
  EXPECT_NE(e1.find("perception.redraw_rate.reduced[0]"), std::string::npos) << e1;
  EXPECT_NE(e1.find("must be > 0"), std::string::npos) << e1;
  const std::string e2 =
      error_of(perception_spec("analyser = \"rules\"", "analyser = \"rules\"\non_change = \"later\""));
  EXPECT_NE(e2.find("perception.on_change"), std::string::npos) << e2;
}

TEST(Perception, StepCatchUpModel) {
  // on_change = "step": a true change keeps the report; each redraw moves it ONE level
  // towards a level drawn from the true level's row (identity: towards the true level).
  Perception step;
  step.analyser = "test";
  for (int v = 0; v < 2; ++v)
    for (int l = 0; l < 3; ++l)
      for (int r = 0; r < 3; ++r) step.confusion.push_back(num(l == r ? 1 : 0));
  step.redraw.assign(6, num(0.5));
  step.hold_on_change = step.step_on_change = true;
  const Spec s = with(step);
  const DesignSpace d(s);
  Perception hold = step;
  hold.step_on_change = false;
  const DesignSpace dh(with(hold));
  EXPECT_EQ(d.state_count(), dh.state_count());  // same state space (l, r, k, c)
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const auto q = d.full_generator(o);
  const int N = d.state_count();
  for (int i = 0; i < N; ++i) {
    double sum = 0;
    for (int j = 0; j < N; ++j) sum += q[static_cast<size_t>(i) * N + j];
    EXPECT_NEAR(sum, 0, 1e-15) << d.state_name(i);
  }
  auto at = [&](int a, int b) { return q[static_cast<size_t>(a) * N + b]; };
  // A -> I true change (combination 0, idle): the report stays A, no wake-up ...
  const double aToI = s.driver_rate(0, 2, 0);
  ASSERT_GT(aToI, 0);
  EXPECT_EQ(at(d.state_id(0, 0, 0, false), d.state_id(2, 0, 0, false)), aToI);
  // ... then catches up A -> S (a report change, wakes the controller), never straight to I ...
  EXPECT_EQ(at(d.state_id(2, 0, 0, false), d.state_id(2, 1, 0, true)), 0.5);
  EXPECT_EQ(at(d.state_id(2, 0, 0, false), d.state_id(2, 2, 0, true)), 0);
  // ... and S -> I from there (with the controller idle again).
  EXPECT_EQ(at(d.state_id(2, 1, 0, false), d.state_id(2, 2, 0, true)), 0.5);
  EXPECT_EQ(at(d.state_id(2, 1, 0, false), d.state_id(2, 0, 0, true)), 0);
  // hold jumps straight to I.
  const auto qh = dh.full_generator(o);
  EXPECT_EQ(qh[static_cast<size_t>(d.state_id(2, 0, 0, false)) * N + d.state_id(2, 2, 0, true)], 0.5);
  // The reachable chain: exact evaluation and uniformisation agree.
  Evaluator ev(d);
  const Evaluation e = ev.evaluate(o);
  const Evaluation u = evaluate_uniformisation(d.build(o), 14400, 1e-20);
  for (int k = 0; k < 3; ++k) EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << k;
  // Non-identity: the catch-up target x is drawn from row l; the report moves one level
  // towards it, so r -> r-1 at kappa P(x < r | l) and r -> r+1 at kappa P(x > r | l).
  Perception noisy = imperfect(default_spec());
  noisy.hold_on_change = noisy.step_on_change = true;
  const Spec sn = with(noisy);
  const DesignSpace dn(sn);
  const auto qn = dn.full_generator(o);
  const int NN = dn.state_count();
  // true I at nominal (v = 0, kappa 0.05), reported A: up at 0.05 (P(S|I) + P(I|I)).
  EXPECT_NEAR(qn[static_cast<size_t>(dn.state_id(2, 0, 0, false)) * NN + dn.state_id(2, 1, 0, true)],
              0.05 * (0.10 + 0.88), 1e-17);
  EXPECT_EQ(qn[static_cast<size_t>(dn.state_id(2, 0, 0, false)) * NN + dn.state_id(2, 2, 0, true)], 0);
  // true S, reported I: down at 0.05 (P(A|S) + P(S|S)).
  EXPECT_NEAR(qn[static_cast<size_t>(dn.state_id(1, 2, 0, false)) * NN + dn.state_id(1, 1, 0, true)],
              0.05 * (0.07 + 0.88), 1e-17);
  Evaluator evn(dn);
  const Evaluation en = evn.evaluate(o);
  const Evaluation un = evaluate_uniformisation(dn.build(o), 14400, 1e-20);
  const MonteCarloResult mc = simulate_model(sn, o, 14400, 8000, 11);
  const auto hw = mc.half_width(4.5);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(rel(en.value[k], un.value[k]), 1e-11) << k;
    EXPECT_LE(std::abs(mc.mean[k] - en.value[k]), hw[k])
        << k << ": MC " << mc.mean[k] << " +- " << hw[k] << ", exact " << en.value[k];
  }
  // Round trips (TOML and JSON) and validation.
  const Spec t = parse_spec(spec_to_toml(s), "step.toml");
  EXPECT_TRUE(t.perception->hold_on_change);
  EXPECT_TRUE(t.perception->step_on_change);
  const Perception j = parse_perception_json(perception_to_json(step, s), "step.json", s);
  EXPECT_TRUE(j.hold_on_change && j.step_on_change);
  EXPECT_NE(perception_to_json(step, s).find("\"on_change\": \"step\""), std::string::npos);
  std::string txt = perception_spec("analyser = \"rules\"", "analyser = \"rules\"\non_change = \"step\"");
  EXPECT_TRUE(parse_spec(txt, "s.toml").perception->step_on_change);
  txt.replace(txt.find("reduced = 0.02"), 14, "reduced = 0");
  const std::string e1 = error_of(txt);
  EXPECT_NE(e1.find("perception.redraw_rate.reduced[0]"), std::string::npos) << e1;
  EXPECT_NE(e1.find("on_change = \"step\""), std::string::npos) << e1;
}

namespace {
// The chain arrays a search evaluates, compared exactly (bit for bit).
void expect_same_chain(const DesignSpace& a, const DesignSpace& b, const Options& o) {
  const ReachableChain x = a.build(o), y = b.build(o);
  EXPECT_EQ(x.global, y.global);
  EXPECT_EQ(x.idle_count, y.idle_count);
  EXPECT_EQ(x.row_begin, y.row_begin);
  EXPECT_EQ(x.col, y.col);
  EXPECT_EQ(x.rate, y.rate);
  EXPECT_EQ(x.exit, y.exit);
  EXPECT_EQ(x.successor, y.successor);
  for (int ob = 0; ob < 3; ++ob) EXPECT_EQ(x.reward[static_cast<size_t>(ob)], y.reward[static_cast<size_t>(ob)]);
  EXPECT_EQ(x.mrm_rate, y.mrm_rate);
}
Perception step_model(double kappa, std::vector<Number> fraction) {
  Perception p = imperfect(default_spec());
  for (auto& k : p.redraw) k = num(kappa);
  p.hold_on_change = p.step_on_change = true;
  p.step_fraction = std::move(fraction);
  return p;
}
}  // namespace

TEST(Perception, StepFractionOneIsTheStepChainAndZeroIsTheHoldChain) {
  // step_fraction 1 (every multi-level catch-up one level at a time) is the step model as it
  // was; 0 (every one straight to the drawn level) is "hold": the same CSR arrays, bit for bit,
  // with and without the take-over window's MRM.
  for (const bool mrm : {false, true}) {
    SCOPED_TRACE(mrm ? "with MRM" : "without MRM");
    Spec base = default_spec();
    if (mrm) base.mrm = Mrm{num(15), 3};
    const DesignSpace step(with(step_model(0.4, {}), base));
    const DesignSpace one(with(step_model(0.4, {num(1), num(1)}), base));
    const DesignSpace zero(with(step_model(0.4, {num(0), num(0)}), base));
    Perception h = step_model(0.4, {});
    h.step_on_change = false;
    const DesignSpace hold(with(h, base));
    for (const Options& o : controllers(12, 5)) {
      expect_same_chain(one, step, o);
      expect_same_chain(zero, hold, o);
    }
    // ... and the two differ (A -> I is a jump in one, two steps in the other).
    const Options o = controllers(0, 0)[0];
    EXPECT_NE(step.build(o).rate, hold.build(o).rate);
  }
}

TEST(Perception, StepFractionSplitsMultiLevelCatchUps) {
  // At 0.5 half of the catch-ups two levels away go one level, half straight to the draw.
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const Spec s = with(step_model(0.4, {num(0.5), Number{0.25, "1/4"}}));  // nominal 0.5, reduced 0.25
  const DesignSpace d(s);
  const auto q = d.full_generator(o);
  const int N = d.state_count();
  auto at = [&](int a, int b) { return q[static_cast<size_t>(a) * N + b]; };
  // true I at nominal (row 0.02 0.10 0.88), reported A: to S at 0.4 (0.10 + 0.5 * 0.88), to I at 0.4 * 0.5 * 0.88.
  EXPECT_NEAR(at(d.state_id(2, 0, 0, false), d.state_id(2, 1, 0, true)), 0.4 * (0.10 + 0.5 * 0.88), 1e-16);
  EXPECT_NEAR(at(d.state_id(2, 0, 0, false), d.state_id(2, 2, 0, true)), 0.4 * 0.5 * 0.88, 1e-16);
  // reduced speed (combination 1), true A (row 0.98 0.015 0.005), reported I: A at 0.4 * 0.75 * 0.98.
  EXPECT_NEAR(at(d.state_id(0, 2, 1, false), d.state_id(0, 0, 1, true)), 0.4 * 0.75 * 0.98, 1e-16);
  EXPECT_NEAR(at(d.state_id(0, 2, 1, false), d.state_id(0, 1, 1, true)), 0.4 * (0.015 + 0.25 * 0.98), 1e-16);
  // The draw decides, not the true level: true S (row 0.07 0.88 0.05), reported A, draw I.
  EXPECT_NEAR(at(d.state_id(1, 0, 0, false), d.state_id(1, 1, 0, true)), 0.4 * (0.88 + 0.5 * 0.05), 1e-16);
  EXPECT_NEAR(at(d.state_id(1, 0, 0, false), d.state_id(1, 2, 0, true)), 0.4 * 0.5 * 0.05, 1e-16);
  // Draws one level away are unchanged by the fraction: true A, reported S: to A, to I.
  EXPECT_NEAR(at(d.state_id(0, 1, 0, false), d.state_id(0, 0, 0, true)), 0.4 * 0.96, 1e-16);
  EXPECT_NEAR(at(d.state_id(0, 1, 0, false), d.state_id(0, 2, 0, true)), 0.4 * 0.01, 1e-16);
  for (int i = 0; i < N; ++i) {
    double sum = 0;
    for (int j = 0; j < N; ++j) sum += q[static_cast<size_t>(i) * N + j];
    EXPECT_NEAR(sum, 0, 1e-15) << d.state_name(i);
  }
  // The objectives at 0.5 lie strictly between those at 0 and 1 for this controller.
  const DesignSpace d0(with(step_model(0.4, {num(0), num(0)}))), d1(with(step_model(0.4, {num(1), num(1)})));
  const DesignSpace dh(with(step_model(0.4, {num(0.5), num(0.5)})));
  Evaluator e0(d0), e1(d1), eh(dh);
  const Evaluation half = eh.evaluate(o), zero = e0.evaluate(o), one = e1.evaluate(o);
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(kObjectiveNames[static_cast<size_t>(k)]);
    EXPECT_GT(std::abs(one.value[k] - zero.value[k]), 1e-6 * std::abs(one.value[k]));
    EXPECT_GT(half.value[k], std::min(zero.value[k], one.value[k]));
    EXPECT_LT(half.value[k], std::max(zero.value[k], one.value[k]));
  }
  // Exact evaluation, uniformisation and a Monte Carlo of the model's description agree.
  for (const DesignSpace* m : {&d, &dh}) {
    Evaluator e(*m);
    const Evaluation x = e.evaluate(o);
    const Evaluation u = evaluate_uniformisation(m->build(o), 14400, 1e-20);
    const MonteCarloResult mc = simulate_model(m->spec(), o, 14400, 8000, 13);
    const auto hw = mc.half_width(4.5);
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(rel(x.value[k], u.value[k]), 1e-11) << k;
      EXPECT_LE(std::abs(mc.mean[k] - x.value[k]), hw[k])
          << k << ": MC " << mc.mean[k] << " +- " << hw[k] << ", exact " << x.value[k];
    }
  }
}

TEST(Perception, StepFractionFormatRoundTripsAndErrorsNameTheKey) {
  const std::string step =
      perception_spec("analyser = \"rules\"", "analyser = \"rules\"\non_change = \"step\"\nstep_fraction = 0.83");
  const Spec a = parse_spec(step, "s.toml");
  ASSERT_EQ(a.perception->step_fraction.size(), 2u);
  EXPECT_EQ(a.perception->step_fraction_at(0), 0.83);
  EXPECT_EQ(a.perception->step_fraction_at(1), 0.83);
  // Per speed name, exact fractions kept as written; TOML and JSON round trips.
  const Spec b = parse_spec(perception_spec("analyser = \"rules\"",
                                            "analyser = \"rules\"\non_change = \"step\"\n"
                                            "step_fraction = {nominal = \"83/100\", reduced = 1}"),
                            "s.toml");
  EXPECT_EQ(b.perception->step_fraction_at(0), 0.83);
  EXPECT_EQ(b.perception->step_fraction[0].text, "83/100");
  EXPECT_EQ(b.perception->step_fraction_at(1), 1.0);
  for (const Spec* s : {&a, &b}) {
    const Spec t = parse_spec(spec_to_toml(*s), "t.toml");
    const Perception j = parse_perception_json(perception_to_json(*s->perception, *s), "t.json", *s);
    for (const Perception* p : {&*t.perception, &j}) {
      ASSERT_EQ(p->step_fraction.size(), 2u);
      EXPECT_TRUE(p->step_on_change);
      for (int v = 0; v < 2; ++v) {
        EXPECT_EQ(p->step_fraction_at(v), s->perception->step_fraction_at(v));
        EXPECT_EQ(p->step_fraction[static_cast<size_t>(v)].text,
                  s->perception->step_fraction[static_cast<size_t>(v)].text);
      }
    }
  }
  EXPECT_NE(perception_to_json(*a.perception, a).find("\"step_fraction\": 0.83"), std::string::npos);
  EXPECT_NE(perception_to_json(*b.perception, b).find("\"nominal\": \"83/100\""), std::string::npos);
  // Not given: empty, 1 at every speed, and not written.
  const Spec c =
      parse_spec(perception_spec("analyser = \"rules\"", "analyser = \"rules\"\non_change = \"step\""), "s.toml");
  EXPECT_TRUE(c.perception->step_fraction.empty());
  EXPECT_EQ(c.perception->step_fraction_at(1), 1.0);
  EXPECT_EQ(spec_to_toml(c).find("step_fraction"), std::string::npos);
  EXPECT_EQ(perception_to_json(*c.perception, c).find("step_fraction"), std::string::npos);
  // Errors name the key (and the value).
  auto toml_error = [&](const std::string& lines) {
    return error_of(perception_spec("analyser = \"rules\"", "analyser = \"rules\"\n" + lines));
  };
  for (const auto& [lines, want] : std::vector<std::pair<std::string, std::vector<std::string>>>{
           {"on_change = \"hold\"\nstep_fraction = 0.5",
            {"'perception.step_fraction'", "only valid with on_change = \"step\"", "\"hold\""}},
           {"step_fraction = 0.5",
            {"'perception.step_fraction'", "only valid with on_change = \"step\"", "\"redraw\""}},
           {"on_change = \"step\"\nstep_fraction = 1.5",
            {"'perception.step_fraction'", "1.5 is not a probability in [0, 1]"}},
           {"on_change = \"step\"\nstep_fraction = -0.1", {"'perception.step_fraction'", "-0.1 is negative"}},
           {"on_change = \"step\"\nstep_fraction = nan", {"'perception.step_fraction'", "not finite"}},
           {"on_change = \"step\"\nstep_fraction = \"6/5\"",
            {"'perception.step_fraction'", "6/5 is not a probability"}},
           {"on_change = \"step\"\nstep_fraction = {nominal = 0.5}", {"'perception.step_fraction.reduced'", "missing"}},
           {"on_change = \"step\"\nstep_fraction = {nominal = 0.5, reduced = 2}",
            {"'perception.step_fraction.reduced'", "2 is not a probability"}},
           {"on_change = \"step\"\nstep_fraction = {nominal = 0.5, reduced = 0.5, fast = 1}",
            {"'perception.step_fraction.fast'", "unknown key"}},
           {"on_change = \"step\"\nstep_fraction = [0.5, 0.5]", {"'perception.step_fraction'", "expected a number"}}}) {
    const std::string e = toml_error(lines);
    for (const auto& w : want) EXPECT_NE(e.find(w), std::string::npos) << lines << "\n -> " << e;
  }
  nlohmann::json j = nlohmann::json::parse(perception_to_json(*a.perception, a));
  for (const auto& [value, want] : std::vector<std::pair<nlohmann::json, std::vector<std::string>>>{
           {2, {"key 'step_fraction'", "2 is not a probability in [0, 1]"}},
           {{{"nominal", 0.5}, {"slow", 0.5}}, {"key 'step_fraction.slow'", "unknown speed"}},
           {{{"nominal", 0.5}}, {"key 'step_fraction.reduced'", "missing"}},
           {{{"nominal", 0.5}, {"reduced", -1}}, {"key 'step_fraction.reduced'", "negative"}}}) {
    j["step_fraction"] = value;
    const std::string e = json_error_of(j.dump());
    for (const auto& w : want) EXPECT_NE(e.find(w), std::string::npos) << value.dump() << " -> " << e;
  }
  j["step_fraction"] = 0.5;
  j["on_change"] = "hold";
  const std::string e = json_error_of(j.dump());
  EXPECT_NE(e.find("perception p.json: key 'step_fraction': is only valid with on_change = \"step\""),
            std::string::npos)
      << e;
  // Built in code: validate_perception checks the same (and the count per speed).
  Perception p = *a.perception;
  p.step_fraction = {num(0.5)};
  EXPECT_THROW(validate_perception(p, a, "x"), SpecError);
  p.step_fraction = {num(0.5), Number{std::nan(""), "nan"}};
  try {
    validate_perception(p, a, "x");
    ADD_FAILURE() << "NaN accepted";
  } catch (const SpecError& err) {
    EXPECT_NE(
        std::string(err.what()).find("key 'perception.step_fraction.reduced': nan is not a probability in [0, 1]"),
        std::string::npos)
        << err.what();
  }
}

TEST(Perception, StepEqualsHoldWithTwoLevels) {
  // A 2-level instance (levels A, S of the default): one level step reaches any level,
  // so "step" builds the very chain of "hold" (same states, order and rates).
  Spec two = default_spec();
  const int n3 = 3, A = two.alert_sets(), q = two.dims.speeds;
  two.level_names.resize(2);
  two.dims.levels = 2;
  std::vector<Number> drv;
  for (int f = 0; f < 2; ++f)
    for (int t = 0; t < 2; ++t)
      for (int a = 0; a < A; ++a)
        for (int v = 0; v < q; ++v) drv.push_back(two.driver[static_cast<size_t>(((f * n3 + t) * A + a) * q + v)]);
  two.driver = drv;
  two.risk.resize(static_cast<size_t>(2 * q));
  Perception p;
  p.analyser = "test";
  const double m[2][2][2] = {{{0.9, 0.1}, {0.2, 0.8}}, {{1, 0}, {0, 1}}};
  for (const auto& sp : m)
    for (const auto& row : sp)
      for (double x : row) p.confusion.push_back(num(x));
  for (double k : {0.4, 0.3, 0.5, 0.2}) p.redraw.push_back(num(k));
  p.hold_on_change = true;
  const DesignSpace hold(with(p, two));
  p.step_on_change = true;
  const DesignSpace step(with(p, two));
  ASSERT_EQ(step.state_count(), hold.state_count());
  const int C = step.combinations();
  for (const Options& o : {Options(static_cast<size_t>(C), 0), Options(static_cast<size_t>(C), C - 1)}) {
    EXPECT_EQ(step.full_generator(o), hold.full_generator(o));
    const ReachableChain a = step.build(o), b = hold.build(o);
    EXPECT_EQ(a.global, b.global);
    EXPECT_EQ(a.col, b.col);
    EXPECT_EQ(a.rate, b.rate);
  }
}

TEST(Perception, SpecSectionParsesAndRoundTrips) {
  const Spec s = parse_spec(perception_spec(), "p.toml");
  ASSERT_TRUE(s.perception.has_value());
  const Perception& p = *s.perception;
  EXPECT_EQ(p.analyser, "rules");
  EXPECT_DOUBLE_EQ(p.probability(3, 0, 1, 2), 0.05);
  EXPECT_DOUBLE_EQ(p.probability(3, 1, 2, 2), 0.94);
  EXPECT_DOUBLE_EQ(p.redraw_rate(3, 0, 0), 0.1);
  EXPECT_DOUBLE_EQ(p.redraw_rate(3, 1, 2), 0.02);
  EXPECT_FALSE(p.identity(3));
  // The evaluation of the parsed spec is the one of the model built in code.
  const DesignSpace a(s);
  Evaluator a_ev(a);
  const DesignSpace b(with(imperfect(default_spec())));
  Evaluator b_ev(b);
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const Evaluation x = a_ev.evaluate(o), y = b_ev.evaluate(o);
  for (int k = 0; k < 3; ++k) EXPECT_LE(rel(x.value[k], y.value[k]), 1e-14);
  // TOML round trip.
  const Spec t = parse_spec(spec_to_toml(s), "round.toml");
  ASSERT_TRUE(t.perception.has_value());
  for (size_t i = 0; i < p.confusion.size(); ++i)
    EXPECT_EQ(t.perception->confusion[i].value, p.confusion[i].value) << i;
  for (size_t i = 0; i < p.redraw.size(); ++i) EXPECT_EQ(t.perception->redraw[i].value, p.redraw[i].value) << i;
  EXPECT_EQ(t.perception->analyser, "rules");
  // Free text survives the round trip whatever it contains.
  Spec w = s;
  w.perception->analyser = "rules \"v2\"\\";
  w.perception->description = "line one\nline two\t\x01";
  w.description = "quoted \"spec\"\n";
  const Spec wb = parse_spec(spec_to_toml(w), "round.toml");
  EXPECT_EQ(wb.perception->analyser, w.perception->analyser);
  EXPECT_EQ(wb.perception->description, w.perception->description);
  EXPECT_EQ(wb.description, w.description);
  EXPECT_EQ(spec_to_toml(wb), spec_to_toml(w));
  // JSON round trip.
  const Perception j = parse_perception_json(perception_to_json(p, s), "p.json", s);
  for (size_t i = 0; i < p.confusion.size(); ++i) EXPECT_EQ(j.confusion[i].value, p.confusion[i].value) << i;
  for (size_t i = 0; i < p.redraw.size(); ++i) EXPECT_EQ(j.redraw[i].value, p.redraw[i].value) << i;
  // Without the section: perfect perception.
  EXPECT_FALSE(load_spec_file(default_spec_path()).perception.has_value());
  EXPECT_FALSE(DesignSpace(default_spec()).perceived());
  // Rows are normalised when they are within the tolerance of 1.
  const Spec r = parse_spec(perception_spec("[0.07, 0.88, 0.05]", "[0.07, 0.88, 0.0500000000005]"), "p.toml");
  EXPECT_NEAR(r.perception->probability(3, 0, 1, 2), 0.05, 1e-12);
  double sum = 0;
  for (int x2 = 0; x2 < 3; ++x2) sum += r.perception->probability(3, 0, 1, x2);
  EXPECT_NEAR(sum, 1, 1e-15);
}

TEST(Perception, BadConfusionMatricesNameTheEntry) {
  struct Case {
    std::string from, to;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"[0.07, 0.88, 0.05]",
       "[0.07, 0.78, 0.05]",
       {"p.toml", "perception.confusion.nominal[1]", "true level S", "sums to 0.9", "within 1e-9"}},
      {"[0.02, 0.10, 0.88]", "[0.02, 0.10, 0.98]", {"perception.confusion.nominal[2]", "true level I", "sums to 1.1"}},
      {"[0.05, 0.92, 0.03]", "[0.05, 0.92, -0.03]", {"perception.confusion.reduced[1][2]", "-0.03", "negative"}},
      {"[0.98, 0.015, 0.005]", "[1.5, 0.0, 0.0]", {"perception.confusion.reduced[0][0]", "1.5", "not a probability"}},
      {"[0.01, 0.05, 0.94]", "[0.01, 0.99]", {"perception.confusion.reduced[2]", "row of true level I", "expected 3"}},
      {"reduced = [[0.98, 0.015, 0.005], [0.05, 0.92, 0.03], [0.01, 0.05, 0.94]]",
       "reduced = [[0.98, 0.015, 0.005], [0.05, 0.92, 0.03]]",
       {"perception.confusion.reduced", "expected an array of 3 rows", "got 2 rows"}},
      {"reduced = [[0.98, 0.015, 0.005], [0.05, 0.92, 0.03], [0.01, 0.05, 0.94]]",
       "",
       {"perception.confusion.reduced", "missing"}},
      {"nominal = [[0.96", "fast = [[0.96", {"perception.confusion", "fast", "unknown key"}},
      {"[0.96, 0.03, 0.01]", "[0.96, \"x\", 0.01]", {"perception.confusion.nominal[0][1]", "\"x\""}},
      {"reduced = 0.02", "reduced = -1", {"perception.redraw_rate.reduced", "-1", "negative"}},
      {"nominal = [0.1, 0.05, 0.05]",
       "nominal = [0.1, 0.05]",
       {"perception.redraw_rate.nominal", "expected one per true level"}},
      {"description = \"test matrix\"", "descripton = 1", {"perception", "descripton", "unknown key"}},
  };
  for (const auto& c : cases) {
    const std::string e = error_of(perception_spec(c.from, c.to));
    ASSERT_FALSE(e.empty()) << c.to;
    for (const auto& x : c.expect) EXPECT_NE(e.find(x), std::string::npos) << "'" << x << "' not in: " << e;
  }
  // validate_perception on a model built in code: wrong sizes.
  Perception p = imperfect(default_spec());
  p.confusion.pop_back();
  EXPECT_THROW(validate_perception(p, default_spec(), ""), SpecError);
  EXPECT_THROW(DesignSpace(with(p)), SpecError);
}

TEST(Perception, JsonFileFormatAndErrors) {
  const Perception p = imperfect(default_spec());
  const std::string good = perception_to_json(p, default_spec());
  EXPECT_NE(good.find("\"format\": \"safescad-perception\""), std::string::npos);
  EXPECT_NO_THROW(parse_perception_json(good, "p.json", default_spec()));
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) t.replace(at, from.size(), to);
    return t;
  };
  std::string e = json_error_of(edit("0.88", "0.78"));
  EXPECT_NE(e.find("perception p.json: key 'confusion.nominal[1]'"), std::string::npos) << e;
  EXPECT_NE(e.find("sums to 0.9"), std::string::npos) << e;
  e = json_error_of(edit("\"S\"", "\"X\""));
  EXPECT_NE(e.find("levels"), std::string::npos) << e;
  EXPECT_NE(e.find("differ from the spec's"), std::string::npos) << e;
  e = json_error_of(edit("safescad-perception", "something-else"));
  EXPECT_NE(e.find("format"), std::string::npos) << e;
  e = json_error_of("{not json");
  EXPECT_NE(e.find("not valid JSON"), std::string::npos) << e;
  e = json_error_of(edit("\"format_version\": 1", "\"format_version\": 1, \"extra\": 2"));
  EXPECT_NE(e.find("'extra': unknown key"), std::string::npos) << e;
  e = json_error_of(edit("0.96", "\"0.96.1\""));
  EXPECT_NE(e.find("confusion.nominal[0][0]"), std::string::npos) << e;
  EXPECT_THROW(load_perception_file("/nonexistent/perception.json", default_spec()), SpecError);
}

TEST(Perception, ShippedRulesModelLoadsAndEvaluates) {
  // deploy/spec/rules-perception-noise2.json: the rules analyser measured on noisy synthetic drives.
  const std::string path =
      default_spec_path().substr(0, default_spec_path().rfind('/') + 1) + "rules-perception-noise2.json";
  Spec s = default_spec();
  s.perception = load_perception_file(path, s);
  EXPECT_EQ(s.perception->analyser, "rules");
  EXPECT_FALSE(s.perception->identity(3));
  EXPECT_NEAR(s.perception->probability(3, 1, 1, 1), 216066.0 / 224000, 1e-15);
  const DesignSpace d(s);
  Evaluator ev(d);
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const Evaluation e = ev.evaluate(o);
  const Evaluation u = evaluate_uniformisation(d.build(o), 14400, 1e-20);
  for (int k = 0; k < 3; ++k) EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << k;
  // Misreports of an inattentive driver as semi-attentive cost risk against perfect perception.
  const DesignSpace perfect(default_spec());
  Evaluator ep(perfect);
  EXPECT_GT(e.value[2], ep.evaluate(o).value[2]);
  EXPECT_GT(e.value[2], 2768.2476278225);
}

TEST(Perception, FromCountsAndValidateCountsFiles) {
  const Spec& s = default_spec();
  // Per speed, rows true A S I, columns reported A S I UNKNOWN; no I observed at reduced speed.
  const std::vector<std::vector<std::vector<uint64_t>>> counts = {
      {{950, 40, 0, 10}, {30, 960, 10, 0}, {0, 20, 970, 10}}, {{990, 10, 0, 0}, {5, 995, 0, 0}, {0, 0, 0, 0}}};
  const Perception p = perception_from_counts(counts, s, 0.05, "rules");
  EXPECT_DOUBLE_EQ(p.probability(3, 0, 0, 2), 10.0 / 1000);  // UNKNOWN counts as I
  EXPECT_DOUBLE_EQ(p.probability(3, 0, 2, 2), 980.0 / 1000);
  EXPECT_EQ(p.confusion[2].text, "10/1000");
  EXPECT_DOUBLE_EQ(p.probability(3, 1, 2, 2), 1.0);  // never observed: taken as perfect, and said so
  EXPECT_NE(p.description.find("I at reduced"), std::string::npos) << p.description;
  EXPECT_DOUBLE_EQ(p.redraw_rate(3, 1, 1), 0.05);
  EXPECT_NO_THROW(DesignSpace(with(p)));
  try {
    perception_from_counts({counts[0]}, s, 0.05);
    ADD_FAILURE() << "one matrix for two speeds accepted";
  } catch (const SpecError& e) {
    EXPECT_NE(std::string(e.what()).find("one per speed"), std::string::npos) << e.what();
  }
  auto bad = counts;
  bad[1][0] = {1, 2};
  try {
    perception_from_counts(bad, s, 0.05);
    ADD_FAILURE() << "a row of 2 accepted";
  } catch (const SpecError& e) {
    EXPECT_NE(std::string(e.what()).find("counts[1][0]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(perception_from_counts(counts, s, -1), SpecError);

  // The counts file safescad-validate writes ("safescad-confusion"), read by --confusion.
  nlohmann::json j = {{"format", "safescad-confusion"},
                      {"format_version", 1},
                      {"analyser", "rules"},
                      {"true_levels", {"A", "S", "I"}},
                      {"reported_levels", {"A", "S", "I", "unknown"}},
                      {"speeds", 2},
                      {"unit", "sensor samples"}};
  for (int v = 0; v < 2; ++v) j["matrices"].push_back({{"speed", v}, {"counts", counts[static_cast<size_t>(v)]}});
  const std::string text = j.dump();
  std::string e;
  try {
    parse_perception_json(text, "c.json", s);
  } catch (const SpecError& x) {
    e = x.what();
  }
  EXPECT_NE(e.find("perception c.json: key 'redraw_rate': missing"), std::string::npos) << e;
  const Perception q = parse_perception_json(text, "c.json", s, 0.05);
  EXPECT_EQ(q.analyser, "rules");
  for (size_t i = 0; i < p.confusion.size(); ++i) EXPECT_EQ(q.confusion[i].value, p.confusion[i].value) << i;
  j["redraw_rate"] = 0.1;
  EXPECT_DOUBLE_EQ(parse_perception_json(j.dump(), "c.json", s).redraw_rate(3, 0, 0), 0.1);
  j["matrices"][0]["counts"][1][2] = -4;
  try {
    parse_perception_json(j.dump(), "c.json", s);
  } catch (const SpecError& x) {
    e = x.what();
  }
  EXPECT_NE(e.find("matrices[0].counts[1][2]"), std::string::npos) << e;
  EXPECT_NE(e.find("not a count"), std::string::npos) << e;
  // The override applies to the perception format as well.
  const std::string pj = perception_to_json(imperfect(s), s);
  EXPECT_DOUBLE_EQ(parse_perception_json(pj, "p.json", s, 0.5).redraw_rate(3, 1, 2), 0.5);
}

TEST(Perception, SearchForTheAnalyserGivesAReproducibleFront) {
  const DesignSpace d(with(imperfect(default_spec())));
  SearchSettings st;
  st.population = 30;
  st.generations = 10;
  st.seed = 9;
  st.threads = 2;
  const SearchResult a = nsga2(d, st);
  ASSERT_FALSE(a.front.empty());
  for (const auto& x : a.front)
    for (const auto& y : a.front) EXPECT_FALSE(dominates(x.f(), y.f()));
  // The values are the perception-aware ones (not the perfect-perception ones).
  Evaluator ev(d);
  for (size_t i = 0; i < a.front.size() && i < 10; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(ev.evaluate(a.front[i].options).value[k], a.front[i].value[k]);
  st.threads = 1;
  const SearchResult b = nsga2(d, st);
  ASSERT_EQ(a.front.size(), b.front.size());
  for (size_t i = 0; i < a.front.size(); ++i) EXPECT_EQ(a.front[i].options, b.front[i].options);
}

TEST(Perception, ShippedRulesLagModel) {
  // deploy/spec/rules-lag-perception.json: identity matrix, report lagging 2.5 s on average.
  const std::string path =
      default_spec_path().substr(0, default_spec_path().rfind('/') + 1) + "rules-lag-perception.json";
  Spec s = default_spec();
  s.perception = load_perception_file(path, s);
  EXPECT_TRUE(s.perception->hold_on_change);
  EXPECT_TRUE(s.perception->identity(3));
  const DesignSpace d(s), perfect(default_spec());
  Evaluator ev(d), ep(perfect);
  const Options o{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
  const Evaluation e = ev.evaluate(o), p = ep.evaluate(o);
  const Evaluation u = evaluate_uniformisation(d.build(o), 14400, 1e-20);
  for (int k = 0; k < 3; ++k) EXPECT_LT(rel(e.value[k], u.value[k]), 1e-11) << k;
  // Unlike a redraw-on-change identity model, the lag changes the values: alerts start late
  // and stop late (more nuisance, more risk).
  EXPECT_GT(e.value[0], p.value[0]);
  EXPECT_GT(e.value[2], p.value[2]);
}

// The counts file's one writer and reader (validate's Confusion uses them for 3 levels):
// any number of levels round-trips, and a bad entry is named.
TEST(Perception, CountsFileRoundTripsForAnyLevelCount) {
  const ConfusionCounts counts = {{{5, 1, 0}, {0, 7, 2}}, {{0, 0, 0}, {3, 4, 1}}};  // 2 speeds, 2 levels + unknown
  const nlohmann::json j = nlohmann::json::parse(
      confusion_counts_json(counts, {"A", "I"}, {"A", "I", "unknown"}, {{"analyser", "x"}}).dump());
  EXPECT_EQ(j["format"], "safescad-confusion");
  EXPECT_EQ(j["analyser"], "x");
  EXPECT_EQ(j["samples"], 23);
  EXPECT_TRUE(j["matrices"][1]["probabilities"][0][0].is_null());
  auto back = read_confusion_counts(j, 2, 2, 3);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(*back, counts);
  nlohmann::json bad = j;
  bad["matrices"][1]["counts"][1][2] = -1;
  auto r = read_confusion_counts(bad, 2, 2, 3);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("matrices[1].counts[1][2] = -1 is not a count"), std::string::npos)
      << r.error().message;
  EXPECT_FALSE(read_confusion_counts(j, 3, 3, 4));  // 2 rows where 3 true levels are expected
}
