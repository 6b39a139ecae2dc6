// safescad-validate: closed-loop validation (docs/validation.md). Runs K simulated journeys
// of the loop with a controller and reports, per objective, the mean and a confidence
// interval of the per-journey values beside the synthesiser's exact prediction for the same
// controller and spec: a table on stdout, optionally JSON and an SVG picture.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <optional>

#include <CLI/CLI.hpp>

#include "safescad/controller_table.hpp"
#include "safescad/dashboard/report.hpp"
#include "safescad/result.hpp"
#include "safescad/synth/population.hpp"
#include "safescad/synth/spec.hpp"
#include "safescad/validate/dds_runner.hpp"
#include "safescad/validate/driver_perception.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/prediction.hpp"
#include "safescad/validate/report.hpp"
#include "safescad/validate/tail.hpp"

namespace fs = std::filesystem;
using namespace safescad;
using namespace safescad::validation;

namespace {
struct Options {
  std::string controller;
  int journeys = 100;
  std::string analyser = "oracle";
  double journey_s = 0;  // 0: the spec's journey length
  uint64_t seed = 1;
  std::string mode = "in-process";
  std::string spec;
  std::string config_dir;
  double confidence = 0.99;
  int threads = 2;
  double time_scale = 100;
  double hop_s = -1;  // in-process: journey s per hop; -1: from the time scale
  std::string json_path, svg_path, confusion_path;
  std::string report_path;  // self-contained HTML: measured against predicted (docs/dashboard.md)
  std::string bin_dir, log_dir;
  int parallel = 1;
  int domain = -1;
  int rerun_stalled = 0;
  double startup_s = 1.5;
  double takeover_s = 0;  // 0: the configured tau
  std::string planning_rate = "spec";
  std::string perception;           // perception model / confusion counts for a perception-aware prediction
  double redraw_rate = -1;          // -1: the file's
  CalibrationSettings calibration;  // --perception per-driver
  std::string calibration_model = "hold";
  std::string calibration_out;  // directory for the per-driver models
  std::string population;       // synth population file: journey i's driver is member i mod M
  bool mrm = false;             // --mrm: predict with the MRM model at the run's take-over window
  int mrm_phases = 0;           // 0: not given (synth::kDefaultMrmPhases)
  bool check = false;
  bool quiet = false;
};

std::string self_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

/// The shipped default instance: the source tree's (a build) or the installed copy.
std::string default_spec() {
  const std::string src = synth::default_spec_path();
  if (fs::exists(src)) return src;
  const std::string installed = self_dir() + "/../share/safescad/spec/default-instance.toml";
  if (fs::exists(installed)) return installed;
  throw StartupError("the default spec is neither at " + src + " nor at " + installed + " (use --spec FILE)");
}

void write_file(const std::string& path, const std::string& text, const char* what) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
  if (!out) throw StartupError(std::string("cannot write the ") + what + " to " + path);
}

int run(const Options& o) {
  // Before any journey runs: a report that could not be written is refused now.
  if (!o.report_path.empty()) dashboard::check_report_path(o.report_path).value_or_throw();
  ControllerTable table = default_table();
  if (!o.controller.empty()) table = load_table_file(o.controller).value_or_throw();
  const std::string spec_path = o.spec.empty() ? default_spec() : o.spec;
  synth::Spec spec = synth::load_spec_file(spec_path);
  const bool per_driver = o.perception == "per-driver";
  if (!per_driver && o.calibration_model != "hold")
    throw StartupError("--calibration-model needs --perception per-driver");
  if (!per_driver && !o.calibration_out.empty()) throw StartupError("--calibration-out needs --perception per-driver");
  if (!o.calibration_out.empty() && !fs::is_directory(o.calibration_out))
    throw StartupError("--calibration-out " + o.calibration_out + " is not a directory");
  if (per_driver && o.redraw_rate >= 0)
    throw StartupError("--redraw-rate: --perception per-driver measures each driver's own lag");
  if (!o.perception.empty() && !per_driver && !fs::is_regular_file(o.perception))
    throw StartupError("--perception " + o.perception + ": no such file (or use --perception per-driver)");
  if (!o.perception.empty() && !per_driver)
    spec.perception = synth::load_perception_file(
        o.perception, spec, o.redraw_rate >= 0 ? std::optional<double>(o.redraw_rate) : std::nullopt);
  else if (o.redraw_rate >= 0)
    throw StartupError("--redraw-rate needs --perception FILE");
  const double T = o.journey_s > 0 ? o.journey_s : spec.journey_length.value;
  if (o.mode == "dds" && o.takeover_s > 600) {
    char v[32];
    std::snprintf(v, sizeof v, "%g", o.takeover_s);
    throw StartupError(std::string("--takeover-window ") + v +
                       ": the dds mode's execute stage accepts at most 600 s (execute.toml takeover_window_s)");
  }
  if (!o.config_dir.empty() && !fs::is_directory(o.config_dir))
    throw StartupError("--config-dir " + o.config_dir + " is not a directory");
  if (!table.spec_id.empty() && table.spec_id != spec.id && !o.quiet)
    std::fprintf(stderr,
                 "safescad-validate: warning: controller '%s' was synthesised for spec '%s', predicting with '%s'\n",
                 table.id.c_str(), table.spec_id.c_str(), spec.id.c_str());

  // The loop's instance (what the stage libraries simulate, from the same configuration
  // the processes would read) must be the spec's, or the comparison means nothing.
  LoopSetup setup = load_loop_setup(o.config_dir, o.analyser, table, T, o.time_scale);
  if (o.hop_s >= 0) setup.delays = LoopDelays::uniform(o.hop_s);
  if (o.takeover_s > 0) setup.execute.takeover_window_s = o.takeover_s;
  // --mrm: the design space with execute's take-over window at this run's tau and its
  // minimum-risk manoeuvre (docs/synthesis.md); every prediction below then includes MRMs.
  if (o.mrm_phases && !o.mrm) throw StartupError("--mrm-phases " + std::to_string(o.mrm_phases) + ": needs --mrm");
  if (o.mrm)
    spec = with_mrm(spec, setup.execute.takeover_window_s, o.mrm_phases ? o.mrm_phases : synth::kDefaultMrmPhases);
  // --population: journey i's driver is member i mod M, each journey predicted with its
  // member's spec (a paired comparison, as per-driver perception).
  std::optional<synth::Population> population;
  std::vector<monitor::DriverRates> member_rates;
  if (!o.population.empty()) {
    if (per_driver) throw StartupError("--population: not with --perception per-driver");
    if (o.mode != "in-process")
      throw StartupError("--population: only --mode in-process (the dds stages read one monitor.toml)");
    try {
      population = synth::load_population(o.population, spec);
      for (const auto& m : population->members) member_rates.push_back(driver_rates_of(m.spec));
    } catch (const std::exception& e) {
      throw StartupError(std::string("--population: ") + e.what());
    }
  }
  const std::vector<std::string> mismatches = instance_mismatches(spec, setup);
  const Prediction spec_pred = predict(spec, table, T);
  std::optional<Prediction> matched;
  double mu = spec.planning_rate.value;
  if (o.planning_rate != "spec") {
    if (o.planning_rate == "loop") {
      mu = loop_planning_rate(setup.delays);
    } else {
      try {
        size_t used = 0;
        mu = std::stod(o.planning_rate, &used);
        if (used != o.planning_rate.size()) throw std::invalid_argument("trailing characters");
      } catch (const std::exception&) {
        throw StartupError("--planning-rate '" + o.planning_rate + "' is not spec, loop or a rate in 1/s");
      }
      if (!(mu > 0 && mu <= 1e6)) throw StartupError("--planning-rate " + o.planning_rate + " must be in (0, 1e6] /s");
    }
    matched = predict(with_planning_rate(spec, mu), table, T);
  }
  const Prediction pred = matched ? *matched : spec_pred;

  ReportInfo info;
  info.mode = o.mode;
  info.controller = table.id + " v" + std::to_string(table.version);
  info.controller_file = o.controller;
  info.spec_file = spec_path;
  info.analyser = setup.analyse.analyser;
  info.first_seed = o.seed;
  info.time_scale = o.time_scale;
  info.takeover_window_s = setup.execute.takeover_window_s;
  info.perception = o.perception;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<JourneyResult> js;
  const bool tty = isatty(STDERR_FILENO) && !o.quiet;
  if (o.mode == "in-process") {
    info.threads = o.threads;
    js = run_journeys(setup, o.journeys, o.seed, o.threads, member_rates);
  } else {
    DdsOptions d;
    d.bin_dir = o.bin_dir.empty() ? self_dir() : o.bin_dir;
    d.config_dir = o.config_dir;
    d.controller_file = o.controller;
    d.analyser = setup.analyse.analyser;
    d.journey_s = T;
    d.time_scale = o.time_scale;
    d.startup_s = o.startup_s;
    d.parallel = o.parallel;
    d.first_domain = o.domain;
    d.work_dir = o.log_dir;
    d.keep_logs = !o.log_dir.empty();
    d.speeds = table.dims.speeds;
    d.takeover_window_s = o.takeover_s;
    d.rerun_stalled = o.rerun_stalled;
    info.threads = o.parallel;
    if (!o.quiet)
      std::fprintf(stderr, "safescad-validate: %d DDS journeys of %g s at %gx (about %.0f s each, %d at a time)\n",
                   o.journeys, T, o.time_scale, T / o.time_scale + o.startup_s, o.parallel);
    js = run_dds_journeys(d, o.journeys, o.seed, [&](int done, int total) {
      if (tty) std::fprintf(stderr, "\r  journey %d / %d", done, total);
      if (tty && done == total) std::fprintf(stderr, "\n");
    });
    // Stalls are fail-safe actions the model does not predict: say so beside the numbers.
    const auto stalled = std::count_if(js.begin(), js.end(), [](const JourneyResult& r) { return r.host_stalls > 0; });
    const auto reruns =
        std::accumulate(js.begin(), js.end(), 0L, [](long a, const JourneyResult& r) { return a + r.runs - 1; });
    if (!o.quiet && (stalled > 0 || reruns > 0))
      std::fprintf(stderr,
                   "safescad-validate: %ld journey(s) re-run, %ld still with a host stall (a stage's upstream late "
                   "beyond its deadline mid-journey: the machine, not the loop; per_journey.host_stalls)\n",
                   reruns, static_cast<long>(stalled));
  }
  info.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Report rep = make_report(info, pred, std::move(js), o.confidence, mismatches);
  if (matched) rep.spec_prediction = spec_pred;
  if (!o.confusion_path.empty()) {
    if (rep.confusion.total() == 0)
      throw StartupError(
          "--confusion: no classifications were observed (the dds mode does not observe them; use "
          "--mode in-process)");
    write_file(o.confusion_path,
               rep.confusion
                       .to_json({{"analyser", info.analyser},
                                 {"journeys", rep.journeys.size()},
                                 {"journey_s", T},
                                 {"first_seed", o.seed},
                                 {"controller", info.controller}})
                       .dump(2) +
                   "\n",
               "confusion matrix");
  }
  if (population) {
    const size_t M = population->members.size();
    std::vector<Prediction> member_pred(M);
    for (size_t j = 0; j < M; ++j)
      member_pred[j] = predict(with_planning_rate(population->members[j].spec, mu), table, T);
    std::vector<Prediction> preds;
    nlohmann::json models = nlohmann::json::array();
    for (size_t i = 0; i < rep.journeys.size(); ++i) {
      preds.push_back(member_pred[i % M]);
      models.push_back(population->members[i % M].name);
    }
    set_paired(rep, preds,
               "population " + o.population + ": journey i's driver is member i mod " + std::to_string(M) +
                   ", predicted with that member's rates",
               std::move(models));
    rep.prediction.spec_id = spec.id + " with the drivers of " + o.population;
    if (!o.quiet) std::printf("%s", format_table(rep).c_str());
  } else if (per_driver) {
    // Each journey's driver on its own calibration drive, then its own exact prediction.
    const auto c0 = std::chrono::steady_clock::now();
    CalibrationSettings cs = o.calibration;
    cs.step = o.calibration_model != "hold";
    cs.measured_step_fraction = o.calibration_model == "mixed";
    const std::vector<DriverCalibration> cal = calibrate_drivers(setup, spec, o.seed, o.journeys, cs, o.threads);
    const synth::Spec model_spec = with_planning_rate(spec, mu);
    std::vector<Prediction> preds(cal.size());
    nlohmann::json models = nlohmann::json::array();
    for (size_t i = 0; i < cal.size(); ++i) {
      synth::Spec s = model_spec;
      s.perception = cal[i].model;
      preds[i] = predict(s, table, T);
      models.push_back(cal[i].to_json());
      // Each driver's model as a perception file: safescad-synth search --confusion FILE
      // synthesises a controller for that driver.
      if (!o.calibration_out.empty())
        write_file(o.calibration_out + "/driver-" + std::to_string(cal[i].seed) + ".json",
                   synth::perception_to_json(cal[i].model, spec), "driver's perception model");
    }
    char how[160];
    std::snprintf(how, sizeof how, "per-driver %s models, %d x A S I S A I A with %g s segments per speed, %.1f s",
                  o.calibration_model.c_str(), o.calibration.rounds, o.calibration.segment_s,
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count());
    set_paired(rep, preds, how, std::move(models));
    if (!o.quiet) std::printf("%s", format_table(rep).c_str());
  } else if (!o.quiet) {
    std::printf("%s", format_table(rep).c_str());
  }
  nlohmann::json report_json = to_json(rep);
  if (population)
    report_json["population"] = {
        {"source", o.population}, {"description", population->description}, {"members", population->members.size()}};
  if (pred.mrms) {  // --mrm: MRMs per journey, predicted vs measured
    // --population: the mean of the journeys' own predictions (set_paired).
    const MrmComparison mc = compare_mrms(population ? rep.prediction : pred, rep.journeys, o.confidence);
    if (!o.quiet) std::printf("%s", mc.line().c_str());
    report_json["mrm"] = mc.to_json();
  }
  if (rep.confusion.total() > 0) {  // in-process: the per-driver tail (docs/dnn.md)
    const TailMetrics tm = tail_metrics(rep.journeys);
    if (!o.quiet) std::printf("%s", tm.line().c_str());
    report_json["tail"] = tm.to_json();
  }
  if (!o.json_path.empty()) write_file(o.json_path, report_json.dump(2) + "\n", "JSON report");
  if (!o.svg_path.empty()) write_file(o.svg_path, to_svg(rep), "SVG picture");
  if (!o.report_path.empty()) {
    if (auto w = dashboard::write_report(o.report_path, dashboard::validation_report_html(report_json)); !w)
      throw StartupError(w.error().message);
    if (!o.quiet) std::printf("report written to %s\n", o.report_path.c_str());
  }
  if (o.check && !rep.all_inside()) {
    std::fprintf(stderr,
                 "safescad-validate: the prediction is outside the measured interval for at least one objective\n");
    return 3;
  }
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "safescad-validate: closed-loop validation. Runs K simulated journeys of the Safe-SCAD loop with a "
      "controller and reports per objective (nuisance, progress, risk) the mean and a confidence interval of "
      "the per-journey values beside the synthesiser's exact prediction R{x}[C<=T] for the same controller "
      "and spec (docs/validation.md)."};
  app.add_option("--controller", o.controller, "controller table file (default: the built-in default table)")
      ->check(CLI::ExistingFile);
  app.add_option("--journeys,-k", o.journeys, "number of journeys K (default 100)")->check(CLI::Range(2, 10000000));
  app.add_option("--analyser", o.analyser, "analyser: oracle (default), rules or dnn");
  app.add_option("--journey", o.journey_s,
                 "journey length T in seconds (default: the spec's, 14400 for the default instance)")
      ->check(CLI::Range(1.0, 1e7));
  app.add_option("--seed", o.seed, "seed of the first journey; journey i has seed + i (default 1)");
  app.add_option("--mode", o.mode,
                 "in-process (default: the stage libraries in a discrete-event simulation, fast) or dds (the four "
                 "stage processes over loopback DDS, accelerated)")
      ->check(CLI::IsMember({"in-process", "dds"}));
  app.add_option("--spec", o.spec,
                 "problem spec the prediction is computed from (default: the shipped default instance)")
      ->check(CLI::ExistingFile);
  app.add_option("--config-dir", o.config_dir,
                 "stage configuration (monitor.toml, analyse.toml, plan.toml, execute.toml; a missing file means that "
                 "stage's defaults) used by both modes");
  app.add_option("--confidence", o.confidence, "two-sided confidence level of each interval (default 0.99)")
      ->check(CLI::Range(0.5, 0.999999));
  app.add_option("--threads", o.threads, "in-process: worker threads (default 2)")->check(CLI::Range(1, 256));
  app.add_option("--time-scale", o.time_scale,
                 "dds: journey time runs this many times faster than real time; in-process: the time scale whose "
                 "message latency and real-time floors are modelled (default 100)")
      ->check(CLI::Range(0.01, 10000.0));
  app.add_option("--hop-delay", o.hop_s, "in-process: journey seconds per message hop (default: 75 us x time scale)")
      ->check(CLI::Range(0.0, 60.0));
  app.add_option("--json", o.json_path, "write the report as JSON to this file");
  app.add_option("--svg", o.svg_path, "write the picture (prediction vs measured, with intervals) to this SVG file");
  app.add_option("--report", o.report_path,
                 "write a self-contained HTML report (measured against predicted per objective with the intervals, "
                 "the per-journey distribution) to this file");
  app.add_option("--confusion", o.confusion_path,
                 "in-process: write the analyser's confusion matrix (JSON) to this file");
  app.add_option("--population", o.population,
                 "in-process: a population of drivers (safescad-synth population file): journey i's driver has member "
                 "i mod M's rates and is predicted with them (paired comparison; docs/validation.md)")
      ->check(CLI::ExistingFile);
  app.add_option("--bin-dir", o.bin_dir, "dds: where the stage executables are (default: next to safescad-validate)");
  app.add_option("--log-dir", o.log_dir,
                 "dds: keep the stages' logs and stats here (default: a temporary directory, removed)");
  app.add_option("--parallel", o.parallel, "dds: loops run at the same time, each on its own domain (default 1)")
      ->check(CLI::Range(1, 16));
  app.add_option("--domain", o.domain, "dds: first DDS domain id (default: derived from the process id)")
      ->check(CLI::Range(0, 230));
  app.add_option("--startup", o.startup_s, "dds: real seconds for discovery before each journey (default 1.5)")
      ->check(CLI::Range(0.0, 60.0));
  app.add_option("--rerun-stalled", o.rerun_stalled,
                 "dds: run a journey again (same seed, up to N more times) when the host stalled a stage mid-journey "
                 "(the analyser's input or the planner's classifications late by more than the deadline; default 0)")
      ->check(CLI::Range(0, 10));
  app.add_option("--takeover-window", o.takeover_s,
                 "take-over window tau in seconds for both modes (default: execute.toml's, 15 s). Without --mrm the "
                 "design space has no minimum-risk manoeuvre: 600 (the execute stage's maximum, the most the dds mode "
                 "accepts) validates the model itself; in-process, a tau >= the journey length rules MRMs out "
                 "for controllers that leave an inattentive driver unalerted")
      ->check(CLI::Range(0.1, 1e6));
  app.add_flag("--mrm", o.mrm,
               "predict with the MRM-aware design space at the run's take-over window (execute's timer and "
               "minimum-risk manoeuvre in the chain; the risk compared is then without the per-MRM impulse, and MRMs "
               "per journey are compared too). Default: the spec's design space without MRMs");
  app.add_option("--mrm-phases", o.mrm_phases,
                 "with --mrm: Erlang phases approximating the deterministic window (default 30)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--planning-rate", o.planning_rate,
                 "model the prediction is computed from: spec (default: the spec's planning rate mu), loop (mu = 1 / "
                 "the loop's sample-to-command latency, the model of the loop as built) or a rate in 1/s");
  app.add_option("--perception", o.perception,
                 "perception-aware prediction: the spec with this analyser model (safescad-perception file, or the "
                 "safescad-confusion counts --confusion writes; docs/synthesis.md), or per-driver: each journey's "
                 "driver calibrated on its own scripted drive and its journey predicted with that model, compared "
                 "journey by journey");
  app.add_option(
         "--calibration-segment", o.calibration.segment_s,
         "with --perception per-driver: journey seconds per level of each driver's calibration drive (default 60)")
      ->check(CLI::Range(1.0, 36000.0));
  app.add_option("--calibration-model", o.calibration_model,
                 "with --perception per-driver: hold (default: one catch-up per change), step (the report moves one "
                 "level per step, A -> S -> I, rate per true level) or mixed (step, with the driver's own fraction of "
                 "two-level changes that pass the level between; the rest jump)")
      ->check(CLI::IsMember({"hold", "step", "mixed"}));
  app.add_option(
      "--calibration-out", o.calibration_out,
      "with --perception per-driver: write each driver's model to DIR/driver-SEED.json (a safescad-perception "
      "file for safescad-synth --confusion)");
  app.add_option(
         "--calibration-rounds", o.calibration.rounds,
         "with --perception per-driver: times the calibration script A S I S A I A is driven per speed (default 4)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--redraw-rate", o.redraw_rate,
                 "with --perception: rate (1/s) at which the reported level is redrawn while the true level stays")
      ->check(CLI::Range(0.0, 1e6));
  app.add_flag("--check", o.check, "exit with code 3 unless the prediction lies inside every interval");
  app.add_flag("--quiet", o.quiet, "print nothing but errors");
  CLI11_PARSE(app, argc, argv);
  try {
    return run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-validate: %s\n", e.what());
    return 1;
  }
}
