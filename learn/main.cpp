// safescad-learn: design-time tool of the `dnn` analyser (docs/dnn.md).
//   generate  synthetic labelled windows -> CSV (the recorded-data format)
//   build     CSV (or a fresh generation) -> split by driver -> train float MLP and the
//             linear baseline -> calibrate int8 -> certify a k-d partition (regions) -> model and
//             regions files, with accuracy and region statistics printed and in --report.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <fstream>
#include <cmath>
#include <limits>
#include <optional>
#include <random>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/learn/baseline.hpp"
#include "safescad/learn/data.hpp"
#include "safescad/learn/dnn_design.hpp"
#include "safescad/learn/train.hpp"

namespace {
using namespace safescad;
namespace dnn = analyse::dnn;

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

nlohmann::json acc_json(const std::array<double, 3>& a) {
  return {{"intention", a[0]}, {"time", a[1]}, {"quality", a[2]}};
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"safescad-learn: data generator, trainer, int8 quantiser and robustness verifier for the dnn analyser"};
  app.require_subcommand(1);
  learn::GeneratorSettings g;
  auto add_gen = [&](CLI::App* c) {
    c->add_option("--drivers", g.drivers, "simulated drivers")->check(CLI::Range(3, 100000));
    c->add_option("--seconds", g.seconds_per_driver, "journey seconds per driver")->check(CLI::Range(10.0, 1e6));
    c->add_option("--seed", g.seed, "generator seed");
    c->add_option("--dropout-scale", g.dropout_scale, "multiplies the signal model's dropout probabilities")
        ->check(CLI::Range(0.0, 50.0));
    c->add_option("--stop-share", g.stop_share,
                  "share of segments with set-point 0 km/h (a stop as in a minimum-risk manoeuvre; default 0)")
        ->check(CLI::Range(0.0, 1.0));
  };
  std::string out_csv;
  CLI::App* gen = app.add_subcommand("generate", "write synthetic labelled windows as CSV");
  add_gen(gen);
  gen->add_option("--out", out_csv, "CSV file")->required();

  CLI::App* build = app.add_subcommand("build", "train, quantise and verify; write the model and regions files");
  std::string data, model_out, regions_out, report_out;
  learn::TrainSettings ts;
  learn::VerifySettings vs;
  int calib_rows = 2000;
  learn::BaselineFitSettings bs;
  bs.updates = 0;  // off unless asked for
  add_gen(build);
  build->add_option("--data", data, "labelled CSV (recorded or generated); default: generate with the options above");
  build->add_option("--model-out", model_out, "model file to write")->required();
  build->add_option("--regions-out", regions_out, "regions file to write")->required();
  build->add_option("--report", report_out, "JSON file with accuracies and region statistics");
  build
      ->add_option("--baseline-updates", bs.updates,
                   "per-driver baseline calibration: windows (one per journey second) over which each driver's "
                   "personal offsets are estimated and then removed, at run time and in training (0: off, the "
                   "default; docs/dnn.md)")
      ->check(CLI::Range(0, 100000));
  build
      ->add_option("--baseline-min-ratio", bs.min_ratio,
                   "a driver feature is baseline-corrected when its between-driver sd of level residuals is at least "
                   "this times the within-driver sd (default 0.5)")
      ->check(CLI::Range(0.0, 1000.0));
  build->add_option("--hidden", ts.hidden, "hidden layer widths")->expected(0, 8);
  build->add_option("--train-seed", ts.seed, "training and split seed");
  build->add_option("--max-epochs", ts.max_epochs, "epoch limit")->check(CLI::Range(1, 10000));
  build->add_option("--patience", ts.patience, "early-stopping patience (epochs)")->check(CLI::Range(1, 1000));
  build->add_option("--version", ts.version, "model version string (<= 32 characters)");
  build->add_option("--radius", vs.radius, "certified perturbation radius (normalised units, L-inf)")
      ->check(CLI::Range(0.0, 10.0));
  build->add_option("--min-points", vs.min_points, "a verified cell holding fewer training inputs is not split")
      ->check(CLI::Range(1, 1000000));
  build->add_option("--max-depth", vs.max_depth, "depth limit of the verified partition")->check(CLI::Range(1, 200));
  build->add_option("--max-nodes", vs.max_nodes, "node budget of the verified partition")
      ->check(CLI::Range(1, 100000000));
  build
      ->add_option("--robust-eps", ts.robust_eps,
                   "IBP training: L-inf radius of the worst-case loss (normalised units; 0: plain training)")
      ->check(CLI::Range(0.0, 10.0));
  build->add_option("--robust-weight", ts.robust_weight, "IBP training: weight of the worst-case loss after the ramp")
      ->check(CLI::Range(0.0, 1.0));
  build
      ->add_option("--robust-ramp", ts.robust_ramp_epochs,
                   "IBP training: epochs over which eps and the weight rise from 0")
      ->check(CLI::Range(1, 10000));
  std::string certify = "level";
  build
      ->add_option("--certify", certify,
                   "what a cell is proved to keep: level (the attentiveness level, default thresholds) or decision "
                   "(all three argmaxes)")
      ->check(CLI::IsMember({"level", "decision"}));
  build->add_option("--calibration-rows", calib_rows, "training rows used to calibrate int8")
      ->check(CLI::Range(10, 10000000));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    if (gen->parsed()) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto rows = learn::generate(g);
      learn::write_csv(rows, out_csv);
      std::printf("%zu rows from %d drivers (seed %llu) -> %s in %.1f s\n", rows.size(), g.drivers,
                  static_cast<unsigned long long>(g.seed), out_csv.c_str(), seconds_since(t0));
      return 0;
    }
    auto t0 = std::chrono::steady_clock::now();
    std::vector<learn::Row> rows = data.empty() ? learn::generate(g) : learn::read_csv(data);
    std::printf("data: %zu rows (%s) in %.1f s\n", rows.size(), data.empty() ? "generated" : data.c_str(),
                seconds_since(t0));
    learn::Split sp = learn::split_by_driver(rows, 0.15, 0.15, ts.seed);
    std::optional<learn::BaselineFit> bfit;
    if (bs.updates > 0) {
      // Fitted on the training drivers only; every part is then corrected driver by driver
      // with the run time's own calibration code.
      bfit = learn::fit_baseline(sp.train, bs);
      sp.train = learn::apply_baseline(sp.train, bfit->spec);
      sp.validation = learn::apply_baseline(sp.validation, bfit->spec);
      sp.test = learn::apply_baseline(sp.test, bfit->spec);
      std::printf("baseline: %d updates; level from %s (anchors %.4g / %.4g / %.4g)\n", bs.updates,
                  std::string(analyse::feature_name(static_cast<analyse::Feature>(bfit->spec.level_feature))).c_str(),
                  bfit->spec.level_anchors[0], bfit->spec.level_anchors[1], bfit->spec.level_anchors[2]);
      for (int i = 0; i < analyse::kFeatureCount; ++i) {
        const auto& fr = bfit->features[static_cast<size_t>(i)];
        std::printf("  %-26s between-driver sd %9.4g, within %9.4g (ratio %6.2f)%s%s\n",
                    std::string(analyse::feature_name(static_cast<analyse::Feature>(i))).c_str(), fr.between_sd,
                    fr.within_sd, fr.within_sd > 0 ? fr.between_sd / fr.within_sd : 0.0,
                    fr.corrected ? " corrected" : "",
                    fr.level_accuracy > 0 ? (" level estimate " + std::to_string(fr.level_accuracy) +
                                             ", worst driver " + std::to_string(fr.worst_driver_level_accuracy))
                                                .c_str()
                                          : "");
      }
    }
    std::printf("split by driver: train %zu, validation %zu, test %zu rows\n", sp.train.size(), sp.validation.size(),
                sp.test.size());
    t0 = std::chrono::steady_clock::now();
    learn::TrainReport tr;
    dnn::Model m = learn::train(sp.train, sp.validation, ts, &tr);
    if (bfit) m.baseline = bfit->spec;
    if (bfit || g.stop_share > 0.0) {
      char extra[160];
      std::snprintf(extra, sizeof extra, "; per-driver baseline %d updates (0: off); generator stop share %g",
                    bfit ? bfit->spec.updates : 0, g.stop_share);
      m.provenance += extra;
    }
    const double train_s = seconds_since(t0);
    learn::TrainSettings lin = ts;
    lin.hidden.clear();
    lin.robust_eps = 0.0;  // the baseline stays the plain linear model
    lin.version = ts.version + "-linear";
    learn::TrainReport trl;
    const dnn::Model linear = learn::train(sp.train, sp.validation, lin, &trl);

    // Calibration: a seeded subset of the training rows.
    learn::Encoded etr = learn::encode(sp.train, m);
    std::vector<dnn::Input> calib = etr.x;
    std::shuffle(calib.begin(), calib.end(), std::mt19937_64(ts.seed + 7));
    calib.resize(std::min(calib.size(), static_cast<size_t>(calib_rows)));
    dnn::calibrate(m, calib);
    const dnn::Int8Model q(m);

    const learn::Encoded ete = learn::encode(sp.test, m);
    const auto af = learn::accuracy(m, ete), aq = learn::accuracy(m, ete, &q);
    const auto al = learn::accuracy(linear, learn::encode(sp.test, linear));
    std::array<double, 3> majority{};
    for (int h = 0; h < 3; ++h) {
      std::array<double, 3> n{};
      for (const auto& y : ete.y) n[static_cast<size_t>(y[static_cast<size_t>(h)])] += 1;
      majority[static_cast<size_t>(h)] = *std::max_element(n.begin(), n.end()) / static_cast<double>(ete.y.size());
    }
    std::printf("trained in %.1f s (%d epochs, best %d); held-out drivers, accuracy intention / time / quality:\n",
                train_s, tr.epochs, tr.best_epoch);
    std::printf(
        "  float  %.4f %.4f %.4f\n  int8   %.4f %.4f %.4f\n  linear %.4f %.4f %.4f\n  majority %.4f %.4f %.4f\n", af[0],
        af[1], af[2], aq[0], aq[1], aq[2], al[0], al[1], al[2], majority[0], majority[1], majority[2]);

    // The attentiveness model (default thresholds, as if robust) against the hidden level.
    std::array<std::array<int, 3>, 3> conf{};
    const dnn::AttentivenessThresholds th;
    for (size_t i = 0; i < ete.x.size(); ++i) {
      const learn::Row& r = sp.test[i];
      if (r.true_level < 0) continue;
      const double speed = std::isfinite(r.x[7]) ? r.x[7] : th.speeds_kmh[1];
      const Level l = dnn::attentiveness(q.decide(ete.x[i]), m.labels, speed, true, th);
      ++conf[static_cast<size_t>(r.true_level)][static_cast<size_t>(l)];
    }
    std::printf("attentiveness model (default thresholds, robust) rows = hidden A/S/I, cols = A/S/I:\n");
    for (const auto& row : conf) std::printf("  %6d %6d %6d\n", row[0], row[1], row[2]);
    t0 = std::chrono::steady_clock::now();
    vs.level = certify == "level";
    learn::VerifyReport vr;
    const dnn::Regions reg = learn::verify(m, q, etr.x, vs, &vr);
    const double verify_s = seconds_since(t0);
    // Coverage on the held-out drivers, as the run time decides `robust` (robust_level: in a
    // certified cell whose set maps to one level at the speeds the radius allows, default
    // thresholds): all inputs, and those the int8 net gets right on all three heads; how
    // often lower_outside_regions fires (a level A or S lowered).
    size_t inside = 0, inside_agree = 0, correct = 0, correct_inside = 0, lowered = 0, a_or_s = 0;
    std::array<size_t, 3> robust_by_level{}, by_level{}, robust_fast{}, by_level_fast{};  // fast: speed >= 45 km/h
    for (size_t i = 0; i < ete.x.size(); ++i) {
      const dnn::Decision d = q.decide(ete.x[i]);
      const learn::Row& r = sp.test[i];
      const bool known = std::isfinite(r.x[7]);
      const bool rob = dnn::robust_level(reg, ete.x[i], known, r.x[7], m.sd[7], m.labels, th);
      const int b = reg.find(ete.x[i]);
      const bool ok = d.cls[0] == ete.y[i][0] && d.cls[1] == ete.y[i][1] && d.cls[2] == ete.y[i][2];
      correct += ok;
      if (b >= 0)
        inside_agree += dnn::contains(reg.nodes[static_cast<size_t>(b)].allowed, d);
      else
        ++inside_agree;
      if (rob) ++inside, correct_inside += ok;
      const double speed = known ? r.x[7] : th.speeds_kmh[1];
      const Level l = dnn::attentiveness(d, m.labels, speed, true, th);
      ++by_level[static_cast<size_t>(l)], robust_by_level[static_cast<size_t>(l)] += rob;
      if (speed >= 45.0) ++by_level_fast[static_cast<size_t>(l)], robust_fast[static_cast<size_t>(l)] += rob;
      if (l != Level::Inattentive) ++a_or_s, lowered += !rob;
    }
    const double n_test = static_cast<double>(std::max<size_t>(1, ete.x.size()));
    const double coverage = static_cast<double>(inside) / n_test;
    const double coverage_correct =
        static_cast<double>(correct_inside) / static_cast<double>(std::max<size_t>(1, correct));
    const double lowered_share = static_cast<double>(lowered) / n_test;
    t0 = std::chrono::steady_clock::now();
    const double pointwise = learn::pointwise_certified_share(q, ete.x, vs.radius);
    std::printf(
        "regions: radius %.3f, %ld nodes, %ld leaves, %ld certified, %ld cells tried (%ld by enumeration), %ld "
        "midpoint splits, %.1f s; training inputs covered %.2f%%\n",
        vs.radius, vr.nodes, vr.leaves, vr.certified_leaves, vr.bound_calls, vr.exhaustive_calls, vr.midpoint_splits,
        verify_s, 100.0 * vr.train_coverage);
    std::printf(
        "held-out inputs in a certified cell: %.2f%% of all, %.2f%% of those correct on all heads (%.2f%% are); "
        "lower_outside_regions fires on %.2f%% (of %.2f%% A/S); own box certified (reference) %.2f%% (%.1f s)\n",
        100.0 * coverage, 100.0 * coverage_correct, 100.0 * static_cast<double>(correct) / n_test,
        100.0 * lowered_share, 100.0 * static_cast<double>(a_or_s) / n_test, 100.0 * pointwise, seconds_since(t0));
    if (inside_agree != ete.x.size())
      throw StartupError("verifier bug: a test input inside a certified cell has a decision outside its set");
    std::printf(
        "held-out inputs robust by predicted level A / S / I: %zu of %zu, %zu of %zu, %zu of %zu; %ld certified leaves "
        "hold a set of decisions\n",
        robust_by_level[0], by_level[0], robust_by_level[1], by_level[1], robust_by_level[2], by_level[2],
        vr.set_leaves);
    std::printf("  of those at speed >= 45 km/h: %zu of %zu, %zu of %zu, %zu of %zu\n", robust_fast[0],
                by_level_fast[0], robust_fast[1], by_level_fast[1], robust_fast[2], by_level_fast[2]);
    // Why cells cover what they cover: for a sample of held-out inputs, the largest box
    // around each that the proof certifies, against the distance to the nearest training input.
    t0 = std::chrono::steady_clock::now();
    std::vector<double> halfwidth, halfwidth_level, nearest;
    for (size_t i = 0; i < ete.x.size(); i += std::max<size_t>(1, ete.x.size() / 300)) {
      halfwidth.push_back(learn::certified_halfwidth(q, ete.x[i]));
      halfwidth_level.push_back(learn::certified_halfwidth_level(m, q, ete.x[i], th));
      double best = std::numeric_limits<double>::infinity();
      for (const auto& t : etr.x) best = std::min(best, static_cast<double>((t - ete.x[i]).cwiseAbs().maxCoeff()));
      nearest.push_back(best);
    }
    std::sort(halfwidth.begin(), halfwidth.end());
    std::sort(nearest.begin(), nearest.end());
    std::sort(halfwidth_level.begin(), halfwidth_level.end());
    auto qs = [](const std::vector<double>& v) {
      std::vector<double> o;
      for (double p : {0.1, 0.25, 0.5, 0.75, 0.9})
        o.push_back(v[static_cast<size_t>(p * static_cast<double>(v.size() - 1))]);
      return o;
    };
    const auto hq = qs(halfwidth), nq = qs(nearest), hlq = qs(halfwidth_level);
    std::printf(
        "held-out sample of %zu: certified half-width around the input (L-inf) q10/25/50/75/90 %.4f %.4f %.4f %.4f "
        "%.4f; "
        "nearest training input %.3f %.3f %.3f %.3f %.3f; input step %.4f (%.1f s)\n",
        halfwidth.size(), hq[0], hq[1], hq[2], hq[3], hq[4], nq[0], nq[1], nq[2], nq[3], nq[4],
        static_cast<double>(q.input_step()), seconds_since(t0));
    std::printf("  certified half-width of the level (default thresholds) q10/25/50/75/90 %.4f %.4f %.4f %.4f %.4f\n",
                hlq[0], hlq[1], hlq[2], hlq[3], hlq[4]);

    dnn::save_model(m, model_out);
    dnn::save_regions(reg, regions_out,
                      "k-d partition of " + std::to_string(etr.x.size()) + " training inputs (min " +
                          std::to_string(vs.min_points) + " per split cell, depth <= " + std::to_string(vs.max_depth) +
                          "); cells widened by radius " + std::to_string(vs.radius) + " certified (" + certify +
                          ") by interval / linear-relaxation / exhaustive bounds on the int8 network");
    std::printf("wrote %s and %s\n", model_out.c_str(), regions_out.c_str());
    if (!report_out.empty()) {
      nlohmann::json j;
      j["rows"] = {{"train", sp.train.size()}, {"validation", sp.validation.size()}, {"test", sp.test.size()}};
      j["accuracy"] = {
          {"float", acc_json(af)}, {"int8", acc_json(aq)}, {"linear", acc_json(al)}, {"majority", acc_json(majority)}};
      j["attentiveness_confusion_true_rows"] = conf;
      j["training"] = {{"seconds", train_s}, {"epochs", tr.epochs}, {"best_epoch", tr.best_epoch}};
      j["regions"] = {{"radius", vs.radius},
                      {"nodes", vr.nodes},
                      {"leaves", vr.leaves},
                      {"certified_leaves", vr.certified_leaves},
                      {"train_coverage", vr.train_coverage},
                      {"test_coverage", coverage},
                      {"test_coverage_of_correct", coverage_correct},
                      {"test_lowered_outside_regions", lowered_share},
                      {"test_pointwise_certified", pointwise},
                      {"certify", certify},
                      {"set_leaves", vr.set_leaves},
                      {"test_robust_by_predicted_level", robust_by_level},
                      {"test_by_predicted_level", by_level},
                      {"seconds", verify_s},
                      {"max_nodes", vs.max_nodes},
                      {"cells_tried", vr.bound_calls},
                      {"cells_by_enumeration", vr.exhaustive_calls},
                      {"midpoint_splits", vr.midpoint_splits},
                      {"input_step", q.input_step()},
                      {"test_certified_halfwidth_q10_25_50_75_90", hq},
                      {"test_nearest_training_input_q10_25_50_75_90", nq},
                      {"test_certified_halfwidth_level_q10_25_50_75_90", hlq}};
      if (bfit) {
        nlohmann::json b = nlohmann::json::object();
        for (int i = 0; i < analyse::kFeatureCount; ++i) {
          const auto& fr = bfit->features[static_cast<size_t>(i)];
          b[std::string(analyse::feature_name(static_cast<analyse::Feature>(i)))] = {
              {"anchors", fr.anchors},
              {"between_driver_sd", fr.between_sd},
              {"within_driver_sd", fr.within_sd},
              {"corrected", fr.corrected},
              {"level_estimate_accuracy", fr.level_accuracy},
              {"level_estimate_worst_driver", fr.worst_driver_level_accuracy}};
        }
        j["baseline"] = {{"updates", bs.updates}, {"min_ratio", bs.min_ratio}, {"features", b}};
      }
      j["labels"] = {{"time_lo_s", m.labels.time_lo_s},       {"time_hi_s", m.labels.time_hi_s},
                     {"quality_lo", m.labels.quality_lo},     {"quality_hi", m.labels.quality_hi},
                     {"time_class_s", m.labels.time_class_s}, {"quality_class", m.labels.quality_class}};
      std::ofstream(report_out) << j.dump(2) << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-learn: %s\n", e.what());
    return 2;
  }
}
