// Closed-loop validation of the MRM-aware design space (docs/synthesis.md, "Minimum-risk
// manoeuvres"; docs/validation.md, "The shipped take-over window"): the loop as shipped,
// with execute's 15 s take-over window and its minimum-risk manoeuvres, is predicted by the
// chain that includes them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "safescad/controller_table.hpp"
#include "safescad/synth/population.hpp"
#include "safescad/synth/spec.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/prediction.hpp"
#include "safescad/validate/report.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
// Bonferroni over the three objectives: each interval at 1 - 0.01/3, so a correct model
// fails the three-objective check with probability at most 1 % per independent seed set.
// The MRM count is checked at the same level as a fourth comparison (family-wise at most
// 1.33 % with it).
constexpr double kPerObjective = 1 - 0.01 / 3;
constexpr double kJourneyS = 3600;
constexpr int kJourneys = 250;
}  // namespace

// Oracle analyser, the deployed default controller, the shipped take-over window tau = 15 s
// (execute.toml's default), 250 journeys of 1 h (seeds 1..250), prediction of the
// loop-matched model (mu = 1 / the loop's sample-to-command latency) with the MRM model at
// the run's tau (30 Erlang phases, the default): nuisance, progress and risk (the risk as the
// journey account accrues it: without the per-MRM impulse) inside their 99.667 % intervals,
// and the predicted MRMs per journey inside the measured count's interval. Deterministic
// for a given build (fixed seeds), so a failure repeats: the loop or the model changed, or,
// with probability <= 1 % (1.33 % with the count), a change of the random streams drew an
// unlucky seed set. The prediction without MRMs must be far outside (nuisance), so the test
// tells the two models apart.
TEST(ValidationMrm, ShippedTakeoverWindowPredictedByTheMrmModel) {
  LoopSetup s = load_loop_setup("", "oracle", default_table(), kJourneyS, 100);
  ASSERT_EQ(s.execute.takeover_window_s, 15.0) << "the shipped execute.toml default";
  const synth::Spec spec = synth::load_spec_file(synth::default_spec_path());
  ASSERT_TRUE(instance_mismatches(spec, s).empty());
  const synth::Spec loop_spec = with_planning_rate(spec, loop_planning_rate(s.delays));
  const Prediction p = predict(with_mrm(loop_spec, s.execute.takeover_window_s), default_table(), kJourneyS);
  const Prediction no_mrm = predict(loop_spec, default_table(), kJourneyS);
  ASSERT_TRUE(p.mrms.has_value());
  EXPECT_EQ(p.mrm_phases, synth::kDefaultMrmPhases);
  const auto js = run_journeys(s, kJourneys, 1, 2);
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "oracle";
  info.controller = default_table().id;
  info.takeover_window_s = s.execute.takeover_window_s;
  info.threads = 2;
  const Report r = make_report(info, p, js, kPerObjective);
  std::printf("%s", format_table(r).c_str());
  const MrmComparison m = compare_mrms(p, js, kPerObjective);
  std::printf("%s", m.line().c_str());
  std::printf("without the MRM model: nuisance %.3f, progress %.4f, risk %.2f\n", no_mrm.value[0], no_mrm.value[1],
              no_mrm.value[2]);
  EXPECT_GT(m.total, 0u) << "the shipped window must produce MRMs for this test to mean anything";
  for (size_t o = 0; o < 3; ++o)
    EXPECT_TRUE(r.objectives[o].inside) << kObjectives[o] << ": prediction " << p.value[o] << " outside ["
                                        << r.objectives[o].measured.lo << ", " << r.objectives[o].measured.hi << "]";
  EXPECT_TRUE(m.inside()) << "MRMs per journey: prediction " << m.predicted << " outside [" << m.measured.lo << ", "
                          << m.measured.hi << "]";
  EXPECT_FALSE(r.objectives[0].measured.contains(no_mrm.value[0]))
      << "the MRM-free prediction " << no_mrm.value[0] << " should not fit the shipped loop's nuisance";
}

// A population of drivers (synth population.hpp): 100 drivers whose rate factors are drawn
// from the adapt factor prior Gamma(5, 5) (seed 4242, not used anywhere else), journey i's
// driver is member i mod 100, each journey predicted with its own member's chain (MRM model
// at the shipped tau, loop-matched planning rate). Paired per journey: 0 must lie inside the
// interval of measured - predicted for every objective (Bonferroni, as above). The drivers
// really differ: the members' predicted risk spreads by more than a factor 2.
TEST(ValidationMrm, PopulationDriversArePredictedJourneyByJourney) {
  LoopSetup s = load_loop_setup("", "oracle", default_table(), kJourneyS, 100);
  const synth::Spec spec =
      with_mrm(with_planning_rate(synth::load_spec_file(synth::default_spec_path()), loop_planning_rate(s.delays)),
               s.execute.takeover_window_s);
  const synth::Population pop = synth::draw_population(spec, 100, 5, 4242);
  std::vector<monitor::DriverRates> rates;
  std::vector<Prediction> member_pred;
  for (const auto& m : pop.members) {
    rates.push_back(driver_rates_of(m.spec));
    member_pred.push_back(predict(m.spec, default_table(), kJourneyS));
  }
  const auto js = run_journeys(s, kJourneys, 1, 2, rates);
  std::vector<Prediction> per_journey;
  for (size_t i = 0; i < js.size(); ++i) per_journey.push_back(member_pred[i % member_pred.size()]);
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "oracle";
  info.controller = default_table().id;
  Report r = make_report(info, per_journey.front(), js, kPerObjective);
  set_paired(r, per_journey, "population of 100 drawn drivers");
  std::printf("%s", format_table(r).c_str());
  double lo = 1e300, hi = 0;
  for (const auto& p : member_pred) lo = std::min(lo, p.value[2]), hi = std::max(hi, p.value[2]);
  std::printf("members' predicted risk per journey: %.1f .. %.1f\n", lo, hi);
  EXPECT_GT(hi, 2 * lo);
  // The journeys' drivers are the members: each journey's own member predicts its risk better
  // than the next member does (with the members' rates ignored the two would not differ).
  auto residual_sd = [&](size_t shift) {
    double s1 = 0, s2 = 0;
    for (size_t i = 0; i < js.size(); ++i) {
      const double d = js[i].risk - member_pred[(i + shift) % member_pred.size()].value[2];
      s1 += d;
      s2 += d * d;
    }
    const double n = static_cast<double>(js.size());
    return std::sqrt(s2 / n - (s1 / n) * (s1 / n));
  };
  std::printf("risk residual sd: own member %.1f, next member %.1f\n", residual_sd(0), residual_sd(1));
  EXPECT_LT(residual_sd(0), 0.9 * residual_sd(1));
  for (size_t o = 0; o < 3; ++o)
    EXPECT_TRUE(r.objectives[o].inside) << kObjectives[o] << ": paired difference [" << r.paired->difference[o].lo
                                        << ", " << r.paired->difference[o].hi << "] excludes 0";
}
