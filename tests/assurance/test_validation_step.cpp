// Closed-loop validation of the rules analyser's stepwise perception model
// (deploy/spec/rules-step-perception.json, docs/validation.md "Three controllers of the front"):
// the report catches up one level per step (A -> I is published A -> S -> I), each step at
// the rate safescad-analyse-eval measured per speed and true level on scripted drives, so the
// model is fitted without the validation journeys. Its prediction must lie inside the rules
// journeys' intervals for the three shipped controllers (deploy/controllers/*.json).
//
// Start-up: before its 3 s window holds enough samples the rules analyser publishes UNKNOWN.
// The planner holds it for its start-up grace (plan.toml startup_grace_s) and decides on the
// first known level, so the loop starts in (A, reported A, combination 0) like the chain; the
// constant start-up offset earlier versions added to the prediction is gone.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "safescad/plan/controller.hpp"
#include "safescad/synth/spec.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/prediction.hpp"
#include "safescad/validate/report.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
// Family-wise error 1 % over the three objectives (Bonferroni): each interval at 1 - 0.01/3.
constexpr double kFamilyAlpha = 0.01;
constexpr double kPerObjective = 1 - kFamilyAlpha / 3;
constexpr const char* kModel = "spec/rules-step-perception.json";
// Rules journeys of the spec's T (4 h), seeds 1..kJourneys: ~12 s per controller on 2 cores.
constexpr double kJourneyS = 14400;
constexpr int kJourneys = 50;

std::string deploy_path(const std::string& rel) { return std::string(SAFESCAD_DEPLOY_DIR) + "/" + rel; }

synth::Spec default_spec() { return synth::load_spec_file(synth::default_spec_path()); }

synth::Spec step_spec() {
  synth::Spec spec = default_spec();
  spec.perception = synth::load_perception_file(deploy_path(kModel), spec);
  return spec;
}

ControllerTable shipped_table(const std::string& name) {
  return load_table_file(deploy_path("controllers/" + name)).value_or_throw();
}

/// The start-up time the model file records (mean over the tool's drives at nominal speed).
double startup_seconds() {
  std::ifstream in(deploy_path(kModel));
  const nlohmann::json j = nlohmann::json::parse(in);
  return j.at("measurement").at("nominal").at("startup_first_known").at("mean_s").get<double>();
}

/// Rules journeys of `table` against the step model's prediction, each interval at
/// kPerObjective; no MRM may happen (tau as given).
Report step_report(const ControllerTable& table, double T, int k, double tau) {
  const synth::Spec spec = step_spec();
  LoopSetup s = load_loop_setup("", "rules", table, T, 100);
  s.execute.takeover_window_s = tau;
  EXPECT_TRUE(instance_mismatches(spec, s).empty());
  Prediction p = predict(with_planning_rate(spec, loop_planning_rate(s.delays)), table, T);
  std::printf("%s: step model %.4f / %.5f / %.3f\n", table.id.c_str(), p.value[0], p.value[1], p.value[2]);
  const auto js = run_journeys(s, k, 1, 2);
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "rules";
  info.controller = table.id;
  info.takeover_window_s = tau;
  info.threads = 2;
  info.perception = deploy_path(kModel);
  Report r = make_report(info, p, js, kPerObjective);
  std::printf("%s", format_table(r).c_str());
  uint64_t mrms = 0;
  for (const auto& j : js) mrms += j.mrms;
  EXPECT_EQ(mrms, 0u) << "tau = " << tau << " s must leave the loop without MRMs, as the model is";
  EXPECT_LT(r.confusion.accuracy(), 1.0) << "the rules analyser is imperfect in the loop";
  return r;
}

void expect_inside(const Report& r, const std::string& what) {
  for (size_t o = 0; o < 3; ++o)
    EXPECT_TRUE(r.objectives[o].inside) << what << ": " << kObjectives[o] << ": prediction " << r.prediction.value[o]
                                        << " outside [" << r.objectives[o].measured.lo << ", "
                                        << r.objectives[o].measured.hi << "]";
}
}  // namespace

namespace {
/// Right in steady state (rules at the default noise, docs/analyse.md): every diagonal >= 0.99.
void expect_nearly_perfect(const synth::Perception& p, int n, int q) {
  for (int v = 0; v < q; ++v)
    for (int l = 0; l < n; ++l) EXPECT_GE(p.probability(n, v, l, l), 0.99) << "speed " << v << " level " << l;
}
}  // namespace

// The shipped file is a step model of the rules analyser whose rates are its provenance's.
TEST(ValidationStep, ShippedModelIsAStepModelOfTheRulesAnalyser) {
  const synth::Spec spec = step_spec();
  ASSERT_TRUE(spec.perception.has_value());
  expect_nearly_perfect(*spec.perception, spec.dims.levels, spec.dims.speeds);
  std::ifstream in(deploy_path(kModel));
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("on_change"), "step");
  EXPECT_EQ(j.at("analyser"), "rules");
  EXPECT_NE(j.at("measurement").at("tool").get<std::string>().find("--on-change step"), std::string::npos);
  EXPECT_TRUE(spec.perception->step_on_change);
  // Each rate is what its provenance says: steps towards the level / their total time.
  for (int v = 0; v < spec.dims.speeds; ++v) {
    const nlohmann::json& lags = j.at("measurement").at(spec.speed_names[static_cast<size_t>(v)]).at("per_step_lags");
    for (int l = 0; l < spec.dims.levels; ++l) {
      const nlohmann::json& e = lags.at(spec.level_names[static_cast<size_t>(l)]);
      const double kappa = e.at("steps").get<double>() / e.at("step_time_s").get<double>();
      EXPECT_NEAR(spec.perception->redraw_rate(spec.dims.levels, v, l), kappa, 1e-12 * kappa) << v << " " << l;
    }
  }
  const double d = startup_seconds();
  EXPECT_GT(d, 0.5);
  EXPECT_LT(d, 3.0);  // within the window's length
  // The planner's start-up grace covers the analyser's start, so no start-up alert is given.
  EXPECT_LT(d, plan::ControllerConfig{}.startup_grace_s);
}

namespace {
struct ToolRun {
  int rc = -1;
  std::string out;
};
ToolRun run_tool(const std::string& cmd) {
  ToolRun r;
  FILE* f = popen((cmd + " 2>&1").c_str(), "r");
  if (!f) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) r.out.append(buf, n);
  const int st = pclose(f);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

/// The printed kappa per speed section ("== speed NAME"): per true level A, S, I, then pooled.
std::map<std::string, std::vector<double>> printed_kappas(const std::string& out) {
  std::map<std::string, std::vector<double>> k;
  const std::regex speed(R"(^== speed (\S+),)"), kappa(R"(kappa ([0-9.]+) /s$)");
  std::istringstream in(out);
  std::string line, cur;
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_search(line, m, speed))
      cur = m[1];
    else if (!cur.empty() && std::regex_search(line, m, kappa))
      k[cur].push_back(std::stod(m[1]));
  }
  return k;
}
}  // namespace

// safescad-analyse-eval --on-change step writes a step model the synth library loads, whose
// redraw rates are the per-level (or, --step-rates speed, pooled) kappas it printed.
TEST(ValidationStep, AnalyseEvalStepOutputIsLoadableAndCarriesThePrintedRates) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("safescad-step-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string eval =
      std::string(SAFESCAD_BIN_DIR) + "/safescad-analyse-eval --analyser rules --drivers 3 --speeds-kmh 60 30";
  const synth::Spec spec = default_spec();
  for (const char* rates : {"level", "speed"}) {
    const std::string file = (dir / (std::string("p-") + rates + ".json")).string();
    const ToolRun r = run_tool(eval + " --on-change step --step-rates " + rates + " --perception-out " + file);
    ASSERT_EQ(r.rc, 0) << r.out;
    const auto printed = printed_kappas(r.out);
    ASSERT_EQ(printed.size(), 2u) << r.out;
    const synth::Perception p = synth::load_perception_file(file, spec);
    EXPECT_TRUE(p.step_on_change);
    expect_nearly_perfect(p, spec.dims.levels, spec.dims.speeds);
    for (int v = 0; v < spec.dims.speeds; ++v) {
      const std::vector<double>& k = printed.at(spec.speed_names[static_cast<size_t>(v)]);
      ASSERT_EQ(k.size(), 4u) << r.out;  // A, S, I, pooled
      for (int l = 0; l < spec.dims.levels; ++l) {
        const double expect = std::string(rates) == "level" ? k[static_cast<size_t>(l)] : k[3];
        EXPECT_NEAR(p.redraw_rate(spec.dims.levels, v, l), expect, 5.01e-5)
            << rates << " speed " << v << " level " << l;
        // A step of the 3 s window: between 0.2 and 2 per second.
        EXPECT_GT(expect, 0.2);
        EXPECT_LT(expect, 2.0);
      }
    }
  }
  const ToolRun bad = run_tool(eval + " --on-change nosuch --perception-out " + (dir / "bad.json").string());
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--on-change"), std::string::npos) << bad.out;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.json"));
  std::filesystem::remove_all(dir);
}

// The low-nuisance controller (tau = T: it gets MRMs at execute's 600 s maximum, see
// docs/validation.md): the S report of an A -> I change slows the driver silently, the I report
// then meets I1 -> 1, so the acoustic alert is never given; the model predicts that (nuisance 0),
// and with the planner's start-up grace the loop gives no start-up alert either.
TEST(ValidationStep, StepModelInsideForTheLowNuisanceFrontController) {
  const ControllerTable t = shipped_table("front-low-nuisance.json");
  const Report r = step_report(t, kJourneyS, kJourneys, kJourneyS);
  expect_inside(r, t.id);
}

// The low-risk controller, inside on all three. Version 1 of this table (4,1,1,2,4,3,6,4 /
// 7,6,5,7,6,4,7,7) slowed for an I report, and the model, which keeps an A -> I change's I report
// too long (its two published steps measure 1.21 s + 1.80 s, the per-level rate of true I gives
// 3.66 s), put risk above and progress below the measured intervals; this test then bounded
// those misses. The re-chosen version 2 (docs/validation.md) alerts an S driver at 60 km/h and
// adds the second alert for an I report met there without slowing (I4 -> 6); the rules
// analyser reports every I through S, so these journeys keep 240 km: the same lag no longer
// moves progress, and the prediction must lie inside every interval.
TEST(ValidationStep, StepModelInsideForTheLowRiskFrontController) {
  const ControllerTable t = shipped_table("front-low-risk.json");
  const Report r = step_report(t, kJourneyS, kJourneys, 600);
  expect_inside(r, t.id);
}

TEST(ValidationStep, StepModelInsideForTheDefaultController) {
  const Report r = step_report(shipped_table("default.json"), kJourneyS, kJourneys, 600);
  expect_inside(r, "default");
}
