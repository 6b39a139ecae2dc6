// Closed-loop validation (docs/validation.md): the deployed loop achieves what model
// checking predicted, the in-process simulation and the real DDS loop agree, and an
// imperfect analyser's confusion matrix and objective shift are measured, the detection-lag
// perception model predicts the rules analyser's loop, the oracle prediction holds for the
// two further front controllers shipped in deploy/controllers/, and the dnn analyser's loop
// is predicted journey by journey from each driver's own perception model.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "loop_harness.hpp"
#include "safescad/synth/spec.hpp"
#include "safescad/validate/dds_runner.hpp"
#include "safescad/validate/driver_perception.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/prediction.hpp"
#include "safescad/validate/report.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
// Family-wise error 1 % over the three objectives (Bonferroni): each interval at 1 - 0.01/3.
constexpr double kFamilyAlpha = 0.01;
constexpr double kPerObjective = 1 - kFamilyAlpha / 3;

// (d): rules analyser, 4 h journeys; (e): oracle, 1 h journeys (as in (a)).
constexpr int kRulesJourneys = 50;
constexpr double kFrontJourneyS = 3600;
constexpr int kFrontJourneys = 200;
// (f): dnn analyser, 1 h journeys.
constexpr double kDnnJourneyS = 3600;
constexpr int kDnnJourneys = 60;

synth::Spec default_spec() { return synth::load_spec_file(synth::default_spec_path()); }

std::vector<double> values(const std::vector<JourneyResult>& js, int o) {
  std::vector<double> x;
  for (const auto& j : js) x.push_back(j.value(o));
  return x;
}
}  // namespace

// (a) Oracle analyser, the model's loop (no minimum-risk manoeuvre: the design space has
// none; tau = 600 s, and the test checks none happened), prediction of the loop-matched
// model (planning rate = 1 / the loop's sample-to-command latency). 400 journeys of 1 h.
// False-alarm rate: at most 1 % per run (Bonferroni over 3 objectives at 99.667 % each),
// plus the known ~1 % systematic remainder (docs/validation.md), small against the widths.
TEST(Validation, OraclePredictionInsideTheMeasuredIntervals) {
  const double T = 3600, scale = 100;
  LoopSetup s = load_loop_setup("", "oracle", default_table(), T, scale);
  s.execute.takeover_window_s = 600;
  const synth::Spec spec = default_spec();
  ASSERT_TRUE(instance_mismatches(spec, s).empty());
  const Prediction p = predict(with_planning_rate(spec, loop_planning_rate(s.delays)), default_table(), T);
  const auto js = run_journeys(s, 400, 1, 2);
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "oracle";
  info.controller = default_table().id;
  info.takeover_window_s = 600;
  info.threads = 2;
  const Report r = make_report(info, p, js, kPerObjective);
  std::printf("%s", format_table(r).c_str());
  uint64_t mrms = 0;
  for (const auto& j : js) mrms += j.mrms;
  EXPECT_EQ(mrms, 0u) << "tau = 600 s must leave the loop without MRMs, as the model is";
  for (size_t o = 0; o < 3; ++o) {
    EXPECT_TRUE(r.objectives[o].inside) << kObjectives[o] << ": prediction " << p.value[o] << " outside ["
                                        << r.objectives[o].measured.lo << ", " << r.objectives[o].measured.hi << "]";
    // The interval is informative: narrower than a quarter of the value.
    EXPECT_LT(r.objectives[o].measured.half_width(), 0.25 * p.value[o]) << kObjectives[o];
  }
}

// (b) The four stage processes over loopback DDS at 100x and the in-process loop modelling
// that time scale agree: Welch's test per objective does not reject equal means at the
// Bonferroni level 0.001 / 3 (false alarm <= 0.1 % per run). The loop as shipped (tau 15 s).
TEST(Validation, DdsModeAndInProcessModeAgree) {
  safescad::testing::use_loopback_dds();
  const double T = 600, scale = 100;
  const int k_dds = 12;
  DdsOptions d;
  d.bin_dir = SAFESCAD_BIN_DIR;
  d.journey_s = T;
  d.time_scale = scale;
  d.parallel = 2;
  d.first_domain = static_cast<int>(safescad::testing::private_domain(71));
  if (d.first_domain > 228) d.first_domain -= 2;
  // A journey in which the host stalled a stage beyond its stream deadline (tens of ms of a
  // noisy VM are seconds of journey time here) took a fail-safe action that the in-process
  // model does not have: it measured the machine. It is run again, twice at most; a stall
  // that keeps coming back is left in and the agreement below judges it.
  d.rerun_stalled = 2;
  const auto dds = run_dds_journeys(d, k_dds, 1000);
  const LoopSetup s = load_loop_setup("", "oracle", default_table(), T, scale);
  const auto inproc = run_journeys(s, 1000, 1000, 2);
  for (int o = 0; o < 3; ++o) {
    const WelchResult w = welch_test(values(dds, o), values(inproc, o));
    const Summary a = summarise(values(dds, o)), b = summarise(values(inproc, o));
    std::printf("%-9s dds %.4g +- %.3g (n %zu), in-process %.4g +- %.3g (n %zu): t = %.3f, df = %.1f, p = %.4f\n",
                kObjectives[static_cast<size_t>(o)], a.mean, a.half_width(), a.n, b.mean, b.half_width(), b.n, w.t,
                w.df, w.p_value);
    EXPECT_GT(w.p_value, 0.001 / 3) << kObjectives[static_cast<size_t>(o)];
  }
  // Same seeds: the same simulated driver. Every DDS journey ran its whole length.
  for (size_t i = 0; i < dds.size(); ++i) {
    std::printf(
        "seed %llu: dds %.3f %.4f %.3f (%llu MRMs, %d run(s), %llu host stall(s)), in-process %.3f %.4f %.3f (%llu "
        "MRMs)\n",
        static_cast<unsigned long long>(dds[i].seed), dds[i].nuisance, dds[i].progress_km, dds[i].risk,
        static_cast<unsigned long long>(dds[i].mrms), dds[i].runs, static_cast<unsigned long long>(dds[i].host_stalls),
        inproc[i].nuisance, inproc[i].progress_km, inproc[i].risk, static_cast<unsigned long long>(inproc[i].mrms));
  }
  // Same seed, same driver: the DDS journey and the in-process one follow the same level
  // path until the loops' timing differs enough to reorder two events (a few ms of DDS
  // latency against a timer wake-up or a driver change), so most journeys agree closely.
  int close = 0;
  for (size_t i = 0; i < dds.size(); ++i) {
    bool all = true;
    for (int o = 0; o < 3; ++o)
      all &= std::abs(dds[i].value(o) - inproc[i].value(o)) <= 0.05 * std::abs(inproc[i].value(o)) + 1.0;
    close += all;
  }
  EXPECT_GE(close, 2 * k_dds / 3) << "same-seed journeys that agree within 5 % + 1";
  for (size_t i = 0; i < dds.size(); ++i) {
    EXPECT_NEAR(dds[i].sim_seconds, T, 1e-6);
    EXPECT_EQ(dds[i].seed, inproc[i].seed);
  }
}

// (c) An imperfect analyser (rules): its confusion matrix has off-diagonal mass for every
// true level, and the objectives move from the perfect-perception prediction by a measured amount.
TEST(Validation, RulesAnalyserConfusionAndObjectiveShift) {
  const double T = 3600;
  LoopSetup s = load_loop_setup("", "rules", default_table(), T, 100);
  s.execute.takeover_window_s = 600;
  const synth::Spec spec = default_spec();
  const Prediction p = predict(with_planning_rate(spec, loop_planning_rate(s.delays)), default_table(), T);
  const auto js = run_journeys(s, 100, 1, 2);
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "rules";
  info.controller = default_table().id;
  info.takeover_window_s = 600;
  info.threads = 2;
  const Report r = make_report(info, p, js, 0.99);
  std::printf("%s", format_table(r).c_str());
  EXPECT_LT(r.confusion.accuracy(), 1.0);
  for (int t = 0; t < kTrueLevels; ++t) {
    uint64_t rows = 0, off = 0;
    for (int v = 0; v < r.confusion.speeds(); ++v) {
      rows += r.confusion.row_total(v, t);
      off += r.confusion.row_total(v, t) - r.confusion.count(v, t, t);
    }
    if (rows > 1000) {
      EXPECT_GT(off, 0u) << "true level " << t;
    }
  }
  const nlohmann::json j = to_json(r);
  for (const char* o : kObjectives) {
    ASSERT_TRUE(j["objectives"][o]["relative_difference"].is_number()) << o;
    std::printf("rules: %s moves %+.2f %% from the perfect-perception prediction\n", o,
                100 * j["objectives"][o]["relative_difference"].get<double>());
  }
  EXPECT_EQ(j["confusion"]["format"], "safescad-confusion");
}

namespace {
// One in-process run of the model's loop (tau 600 s, no MRM) and its report against
// `spec` evaluated at the loop-matched planning rate, each interval at `confidence`.
Report loop_report(const ControllerTable& table, const std::string& analyser, const synth::Spec& spec, double T, int k,
                   double confidence, double tau = 600, const std::string& config_dir = "") {
  LoopSetup s = load_loop_setup(config_dir, analyser, table, T, 100);
  s.execute.takeover_window_s = tau;
  EXPECT_TRUE(instance_mismatches(spec, s).empty());
  const Prediction p = predict(with_planning_rate(spec, loop_planning_rate(s.delays)), table, T);
  const auto js = run_journeys(s, k, 1, 2);
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = analyser;
  info.controller = table.id;
  info.takeover_window_s = tau;
  info.threads = 2;
  Report r = make_report(info, p, js, confidence);
  std::printf("%s", format_table(r).c_str());
  uint64_t mrms = 0;
  for (const auto& j : js) mrms += j.mrms;
  EXPECT_EQ(mrms, 0u) << "tau = " << tau << " s must leave the loop without MRMs, as the model is";
  return r;
}

void expect_inside(const Report& r, const char* what) {
  for (size_t o = 0; o < 3; ++o)
    EXPECT_TRUE(r.objectives[o].inside) << what << ": " << kObjectives[o] << ": prediction " << r.prediction.value[o]
                                        << " outside [" << r.objectives[o].measured.lo << ", "
                                        << r.objectives[o].measured.hi << "]";
}

ControllerTable shipped_table(const std::string& name) {
  return load_table_file(std::string(SAFESCAD_DEPLOY_DIR) + "/controllers/" + name).value_or_throw();
}

// The per-driver perception-aware prediction of K dnn journeys of T with `table` (see (f)):
// the report paired journey by journey with each journey's own driver model, and the same
// predictions paired with the next journey's driver (`wrong`).
struct PerDriver {
  Report own, wrong;
};
PerDriver per_driver_report(const ControllerTable& table, const std::string& config_dir, double tau = 600,
                            const CalibrationSettings& cs = CalibrationSettings{}) {
  const double T = kDnnJourneyS;
  const int k = kDnnJourneys;
  const synth::Spec spec = default_spec();
  PerDriver out{loop_report(table, "dnn", spec, T, k, kPerObjective, tau, config_dir), {}};
  LoopSetup s = load_loop_setup(config_dir, "dnn", table, T, 100);
  const synth::Spec model = with_planning_rate(spec, loop_planning_rate(s.delays));
  const std::vector<DriverCalibration> cal = calibrate_drivers(s, spec, 1, k, cs, 2);
  std::vector<Prediction> own(cal.size()), shifted(cal.size());
  for (size_t i = 0; i < cal.size(); ++i) {
    synth::Spec m = model;
    m.perception = cal[i].model;
    own[i] = predict(m, table, T);
  }
  for (size_t i = 0; i < cal.size(); ++i) shifted[i] = own[(i + 1) % cal.size()];
  out.wrong = out.own;
  set_paired(out.wrong, shifted, "each journey with the next journey's driver");
  set_paired(out.own, own,
             !cs.step ? "per-driver hold models"
                      : (cs.measured_step_fraction ? "per-driver mixed models" : "per-driver step models"));
  std::printf("%s", format_table(out.own).c_str());
  std::printf("nuisance sd: measured %.2f, paired with the own driver %.2f, with the next journey's driver %.2f\n",
              out.own.objectives[0].measured.stddev, out.own.paired->difference[0].stddev,
              out.wrong.paired->difference[0].stddev);
  return out;
}
}  // namespace

// (d) Perception-aware prediction against the rules analyser's journeys: the default
// controller on the spec with deploy/spec/rules-lag-perception.json (identity matrix,
// on_change = hold, detection lag 2.5 s) lies inside the measured intervals, each at
// 1 - 0.01/3 (Bonferroni: family-wise false alarm <= 1 % per independent seed set for a
// correct model; deterministic seeds, so a failure repeats). The perfect-perception
// prediction is printed beside it (docs/validation.md: outside on nuisance at 99 %).
TEST(Validation, RulesLagPerceptionPredictionInsideTheRulesJourneys) {
  const double T = 14400;
  synth::Spec spec = default_spec();
  spec.perception =
      synth::load_perception_file(std::string(SAFESCAD_DEPLOY_DIR) + "/spec/rules-lag-perception.json", spec);
  const Report r = loop_report(default_table(), "rules", spec, T, kRulesJourneys, kPerObjective);
  expect_inside(r, "rules-lag-perception");
  const Prediction perfect =
      predict(with_planning_rate(default_spec(), r.prediction.planning_rate), default_table(), T);
  std::printf("perfect-perception prediction: nuisance %.3f, progress %.4f km, risk %.2f\n", perfect.value[0],
              perfect.value[1], perfect.value[2]);
  EXPECT_LT(r.confusion.accuracy(), 1.0) << "the rules analyser is imperfect in the loop";
}

// (e) The oracle prediction lies inside for the two further controllers of the default
// instance's Pareto front (deploy/controllers/front-*.json, loaded through the normal table
// file path). Same design and false-alarm rate as (a): 1 % family-wise per controller.
// The low-nuisance controller leaves an inattentive driver unalerted at reduced speed (I
// exit 1/200 /s: 5 % of its episodes outlast execute's maximum tau of 600 s, 0.25 MRMs per
// 4 h journey), so its model's loop is simulated with tau = T: no MRM can happen.
TEST(Validation, OraclePredictionInsideForTheLowNuisanceFrontController) {
  const ControllerTable t = shipped_table("front-low-nuisance.json");
  const Report r =
      loop_report(t, "oracle", default_spec(), kFrontJourneyS, kFrontJourneys, kPerObjective, kFrontJourneyS);
  expect_inside(r, t.id.c_str());
}

TEST(Validation, OraclePredictionInsideForTheLowRiskFrontController) {
  const ControllerTable t = shipped_table("front-low-risk.json");
  const Report r = loop_report(t, "oracle", default_spec(), kFrontJourneyS, kFrontJourneys, kPerObjective);
  expect_inside(r, t.id.c_str());
}

// (f) dnn analyser: the per-driver perception-aware prediction (driver_perception.hpp,
// `safescad-validate --perception per-driver`). Each journey's driver is calibrated on its
// own scripted drive (same traits as the journey's, independent noise), the journey is
// predicted with that driver's hold model, and per objective the paired differences
// measured - predicted must have 0 inside their interval at 1 - 0.01/3 (Bonferroni, as in
// (a): family-wise false alarm <= 1 % for a correct model; fixed seeds, so a failure
// repeats). That the per-driver models carry the driver, not just the population average,
// is checked too: the paired differences' spread is well below the spread of the measured
// values themselves, and below what the same predictions give when each journey is paired
// with the next journey's driver.
class DnnPerDriver : public ::testing::TestWithParam<const char*> {};

// The shipped dnn (takeover-v3, with the per-driver baseline), for each shipped controller,
// with each driver's mixed model (`--calibration-model mixed`): the report steps A -> S -> I
// in the driver's own share of two-level changes. The hold model (one catch-up per change)
// is not enough for takeover-v3: its window passes a sudden A -> I through S, and the
// low-nuisance controller alerts an I driver only when it meets I straight from A (from S
// it only slows down). With the hold model that controller was predicted nuisance 9.9
// against a measured 0.55 and risk 559 against 769, both outside (mixed: 1.29 and 673).
TEST_P(DnnPerDriver, PredictionInsideJourneyByJourney) {
  const ControllerTable t = std::string(GetParam()) == "default" ? default_table() : shipped_table(GetParam());
  CalibrationSettings mixed;
  mixed.step = true;
  mixed.measured_step_fraction = true;
  // (the low-nuisance controller leaves an inattentive driver unalerted: tau = T rules its
  // MRMs out, as for the oracle above)
  const PerDriver r =
      per_driver_report(t, "", t.id.find("low-nuisance") != std::string::npos ? kDnnJourneyS : 600, mixed);
  expect_inside(r.own, (t.id + ", dnn, per-driver perception").c_str());
  // takeover-v3 reads drivers alike: each driver's own model predicts the journey no better
  // and no worse than the next driver's (the spread left is the controller's own; compare
  // takeover-v2 below, whose misreading differs from driver to driver).
  const double own_sd = r.own.paired->difference[0].stddev, wrong_sd = r.wrong.paired->difference[0].stddev;
  EXPECT_NEAR(own_sd, wrong_sd, 0.05 * wrong_sd);
}
INSTANTIATE_TEST_SUITE_P(ShippedControllers, DnnPerDriver,
                         ::testing::Values("default", "front-low-nuisance.json", "front-low-risk.json"),
                         [](const auto& i) {
                           std::string n = i.param;
                           n = n.substr(0, n.find('.'));
                           for (auto& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

// That the per-driver models carry the driver, not just the population average: with the
// earlier takeover-v2 (no baseline), which misreads some drivers' traits, the paired
// differences' spread is well below the spread of the measured values themselves, and below
// what the same predictions give when each journey is paired with the next journey's driver.
TEST(Validation, DnnPerDriverModelsCarryADriverMisreadByTheModel) {
  const std::string dir = ::testing::TempDir() + "safescad-validation-v2-" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  std::ifstream in(std::string(SAFESCAD_DEPLOY_DIR) + "/config/analyse.toml");
  std::string toml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (size_t at; (at = toml.find("takeover-v3")) != std::string::npos;) toml.replace(at, 11, "takeover-v2");
  std::ofstream(dir + "/analyse.toml") << toml;
  const PerDriver r = per_driver_report(default_table(), dir);
  expect_inside(r.own, "takeover-v2, per-driver perception");
  const double measured_sd = r.own.objectives[0].measured.stddev, paired_sd = r.own.paired->difference[0].stddev,
               wrong_sd = r.wrong.paired->difference[0].stddev;
  EXPECT_LT(paired_sd, 0.6 * measured_sd) << "the per-driver predictions must explain the journeys' nuisance";
  EXPECT_LT(paired_sd, 0.6 * wrong_sd) << "the driver's own model must beat another driver's";
  std::filesystem::remove_all(dir);
}
