// safescad-analyse-eval: runs an analyser (default: rules) over synthetic drives through
// the same Pipeline the stage uses, and prints steady-state accuracy per level, the
// confusion matrix, spurious level changes, detection lag after a level change, and the
// per-sample processing time. Numbers, not a test (conventions: benchmarks print).
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/analyse/synthetic.hpp"
#include "safescad/clock.hpp"

using namespace safescad;
using namespace safescad::analyse;

int main(int argc, char** argv) {
  try {
    CLI::App app{"safescad-analyse-eval: analyser accuracy and cost on synthetic drives"};
    std::string config_path, analyser = "rules";
    int drivers = 20;
    double segment_s = 30.0;
    SyntheticSettings syn;
    uint64_t seed = 1;
    app.add_option("-c,--config", config_path, "analyse.toml to take settings from");
    app.add_option("--analyser", analyser, "analyser to evaluate");
    app.add_option("--drivers", drivers, "synthetic drivers (each with its own offsets)")->check(CLI::Range(1, 100000));
    app.add_option("--segment-s", segment_s, "journey seconds per level segment")->check(CLI::Range(1.0, 36000.0));
    app.add_option("--rate", syn.rate_hz, "sensor rate (Hz)")->check(CLI::Range(1.0, 10000.0));
    app.add_option("--noise", syn.noise, "sensor-noise scale")->check(CLI::Range(0.0, 10.0));
    app.add_option("--spread", syn.driver_spread, "inter-driver spread scale")->check(CLI::Range(0.0, 10.0));
    app.add_option("--dropout", syn.dropout, "per-field dropout probability")->check(CLI::Range(0.0, 1.0));
    app.add_option("--seed", seed, "first driver's seed");
    CLI11_PARSE(app, argc, argv);

    const AnalyserRegistry registry = builtin_registry();
    ConfigReader cfg = ConfigReader::from_file(config_path);
    LoadedConfig loaded = load_config(cfg, registry, analyser);
    const StageSettings& st = loaded.stage;

    // Segments A S I S A I A: every transition once, plus returns.
    const Level plan[] = {Level::Attentive, Level::Semi,      Level::Inattentive, Level::Semi,
                          Level::Attentive, Level::Inattentive, Level::Attentive};
    uint64_t confusion[3][4] = {};
    uint64_t raw_ok = 0, raw_n = 0, changes = 0, transitions = 0, lag_n = 0;
    double lag_sum = 0, lag_max = 0;
    uint64_t never_reached = 0;
    LatencyHistogram proc;
    const double settle_s = st.window.length_s + 1.0;  // exclude the window's fill after each change
    for (int d = 0; d < drivers; ++d) {
      SyntheticDriver drv(seed + static_cast<uint64_t>(d), syn);
      Pipeline pipe(st, loaded.analysers.at(st.analyser).make(), "vehicle-1", 0);
      const auto* rules = dynamic_cast<const RulesAnalyser*>(&pipe.analyser());
      int64_t t = 0;
      Level prev_pub = Level::Unknown;
      bool first_seg = true;
      for (Level L : plan) {
        const int64_t seg_start = t;
        bool reached = false;
        for (; t < seg_start + seconds_to_ns(segment_s); t += drv.period_ns()) {
          auto m = pipe.on_sample(drv.next(L, t), t);
          const Level pub = static_cast<Level>(static_cast<int>(m->level));
          if (pub != prev_pub && prev_pub != Level::Unknown) ++changes;
          prev_pub = pub;
          const double since = ns_to_seconds(t - seg_start);
          if (!reached && pub == L) {
            reached = true;
            if (!first_seg) {
              lag_sum += since;
              lag_max = std::max(lag_max, since);
              ++lag_n;
            }
          }
          if (since >= settle_s) {
            ++confusion[static_cast<int>(L)][static_cast<int>(pub)];
            if (rules) {
              ++raw_n;
              raw_ok += rules->last_raw() == L;
            }
          }
        }
        if (!first_seg) ++transitions;
        if (!reached) ++never_reached;
        first_seg = false;
      }
      proc.merge(pipe.stats().processing);
    }
    uint64_t ok = 0, n = 0;
    std::printf("analyser %s, %d drivers, %.0f s segments (A S I S A I A), %.0f Hz, noise x%.2f, spread x%.2f, dropout %.3f\n",
                st.analyser.c_str(), drivers, segment_s, syn.rate_hz, syn.noise, syn.driver_spread, syn.dropout);
    std::printf("confusion (rows: true A S I; columns: published A S I unknown), after %.1f s settling:\n", settle_s);
    for (int i = 0; i < 3; ++i) {
      uint64_t row = 0;
      for (int j = 0; j < 4; ++j) row += confusion[i][j];
      std::printf("  %s: %8llu %8llu %8llu %8llu   accuracy %.4f\n", level_name(static_cast<Level>(i)),
                  (unsigned long long)confusion[i][0], (unsigned long long)confusion[i][1],
                  (unsigned long long)confusion[i][2], (unsigned long long)confusion[i][3],
                  row ? static_cast<double>(confusion[i][i]) / static_cast<double>(row) : 0.0);
      ok += confusion[i][i];
      n += row;
    }
    std::printf("steady-state accuracy %.4f", n ? static_cast<double>(ok) / static_cast<double>(n) : 0.0);
    if (raw_n) std::printf(" (undebounced %.4f)", static_cast<double>(raw_ok) / static_cast<double>(raw_n));
    std::printf("\nlevel changes published %llu for %llu true transitions (%.2f per transition)\n",
                (unsigned long long)changes, (unsigned long long)transitions,
                transitions ? static_cast<double>(changes) / static_cast<double>(transitions) : 0.0);
    std::printf("detection lag after a change: mean %.2f s, max %.2f s; segments whose level was never published: %llu\n",
                lag_n ? lag_sum / static_cast<double>(lag_n) : 0.0, lag_max, (unsigned long long)never_reached);
    std::printf("per-sample processing (%llu samples): mean %.0f ns, median %lld ns, p99 %lld ns, max %lld ns\n",
                (unsigned long long)proc.count(), proc.mean(), (long long)proc.quantile(0.5),
                (long long)proc.quantile(0.99), (long long)proc.max());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-analyse-eval: %s\n", e.what());
    return 2;
  }
}
