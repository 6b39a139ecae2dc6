// safescad-learn: design-time tool of the `dnn` analyser (docs/dnn.md).
//   generate  synthetic labelled windows -> CSV (the recorded-data format)
//   build     CSV (or a fresh generation) -> split by driver -> train float MLP and the
//             linear baseline -> calibrate int8 -> verify robustness boxes -> model and
//             regions files, with accuracy and region statistics printed and in --report.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <fstream>
#include <cmath>
#include <random>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/learn/data.hpp"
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
    c->add_option("--dropout-scale", g.dropout_scale, "multiplies the signal model's dropout probabilities")->check(CLI::Range(0.0, 50.0));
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
  add_gen(build);
  build->add_option("--data", data, "labelled CSV (recorded or generated); default: generate with the options above");
  build->add_option("--model-out", model_out, "model file to write")->required();
  build->add_option("--regions-out", regions_out, "regions file to write")->required();
  build->add_option("--report", report_out, "JSON file with accuracies and region statistics");
  build->add_option("--hidden", ts.hidden, "hidden layer widths")->expected(0, 8);
  build->add_option("--train-seed", ts.seed, "training and split seed");
  build->add_option("--max-epochs", ts.max_epochs, "epoch limit")->check(CLI::Range(1, 10000));
  build->add_option("--patience", ts.patience, "early-stopping patience (epochs)")->check(CLI::Range(1, 1000));
  build->add_option("--version", ts.version, "model version string (<= 32 characters)");
  build->add_option("--clusters", vs.clusters, "k-means centres for the robustness regions")->check(CLI::Range(1, 100000));
  build->add_option("--calibration-rows", calib_rows, "training rows used to calibrate int8")->check(CLI::Range(10, 10000000));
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
    std::printf("data: %zu rows (%s) in %.1f s\n", rows.size(), data.empty() ? "generated" : data.c_str(), seconds_since(t0));
    const learn::Split sp = learn::split_by_driver(rows, 0.15, 0.15, ts.seed);
    std::printf("split by driver: train %zu, validation %zu, test %zu rows\n", sp.train.size(), sp.validation.size(), sp.test.size());
    t0 = std::chrono::steady_clock::now();
    learn::TrainReport tr;
    dnn::Model m = learn::train(sp.train, sp.validation, ts, &tr);
    const double train_s = seconds_since(t0);
    learn::TrainSettings lin = ts;
    lin.hidden.clear();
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
    std::printf("trained in %.1f s (%d epochs, best %d); held-out drivers, accuracy intention / time / quality:\n", train_s, tr.epochs, tr.best_epoch);
    std::printf("  float  %.4f %.4f %.4f\n  int8   %.4f %.4f %.4f\n  linear %.4f %.4f %.4f\n  majority %.4f %.4f %.4f\n",
                af[0], af[1], af[2], aq[0], aq[1], aq[2], al[0], al[1], al[2], majority[0], majority[1], majority[2]);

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
    std::vector<double> eps;
    vs.seed = ts.seed;
    const dnn::Regions reg = learn::verify(m, q, etr.x, vs, &eps);
    const double verify_s = seconds_since(t0);
    std::sort(eps.begin(), eps.end());
    size_t inside = 0, inside_agree = 0;
    for (const auto& x : ete.x) {
      const int b = reg.find(x);
      if (b >= 0) ++inside, inside_agree += q.decide(x) == reg.boxes[static_cast<size_t>(b)].decision;
    }
    const double coverage = static_cast<double>(inside) / static_cast<double>(std::max<size_t>(1, ete.x.size()));
    std::printf("regions: %zu of %d centres certified (eps > 0) in %.1f s; eps min %.4f median %.4f max %.4f; test inputs inside a box %.2f%%\n",
                reg.boxes.size(), vs.clusters, verify_s, eps.front(), eps[eps.size() / 2], eps.back(), 100.0 * coverage);
    if (inside_agree != inside) throw StartupError("verifier bug: a test input inside a certified box has another decision");

    dnn::save_model(m, model_out);
    dnn::save_regions(reg, regions_out,
                      "k-means k=" + std::to_string(vs.clusters) + " on " + std::to_string(etr.x.size()) +
                          " training inputs, seed " + std::to_string(vs.seed) + "; IBP on the int8 network; bisection to " +
                          std::to_string(vs.max_eps) + "/2^" + std::to_string(vs.bisections));
    std::printf("wrote %s and %s\n", model_out.c_str(), regions_out.c_str());
    if (!report_out.empty()) {
      nlohmann::json j;
      j["rows"] = {{"train", sp.train.size()}, {"validation", sp.validation.size()}, {"test", sp.test.size()}};
      j["accuracy"] = {{"float", acc_json(af)}, {"int8", acc_json(aq)}, {"linear", acc_json(al)}, {"majority", acc_json(majority)}};
      j["attentiveness_confusion_true_rows"] = conf;
      j["training"] = {{"seconds", train_s}, {"epochs", tr.epochs}, {"best_epoch", tr.best_epoch}};
      j["regions"] = {{"centres", vs.clusters}, {"certified", reg.boxes.size()}, {"eps_min", eps.front()},
                      {"eps_median", eps[eps.size() / 2]}, {"eps_max", eps.back()}, {"test_coverage", coverage},
                      {"seconds", verify_s}};
      j["labels"] = {{"time_lo_s", m.labels.time_lo_s}, {"time_hi_s", m.labels.time_hi_s}, {"quality_lo", m.labels.quality_lo},
                     {"quality_hi", m.labels.quality_hi}, {"time_class_s", m.labels.time_class_s}, {"quality_class", m.labels.quality_class}};
      std::ofstream(report_out) << j.dump(2) << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-learn: %s\n", e.what());
    return 2;
  }
}
