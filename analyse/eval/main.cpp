// safescad-analyse-eval: runs an analyser (default: rules) over scripted drives through
// the same Pipeline the stage uses, and prints, per car speed, the steady-state confusion
// matrix, spurious level changes, the detection lag after a level change, and the
// per-sample processing time. Numbers, not a test (conventions: benchmarks print).
//
// Signals: by default the loop's own simulator (the monitor's SignalModel and VehicleModel,
// the same the dnn's training data come from) at a fixed speed set-point; `--signals
// synthetic` uses the analyse stage's test-support driver instead. `--perception-out`
// writes what was measured as a detection-lag perception model (safescad-perception file,
// on_change "hold"; docs/synthesis.md) for safescad-synth and safescad-validate.
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/analyse/synthetic.hpp"
#include "safescad/clock.hpp"
#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/vehicle.hpp"

using namespace safescad;
using namespace safescad::analyse;

namespace {

/// One driver's sample source at a fixed speed set-point.
class Source {
 public:
  Source(const std::string& kind, uint64_t seed, const SyntheticSettings& syn, double speed_kmh)
      : synthetic_(kind == "synthetic"), syn_(seed, syn), sig_(monitor::SignalParams{}, seed), car_([&] {
          monitor::VehicleParams vp;
          vp.initial_speed_kmh = speed_kmh;
          return vp;
        }()),
        period_ns_(static_cast<int64_t>(1e9 / syn.rate_hz)) {
    car_.set_setpoint(speed_kmh);
  }
  int64_t period_ns() const noexcept { return period_ns_; }
  msg::SensorSample next(Level level, int64_t t_ns) {
    if (synthetic_) return syn_.next(level, t_ns);
    const double dt = started_ ? ns_to_seconds(period_ns_) : 0.0;
    if (started_) car_.advance(dt);
    started_ = true;
    monitor::Sample s;
    s.t_ns = t_ns;
    sig_.physiology(level, s);
    sig_.vehicle(car_, dt, s);
    msg::SensorSample m{};
    monitor::to_message(s, m);
    copy_bounded(m.vehicle_id, std::string("vehicle-1"));
    m.stamp = stamper_.next(t_ns);
    m.truth_valid = true;
    m.true_level = static_cast<safescad_msg_Level>(static_cast<int>(level));
    return m;
  }

 private:
  bool synthetic_;
  SyntheticDriver syn_;
  monitor::SignalModel sig_;
  monitor::VehicleModel car_;
  Stamper stamper_;
  int64_t period_ns_;
  bool started_ = false;
};

struct SpeedResult {
  uint64_t confusion[3][4] = {};
  uint64_t raw_ok = 0, raw_n = 0, changes = 0, transitions = 0, lag_n = 0, never_reached = 0;
  double lag_sum = 0, lag_max = 0;
  double lag_mean() const noexcept { return lag_n ? lag_sum / static_cast<double>(lag_n) : 0.0; }
  double accuracy() const noexcept {
    uint64_t ok = 0, n = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) n += confusion[i][j], ok += i == j ? confusion[i][j] : 0;
    return n ? static_cast<double>(ok) / static_cast<double>(n) : 0.0;
  }
};

}  // namespace

int main(int argc, char** argv) {
  try {
    CLI::App app{"safescad-analyse-eval: analyser accuracy, detection lag and cost on scripted drives"};
    std::string config_path, analyser = "rules", signals = "monitor", perception_out;
    int drivers = 20;
    double segment_s = 30.0;
    SyntheticSettings syn;
    syn.rate_hz = 10.0;  // the monitor's default sensor rate
    uint64_t seed = 1;
    std::vector<double> speeds_kmh{60.0};
    std::vector<std::string> speed_names;
    app.add_option("-c,--config", config_path, "analyse.toml to take settings from (default: built-in defaults)");
    app.add_option("--analyser", analyser, "analyser to evaluate (default rules)");
    app.add_option("--signals", signals, "monitor (default: the loop's simulator, SignalModel and VehicleModel) or synthetic (the analyse tests' driver)")
        ->check(CLI::IsMember({"monitor", "synthetic"}));
    app.add_option("--drivers", drivers, "drivers per speed (each with its own traits)")->check(CLI::Range(1, 100000));
    app.add_option("--segment-s", segment_s, "journey seconds per level segment (default 30)")->check(CLI::Range(1.0, 36000.0));
    app.add_option("--rate", syn.rate_hz, "sensor rate in Hz (default 10)")->check(CLI::Range(1.0, 10000.0));
    app.add_option("--speeds-kmh", speeds_kmh, "speed set-points to evaluate at, nominal first (default 60; monitor signals only)")
        ->check(CLI::Range(0.0, 300.0));
    app.add_option("--speed-names", speed_names, "the spec's speed level names for --perception-out, one per --speeds-kmh (default: nominal reduced)");
    app.add_option("--noise", syn.noise, "synthetic signals: sensor-noise scale")->check(CLI::Range(0.0, 10.0));
    app.add_option("--spread", syn.driver_spread, "synthetic signals: inter-driver spread scale")->check(CLI::Range(0.0, 10.0));
    app.add_option("--dropout", syn.dropout, "synthetic signals: per-field dropout probability")->check(CLI::Range(0.0, 1.0));
    app.add_option("--seed", seed, "first driver's seed (default 1)");
    app.add_option("--perception-out", perception_out, "write the measurement as a detection-lag perception model (safescad-perception JSON)");
    CLI11_PARSE(app, argc, argv);
    if (signals == "synthetic" && speeds_kmh.size() != 1) {
      std::fprintf(stderr, "safescad-analyse-eval: --speeds-kmh: synthetic signals have one speed (60 km/h)\n");
      return 2;
    }
    if (speed_names.empty()) {
      const std::vector<std::string> dflt{"nominal", "reduced"};
      for (size_t i = 0; i < speeds_kmh.size(); ++i) speed_names.push_back(i < dflt.size() ? dflt[i] : "v" + std::to_string(i));
    }
    if (speed_names.size() != speeds_kmh.size()) {
      std::fprintf(stderr, "safescad-analyse-eval: --speed-names: %zu names for %zu --speeds-kmh values\n", speed_names.size(), speeds_kmh.size());
      return 2;
    }

    const AnalyserRegistry registry = builtin_registry();
    ConfigReader cfg = ConfigReader::from_file(config_path);
    LoadedConfig loaded = load_config(cfg, registry, analyser);
    const StageSettings& st = loaded.stage;

    // Segments A S I S A I A: every transition once, plus returns.
    const Level plan[] = {Level::Attentive, Level::Semi,      Level::Inattentive, Level::Semi,
                          Level::Attentive, Level::Inattentive, Level::Attentive};
    const double settle_s = st.window.length_s + 1.0;  // exclude the window's fill after each change
    std::vector<SpeedResult> results(speeds_kmh.size());
    LatencyHistogram proc;
    std::printf("analyser %s, %s signals, %d drivers per speed, %.0f s segments (A S I S A I A), %.0f Hz\n", st.analyser.c_str(),
                signals.c_str(), drivers, segment_s, syn.rate_hz);
    for (size_t v = 0; v < speeds_kmh.size(); ++v) {
      SpeedResult& res = results[v];
      for (int d = 0; d < drivers; ++d) {
        Source drv(signals, seed + static_cast<uint64_t>(d), syn, speeds_kmh[v]);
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
            if (!m) continue;
            const Level pub = static_cast<Level>(static_cast<int>(m->level));
            if (pub != prev_pub && prev_pub != Level::Unknown) ++res.changes;
            prev_pub = pub;
            const double since = ns_to_seconds(t - seg_start);
            if (!reached && pub == L) {
              reached = true;
              if (!first_seg) {
                res.lag_sum += since;
                res.lag_max = std::max(res.lag_max, since);
                ++res.lag_n;
              }
            }
            if (since >= settle_s) {
              ++res.confusion[static_cast<int>(L)][static_cast<int>(pub)];
              if (rules) {
                ++res.raw_n;
                res.raw_ok += rules->last_raw() == L;
              }
            }
          }
          if (!first_seg) ++res.transitions;
          if (!reached) ++res.never_reached;
          first_seg = false;
        }
        proc.merge(pipe.stats().processing);
      }
      std::printf("== speed %s, set-point %.0f km/h\n", speed_names[v].c_str(), speeds_kmh[v]);
      std::printf("confusion (rows: true A S I; columns: published A S I unknown), after %.1f s settling:\n", settle_s);
      for (int i = 0; i < 3; ++i) {
        uint64_t row = 0;
        for (int j = 0; j < 4; ++j) row += res.confusion[i][j];
        std::printf("  %s: %8llu %8llu %8llu %8llu   accuracy %.4f\n", level_name(static_cast<Level>(i)),
                    (unsigned long long)res.confusion[i][0], (unsigned long long)res.confusion[i][1],
                    (unsigned long long)res.confusion[i][2], (unsigned long long)res.confusion[i][3],
                    row ? static_cast<double>(res.confusion[i][i]) / static_cast<double>(row) : 0.0);
      }
      std::printf("steady-state accuracy %.4f", res.accuracy());
      if (res.raw_n) std::printf(" (undebounced %.4f)", static_cast<double>(res.raw_ok) / static_cast<double>(res.raw_n));
      std::printf("\nlevel changes published %llu for %llu true transitions (%.2f per transition)\n",
                  (unsigned long long)res.changes, (unsigned long long)res.transitions,
                  res.transitions ? static_cast<double>(res.changes) / static_cast<double>(res.transitions) : 0.0);
      std::printf("detection lag after a change: mean %.2f s, max %.2f s; segments whose level was never published: %llu\n",
                  res.lag_mean(), res.lag_max, (unsigned long long)res.never_reached);
    }
    std::printf("per-sample processing (%llu samples): mean %.0f ns, median %lld ns, p99 %lld ns, max %lld ns\n",
                (unsigned long long)proc.count(), proc.mean(), (long long)proc.quantile(0.5),
                (long long)proc.quantile(0.99), (long long)proc.max());

    if (!perception_out.empty()) {
      // Steady-state confusion per speed (UNKNOWN counted as the least attentive level: the
      // planner reads it so), the report held on a change and caught up after the measured
      // mean detection lag (exponential, rate 1 / lag).
      nlohmann::ordered_json j;
      j["format"] = "safescad-perception";
      j["format_version"] = 1;
      j["analyser"] = st.analyser;
      std::ostringstream cmd;
      for (int i = 0; i < argc; ++i) cmd << (i ? " " : "") << argv[i];
      j["description"] = "Detection-lag model of the " + st.analyser + " analyser measured by safescad-analyse-eval on " + signals +
                         " signals: steady-state confusion after the window settles, the report held on a true change and caught up "
                         "after an exponential lag with the measured mean (docs/synthesis.md, 'Perception-aware design space').";
      nlohmann::ordered_json meas;
      meas["tool"] = cmd.str();
      j["on_change"] = "hold";
      j["levels"] = {"A", "S", "I"};
      j["speeds"] = speed_names;
      for (size_t v = 0; v < speeds_kmh.size(); ++v) {
        const SpeedResult& res = results[v];
        if (res.lag_n == 0) {
          std::fprintf(stderr, "safescad-analyse-eval: --perception-out: at %s no true level was ever published after a change, so there is no lag to measure\n",
                       speed_names[v].c_str());
          return 2;
        }
        nlohmann::json rows = nlohmann::json::array();
        for (int i = 0; i < 3; ++i) {
          double c[3] = {static_cast<double>(res.confusion[i][0]), static_cast<double>(res.confusion[i][1]),
                         static_cast<double>(res.confusion[i][2] + res.confusion[i][3])};
          const double tot = c[0] + c[1] + c[2];
          nlohmann::json row = nlohmann::json::array();
          for (int x = 0; x < 3; ++x) row.push_back(tot > 0 ? c[x] / tot : (x == i ? 1.0 : 0.0));
          rows.push_back(row);
        }
        j["confusion"][speed_names[v]] = rows;
        j["redraw_rate"][speed_names[v]] = 1.0 / res.lag_mean();
        nlohmann::ordered_json m;
        m["speed_kmh"] = speeds_kmh[v];
        m["steady_state_accuracy"] = res.accuracy();
        m["detection_lag_mean_s"] = res.lag_mean();
        m["detection_lag_max_s"] = res.lag_max;
        m["segments_never_published"] = res.never_reached;
        m["counts_rows_true_cols_A_S_I_unknown"] = res.confusion;
        meas[speed_names[v]] = m;
      }
      j["measurement"] = meas;
      std::ofstream out(perception_out);
      out << j.dump(2) << "\n";
      if (!out) {
        std::fprintf(stderr, "safescad-analyse-eval: cannot write %s\n", perception_out.c_str());
        return 2;
      }
      std::printf("perception model written to %s\n", perception_out.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-analyse-eval: %s\n", e.what());
    return 2;
  }
}
