// The MRM-aware design space (docs/synthesis.md, "Minimum-risk manoeuvres"): without [mrm]
// the chain is today's bit for bit; with it, the take-over timer's Erlang phases and the MRM
// states follow execute/src/executor.cpp; a two-level chain whose MRM probability per
// inattentive episode is (1 + lambda tau / k)^-k by hand; k -> large converges; deviation,
// uniformisation and Monte Carlo agree (also with a perception model); the PRISM export is
// interpreted back; bad values are refused naming key and value.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/synth/commands.hpp"
#include "safescad/synth/evaluate.hpp"
#include "safescad/synth/export.hpp"

#include "prism_interpreter.hpp"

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
// Version 1 of the deployed default and of the low-nuisance front table (docs/synthesis.md,
// "The deployed default"): fixed controllers whose values the tests pin.
const Options kDefault{0, 0, 5, 6, 7, 1, 2, 2, 5, 0, 5, 1, 7, 5, 6, 1};
// v1 of deploy/controllers/front-low-nuisance.json.
const Options kLowNuisance{1, 1, 1, 4, 7, 0, 4, 0, 5, 1, 1, 3, 6, 5, 5, 7};

Spec with_mrm(double tau, int k, Spec s = default_spec()) {
  s.mrm = Mrm{number(tau), k};
  return s;
}

// Two levels A, I, no alerts, one speed: A -> I at a, I -> A at lambda, the controller
// fast (mu) and its timer slow (theta), so the inattentive episode is Exp(lambda) up to
// O(theta / mu, 1 / (mu episode)) and an MRM ends at the same rate lambda.
Spec two_level(double a, double lambda, double T, double mu, double theta) {
  std::ostringstream t;
  t.precision(17);
  t << "format = \"safescad-synth-spec\"\nformat_version = 1\nid = \"two-level\"\njourney_length = " << T
    << "\nplanning_rate = " << mu << "\ntimer_rate = " << theta
    << "\n[dimensions]\nlevels = [\"A\", \"I\"]\nalerts = []\nspeeds = [\"only\"]\n[driver.\"-\"]\n\"A->I\" = " << a
    << "\n\"I->A\" = " << lambda << "\n[rewards]\nprogress = [0.01]\nrisk_mrm = 500\n[rewards.nuisance]\n\"-\" = 0\n"
    << "[rewards.risk]\nA = 0\nI = 1\n";
  return parse_spec(t.str(), "two-level.toml");
}
}  // namespace

TEST(Mrm, OffIsTodaysChainBitForBit) {
  // A spec that had an [mrm] table and dropped it builds exactly the default chain, and the
  // v1 default controller's values are those of docs/synthesis.md ("The deployed default": Version 1).
  Spec s = with_mrm(15, 5);
  s.mrm.reset();
  const DesignSpace a(default_spec()), b(s);
  EXPECT_FALSE(a.has_mrm());
  EXPECT_EQ(a.state_count(), 48);
  const ReachableChain x = a.build(kDefault), y = b.build(kDefault);
  EXPECT_EQ(x.global, y.global);
  EXPECT_EQ(x.row_begin, y.row_begin);
  EXPECT_EQ(x.col, y.col);
  EXPECT_EQ(x.rate, y.rate);
  EXPECT_EQ(x.successor, y.successor);
  EXPECT_TRUE(x.mrm_rate.empty());
  for (int i = 0; i < x.states(); ++i) EXPECT_EQ(a.active(x.global[static_cast<size_t>(i)]), i >= x.idle_count);
  Evaluator ev(a);
  const Evaluation e = ev.evaluate(kDefault);
  EXPECT_NEAR(e.value[0], 122.17103369431, 1e-9);
  EXPECT_NEAR(e.value[1], 238.82131334364, 1e-9);
  EXPECT_NEAR(e.value[2], 2768.2476278225, 1e-8);
  // The spec text without [mrm] parses to no MRM; spec_to_toml writes none.
  EXPECT_EQ(spec_to_toml(default_spec()).find("[mrm]"), std::string::npos);
}

TEST(Mrm, ChainStructureFollowsTheExecutor) {
  const int K = 4;
  const double tau = 15, nu = K / tau;
  const DesignSpace ds(with_mrm(tau, K));
  ASSERT_TRUE(ds.has_mrm());
  EXPECT_EQ(ds.state_count(), 48 * K + 3);
  const ReachableChain ch = ds.build(kDefault);
  const Spec& s = ds.spec();
  const int C = ds.combinations(), I = 2;
  int mrm_states = 0, starts = 0;
  for (int i = 0; i < ch.states(); ++i) {
    const int g = ch.global[static_cast<size_t>(i)];
    const int l = ds.level_of(g), j = ds.phase_of(g);
    std::map<int, double> out;
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t)
      out[ch.global[static_cast<size_t>(ch.col[static_cast<size_t>(t)])]] += ch.rate[static_cast<size_t>(t)];
    if (i >= ch.idle_count) {  // eliminated: a single exit into the first block, timer not running
      ASSERT_EQ(out.size(), 1u) << ds.state_name(g);
      EXPECT_LT(ch.successor[static_cast<size_t>(i)], ch.idle_count);
      EXPECT_NE(l, I);
    }
    if (ds.is_mrm(g)) {
      ++mrm_states;
      EXPECT_NE(l, 0);
      EXPECT_EQ(ds.combination_of(g), C - 1);  // all alerts, reduced speed
      EXPECT_EQ(ch.reward[0][static_cast<size_t>(i)], 4.0);
      EXPECT_EQ(ch.reward[1][static_cast<size_t>(i)], 0.0);  // set-point 0
      EXPECT_EQ(ch.reward[2][static_cast<size_t>(i)], s.reward(Objective::risk, l, C - 1));
      EXPECT_EQ(ch.mrm_rate[static_cast<size_t>(i)], 0.0);
      // Driver rates under both alerts at 30 km/h; attentive ends the MRM in the planner's reset.
      for (int t = 0; t < 3; ++t) {
        if (t == l) continue;
        const double r = s.driver_rate(l, t, C - 1);
        const int to = t == 0 ? ds.state_id(0, 0, 0, true) : ds.mrm_state_id(t, t);
        EXPECT_DOUBLE_EQ(out[to], r) << ds.state_name(g) << " -> " << ds.state_name(to);
      }
      continue;
    }
    // The timer runs in I only, idle or active, and its last phase starts the MRM.
    if (l == I) {
      const int next = j + 1 < K ? g + (ds.state_count() - 3) / K : ds.mrm_state_id(I, I);
      EXPECT_DOUBLE_EQ(out[next], nu) << ds.state_name(g);
      if (j + 1 == K) {
        ++starts;
        EXPECT_DOUBLE_EQ(ch.mrm_rate[static_cast<size_t>(i)], nu);
        EXPECT_DOUBLE_EQ(ch.reward[2][static_cast<size_t>(i)],
                         s.reward(Objective::risk, l, ds.combination_of(g)) + 500.0 * nu);
      }
    } else {
      EXPECT_EQ(j, 0) << ds.state_name(g);  // leaving I resets the timer
      EXPECT_EQ(ch.mrm_rate[static_cast<size_t>(i)], 0.0);
    }
  }
  EXPECT_EQ(mrm_states, 2);  // (S, MRM) and (I, MRM)
  EXPECT_GT(starts, 0);
  const DesignSpace base(default_spec());
  EXPECT_GT(ch.states(), base.build(kDefault).states());
}

TEST(Mrm, TwoLevelChainMatchesTheErlangFormula) {
  // Long-run MRM rate g = P(MRM per episode) / E[cycle], P = (1 + lambda tau / k)^-k for the
  // Erlang window (exp(-lambda tau) for the deterministic one), E[cycle] = 1/a + 1/lambda.
  // g from the exact values at T and 2T: E[N(2T)] - E[N(T)] = g T + O(e^{-gap T}).
  const double a = 0.1, lambda = 0.05, tau = 15, T = 2000;
  for (int k : {1, 5, 30}) {
    std::array<double, 2> n{};
    for (int i = 0; i < 2; ++i) {
      const DesignSpace ds(with_mrm(tau, k, two_level(a, lambda, T * (i + 1), 1e6, 1e-6)));
      Evaluator ev(ds);
      const MrmMeasures m = ev.mrm_measures(Options{0});
      n[static_cast<size_t>(i)] = m.mrms;
      // The impulse is the count times risk_mrm.
      const Evaluation e = ev.evaluate(Options{0});
      EXPECT_NEAR(e.value[2], m.risk_state + 500 * m.mrms, 1e-9 * e.value[2]);
    }
    const double g = (n[1] - n[0]) / T;
    const double p = std::pow(1 + lambda * tau / k, -k);
    EXPECT_NEAR(g, p / (1 / a + 1 / lambda), 2e-6 * g) << "k = " << k;
    EXPECT_GT(rel(p, std::exp(-lambda * tau)), 0.004) << "k = " << k;  // not the deterministic value
  }
}

TEST(Mrm, LargeKConverges) {
  // The expected MRM count of the deployed default at tau = 15 s: differences between k and
  // 2k shrink about twofold (error ~ 1/k), and the extrapolation is stable.
  std::vector<double> n;
  for (int k : {15, 30, 60, 120}) {
    const DesignSpace ds(with_mrm(15, k));
    Evaluator ev(ds);
    n.push_back(ev.mrm_measures(kDefault).mrms);
  }
  const double d1 = n[1] - n[0], d2 = n[2] - n[1], d3 = n[3] - n[2];
  EXPECT_GT(std::abs(d1), std::abs(d2));
  EXPECT_GT(std::abs(d2), std::abs(d3));
  EXPECT_NEAR(d2 / d1, 0.5, 0.05);
  EXPECT_NEAR(d3 / d2, 0.5, 0.05);
  EXPECT_LT(std::abs(d3), 0.01 * n[3]);
}

TEST(Mrm, MethodsAgreeAndMonteCarloContainsTheValue) {
  for (const bool perceived : {false, true}) {
    Spec s = with_mrm(15, 5);
    if (perceived) {
      Perception p = identity_perception(s, 0.4);
      p.hold_on_change = true;  // detection lag: a different chain, exercised on its own
      s.perception = p;
    }
    s.journey_length = number(3600);
    const DesignSpace ds(s);
    Evaluator ev(ds);
    const ReachableChain ch = ds.build(kDefault);
    const Evaluation d = ev.evaluate(kDefault);
    const Evaluation u = evaluate_uniformisation(ch, 3600, 1e-12);
    for (int o = 0; o < 3; ++o) {
      EXPECT_LT(rel(d.value[o], u.value[o]), 1e-10) << o;
      EXPECT_LE(d.bound[o], 1e-10 * std::abs(d.value[o]) * 1.0001);
    }
    const MonteCarloResult mc = simulate(ch, 3600, 20000, 7);
    const auto hw = mc.half_width(4.5);
    for (int o = 0; o < 3; ++o)
      EXPECT_NEAR(mc.mean[o], d.value[o], hw[o]) << "objective " << o << " perceived " << perceived;
  }
}

TEST(Mrm, UnderflowingProbabilitiesFallToTheNextTier) {
  // At tau = 600 s with 240 phases and the loop's planning rate (100/3 /s), the default
  // controller's chain has states whose stationary probability underflows to 0 (the
  // controller undecided for minutes: e^{-1000} and less): no gap certificate, the next tier
  // bounds the remainder, and the values agree with plain uniformisation.
  Spec s = with_mrm(600, 240);
  s.planning_rate = number(100.0 / 3.0);
  s.journey_length = number(3600);
  const DesignSpace ds(s);
  Evaluator ev(ds);
  const Evaluation e = ev.evaluate(kDefault);
  EXPECT_STRNE(e.remainder, "gap");
  EXPECT_LE(e.max_relative_bound(), 1.0001e-10);
  const Evaluation u = evaluate_uniformisation(ds.build(kDefault), 3600, 1e-12);
  for (int o = 0; o < 3; ++o) EXPECT_LT(rel(e.value[o], u.value[o]), 1e-9) << o;
}

TEST(Mrm, IdentityPerceptionIsThePerfectChainsValue) {
  // With the identity matrix (report redrawn at once, any kappa), the perception-aware MRM
  // chain has the perfect one's values: the timer follows the report, which is the truth.
  const Spec perfect = with_mrm(15, 6);
  for (double kappa : {0.0, 0.3}) {
    Spec s = perfect;
    s.perception = identity_perception(s, kappa);
    const DesignSpace a(perfect), b(s);
    Evaluator ea(a), eb(b);
    for (const Options& o : {kDefault, kLowNuisance, Options(16, 7)}) {
      const Evaluation x = ea.evaluate(o), y = eb.evaluate(o);
      for (int i = 0; i < 3; ++i) EXPECT_LT(rel(y.value[i], x.value[i]), 1e-10) << i;
      EXPECT_LT(rel(eb.mrm_measures(o).mrms, ea.mrm_measures(o).mrms), 1e-10);
    }
  }
}

TEST(Mrm, LowNuisanceControllerHasMrmsEvenAtTau600) {
  // The low-nuisance controller leaves I unalerted: MRMs even with a 600 s window, which the
  // chain without MRMs cannot express.
  const DesignSpace ds(with_mrm(600, 30));
  Evaluator ev(ds);
  const MrmMeasures m = ev.mrm_measures(kLowNuisance);
  EXPECT_GT(m.mrms, 0.2);  // 0.254 at k = 30 (extrapolated k -> infinity: 0.225)
  EXPECT_LT(m.mrms, 0.3);
  EXPECT_LT(ev.mrm_measures(kDefault).mrms, 1e-3);
}

TEST(Mrm, SpecFormatRoundTripsAndBadValuesAreRefused) {
  const std::string base = default_text();
  const Spec s = parse_spec(base + "\n[mrm]\ntakeover_window = \"15\"\nphases = 12\n", "m.toml");
  ASSERT_TRUE(s.mrm);
  EXPECT_EQ(s.mrm->window.value, 15);
  EXPECT_EQ(s.mrm->phases, 12);
  EXPECT_EQ(parse_spec(base + "\n[mrm]\ntakeover_window = 15\n", "m.toml").mrm->phases, kDefaultMrmPhases);
  const Spec back = parse_spec(spec_to_toml(s), "back.toml");
  ASSERT_TRUE(back.mrm);
  EXPECT_EQ(back.mrm->window.value, 15);
  EXPECT_EQ(back.mrm->phases, 12);
  auto error = [&](const std::string& table) {
    try {
      parse_spec(base + "\n[mrm]\n" + table, "bad.toml");
    } catch (const SpecError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error("takeover_window = 0\n").find("key 'mrm.takeover_window': 0 must be > 0"), std::string::npos)
      << error("takeover_window = 0\n");
  EXPECT_NE(error("takeover_window = -3\n").find("key 'mrm.takeover_window': -3 is negative"), std::string::npos);
  EXPECT_NE(error("takeover_window = \"x\"\n").find("key 'mrm.takeover_window': \"x\" is not a number"),
            std::string::npos);
  EXPECT_NE(error("takeover_window = inf\n").find("key 'mrm.takeover_window': inf is not finite"), std::string::npos);
  EXPECT_NE(error("phases = 5\n").find("key 'mrm.takeover_window': missing"), std::string::npos);
  EXPECT_NE(error("takeover_window = 15\nphases = 0\n").find("key 'mrm.phases': 0 is not in 1..1000"),
            std::string::npos);
  EXPECT_NE(error("takeover_window = 15\nphases = 1001\n").find("key 'mrm.phases': 1001 is not in 1..1000"),
            std::string::npos);
  EXPECT_NE(error("takeover_window = 15\nphases = 2.5\n").find("key 'mrm.phases': expected an integer"),
            std::string::npos);
  EXPECT_NE(error("takeover_window = 15\nwindow = 3\n").find("key 'mrm.window': unknown key"), std::string::npos);
  try {
    parse_spec("mrm = 3\n" + base, "bad.toml");
    ADD_FAILURE() << "no error";
  } catch (const SpecError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'mrm': expected a table"), std::string::npos) << e.what();
  }
  // The command-line form.
  Spec c = default_spec();
  EXPECT_THROW(apply_mrm_source(c, MrmSource{std::nullopt, 5, false}), std::invalid_argument);
  EXPECT_THROW(apply_mrm_source(c, MrmSource{15.0, std::nullopt, true}), std::invalid_argument);
  try {
    apply_mrm_source(c, MrmSource{-1.0, std::nullopt, false});
    ADD_FAILURE() << "no error";
  } catch (const SpecError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'mrm.takeover_window': -1 must be finite and > 0"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(apply_mrm_source(c, MrmSource{15.0, 0, false}), SpecError);
  apply_mrm_source(c, MrmSource{15.0, std::nullopt, false});
  ASSERT_TRUE(c.mrm);
  EXPECT_EQ(c.mrm->phases, kDefaultMrmPhases);
  apply_mrm_source(c, MrmSource{std::nullopt, 7, false});
  EXPECT_EQ(c.mrm->phases, 7);
  EXPECT_EQ(c.mrm->window.value, 15);
  apply_mrm_source(c, MrmSource{std::nullopt, std::nullopt, true});
  EXPECT_FALSE(c.mrm);
}

TEST(Mrm, EvaluateCommandReportsTheMrmMeasures) {
  EvaluateOptions o;
  o.controller = "0,0,5,6,7,1,2,2,5,0,5,1,7,5,6,1";
  o.mrm.window = 15;
  o.mrm.phases = 5;
  const auto j = nlohmann::json::parse(evaluate_command(o));
  ASSERT_TRUE(j["mrm"].is_object());
  EXPECT_EQ(j["mrm"]["phases"], 5);
  EXPECT_GT(j["mrm"]["expected_mrms"].get<double>(), 1.0);
  EXPECT_NEAR(j["risk"].get<double>(),
              j["mrm"]["risk_without_impulses"].get<double>() + 500 * j["mrm"]["expected_mrms"].get<double>(), 1e-6);
  o.mrm = MrmSource{};
  EXPECT_TRUE(nlohmann::json::parse(evaluate_command(o))["mrm"].is_null());
}

namespace {
// Every reachable state of ds's chain for `o`: the exported commands give the same rates to
// the same states, the same state rewards plus transition rewards as rates, and the count.
void expect_export_is_the_chain(const DesignSpace& ds, const Options& o) {
  PrismInterpreter p;
  p.parse(prism_model(ds, &o));
  EXPECT_NE(prism_properties(ds).find("R{\"mrms\"}=? [ C<=T ]"), std::string::npos);
  const int C = ds.combinations();
  const bool per = ds.perceived();
  auto id_of = [&](const std::map<std::string, int>& v) {
    const int r = per ? v.at("r") : v.at("l");
    return v.at("z") ? ds.mrm_state_id(v.at("l"), r) : ds.state_id(v.at("l"), r, v.at("k"), v.at("c") != 0, v.at("j"));
  };
  const ReachableChain ch = ds.build(o);
  for (int i = 0; i < ch.states(); ++i) {
    const int g = ch.global[static_cast<size_t>(i)];
    std::map<std::string, int> v{{"l", ds.level_of(g)},
                                 {"k", ds.combination_of(g)},
                                 {"c", ds.active(g)},
                                 {"j", ds.phase_of(g)},
                                 {"z", ds.is_mrm(g)}};
    if (per) v["r"] = ds.reported_of(g);
    if (ds.is_mrm(g)) v["k"] = C - 1, v["c"] = 0;
    std::map<int, double> prism, ours;
    double mrm_impulse = 0, mrm_count = 0;
    for (const auto& c : p.commands) {
      if (!p.holds(c.guard, v)) continue;
      auto w = v;
      for (const auto& [var, e] : c.updates) {
        if (e == "true" || e == "false")
          w[var] = e == "true";
        else if (e == "j+1")
          w[var] = v.at("j") + 1;
        else if (e.rfind("o_", 0) == 0)
          w[var] = static_cast<int>(p.consts.at(e));
        else
          w[var] = std::stoi(e);
      }
      const double rate = p.value(c.rate);
      prism[id_of(w)] += rate;
      if (c.label == "mrm") {
        for (const auto& [label, guard, val] : p.rewards["risk"])
          if (label == "mrm") mrm_impulse += rate * p.value(val);
        for (const auto& [label, guard, val] : p.rewards["mrms"])
          if (label == "mrm") mrm_count += rate * p.value(val);
      }
    }
    for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t)
      ours[ch.global[static_cast<size_t>(ch.col[static_cast<size_t>(t)])]] += ch.rate[static_cast<size_t>(t)];
    ASSERT_EQ(prism.size(), ours.size()) << ds.state_name(g);
    for (const auto& [to, r] : ours)
      EXPECT_LT(rel(prism[to], r), 1e-14) << ds.state_name(g) << " -> " << ds.state_name(to);
    const char* names[3] = {"nuisance", "progress", "risk"};
    for (int ob = 0; ob < 3; ++ob) {
      double r = ob == 2 ? mrm_impulse : 0;
      for (const auto& [label, guard, val] : p.rewards[names[ob]])
        if (label.empty() && p.holds(guard, v)) r += p.value(val);
      EXPECT_NEAR(r, ch.reward[static_cast<size_t>(ob)][static_cast<size_t>(i)], 1e-12)
          << names[ob] << " " << ds.state_name(g);
    }
    EXPECT_NEAR(mrm_count, ch.mrm_rate[static_cast<size_t>(i)], 1e-15);
  }
}

// A test matrix (rows true A, S, I; columns reported) with misreports at both speeds.
Perception test_perception(const Spec& s, const std::string& on_change) {
  Perception p;
  p.analyser = "test";
  const double nominal[3][3] = {{0.96, 0.03, 0.01}, {0.07, 0.88, 0.05}, {0.02, 0.10, 0.88}};
  const double reduced[3][3] = {{0.98, 0.015, 0.005}, {0.05, 0.92, 0.03}, {0.01, 0.05, 0.94}};
  for (int v = 0; v < s.dims.speeds; ++v)
    for (int l = 0; l < 3; ++l)
      for (int r = 0; r < 3; ++r) p.confusion.push_back(number(v == 0 ? nominal[l][r] : reduced[l][r]));
  for (double k : {0.1, 0.05, 0.05, 0.02, 0.02, 0.02}) p.redraw.push_back(number(k));
  p.hold_on_change = on_change != "redraw";
  p.step_on_change = on_change.rfind("step", 0) == 0;
  if (on_change == "step-fraction") p.step_fraction = {number(0.3), number(0.75)};  // jumps at 0.7 and 0.25
  return p;
}
}  // namespace

TEST(Mrm, PrismExportIsTheSameChain) {
  expect_export_is_the_chain(DesignSpace(with_mrm(15, 3)), kDefault);
  expect_export_is_the_chain(DesignSpace(with_mrm(15, 3)), kLowNuisance);
}

TEST(Mrm, PrismExportWithPerceptionIsTheSameChain) {
  // The timer and the MRM's end follow the reported level: redraw, hold and step models.
  for (const char* mode : {"redraw", "hold", "step", "step-fraction"}) {
    SCOPED_TRACE(mode);
    Spec s = with_mrm(15, 3);
    s.perception = test_perception(s, mode);
    const DesignSpace ds(s);
    expect_export_is_the_chain(ds, kDefault);
    // The perception-aware MRM chain is evaluated exactly: deviation and uniformisation agree.
    Evaluator ev(ds);
    const Evaluation d = ev.evaluate(kDefault);
    const Evaluation u = evaluate_uniformisation(ds.build(kDefault), 14400, 1e-12);
    for (int o = 0; o < 3; ++o) EXPECT_LT(rel(d.value[o], u.value[o]), 1e-9) << o;
    EXPECT_GT(ev.mrm_measures(kDefault).mrms, 0.1);
  }
}

TEST(Mrm, SearchAndExportCommandsCarryTheModel) {
  namespace fs = std::filesystem;
  const std::string dir = (fs::temp_directory_path() / "synth-mrm-test-search").string();
  fs::remove_all(dir);
  SearchOptions so;
  so.out_dir = dir;
  so.search.population = 12;
  so.search.generations = 3;
  so.progress = false;
  so.mrm.window = 15;
  so.mrm.phases = 4;
  std::ostringstream log;
  ASSERT_EQ(search_command(so, log), 0) << log.str();
  std::ifstream in(dir + "/front.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_TRUE(j["meta"]["mrm"].is_object());
  EXPECT_EQ(j["meta"]["mrm"]["phases"], 4);
  EXPECT_EQ(j["meta"]["mrm"]["takeover_window"], 15.0);
  // Every member's objectives are the MRM-aware values.
  const DesignSpace ds(with_mrm(15, 4));
  Evaluator ev(ds);
  for (const auto& m : j["members"]) {
    const Options o = m["options"].get<Options>();
    const Evaluation e = ev.evaluate(o);
    EXPECT_NEAR(m["risk"].get<double>(), e.value[2], 1e-9 * e.value[2]);
    EXPECT_NEAR(m["nuisance"].get<double>(), e.value[0], 1e-9 * std::max(1.0, e.value[0]));
  }
  ExportOptions xo;
  xo.out_dir = dir + "/prism";
  xo.mrm.window = 15;
  xo.mrm.phases = 4;
  export_prism_command(xo, log);
  std::ifstream model(dir + "/prism/design-space.prism");
  std::ostringstream text;
  text << model.rdbuf();
  EXPECT_NE(text.str().find("const int K = 4;"), std::string::npos);
  EXPECT_NE(text.str().find("[mrm] !z & l=2 & j=K-1 -> nu"), std::string::npos);
  fs::remove_all(dir);
}
