// safescad-analyse-eval: runs an analyser (default: rules) over scripted drives through
// the same Pipeline the stage uses, and prints, per car speed, the steady-state confusion
// matrix, spurious level changes, the detection lag after a level change, and the
// per-sample processing time. Numbers, not a test (conventions: benchmarks print).
// The lag is also split per step: for each scripted change, the time from the true change
// to each published report change on the way (a two-level change A <-> I is published
// through S: the time to the intermediate S, then from S to the final level), per speed and
// per true (target) level, and the start-up time before the first known level.
//
// Signals: by default the loop's own simulator (the monitor's SignalModel and VehicleModel,
// the same the dnn's training data come from) at a fixed speed set-point; `--signals
// synthetic` uses the analyse stage's test-support driver instead. `--perception-out`
// writes what was measured as a perception model (safescad-perception file; docs/synthesis.md)
// for safescad-synth and safescad-validate: by default a detection-lag model (on_change
// "hold", rate 1 / mean lag), with `--on-change step` a stepwise catch-up model whose redraw
// rate per speed and true level is 1 / the mean time per published step.
#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/learn/synthetic.hpp"
#include "safescad/clock.hpp"
#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/vehicle.hpp"
#include "safescad/synth/perception.hpp"

using namespace safescad;
using namespace safescad::analyse;

namespace {

/// One driver's sample source at a fixed speed set-point.
class Source {
 public:
  Source(const std::string& kind, uint64_t seed, const SyntheticSettings& syn, double speed_kmh)
      : synthetic_(kind == "synthetic"),
        syn_(seed, syn),
        sig_(monitor::SignalParams{}, seed),
        car_([&] {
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

/// Count, mean, sample standard deviation and range of a set of durations (seconds).
struct Durations {
  uint64_t n = 0;
  double sum = 0, sumsq = 0, min = std::numeric_limits<double>::infinity(), max = 0;
  void add(double x) noexcept {
    ++n, sum += x, sumsq += x * x;
    min = std::min(min, x), max = std::max(max, x);
  }
  void merge(const Durations& o) noexcept {
    n += o.n, sum += o.sum, sumsq += o.sumsq;
    min = std::min(min, o.min), max = std::max(max, o.max);
  }
  double mean() const noexcept { return n ? sum / static_cast<double>(n) : 0.0; }
  double sd() const noexcept {
    if (n < 2) return 0.0;
    const double m = mean();
    return std::sqrt(std::max(0.0, (sumsq - static_cast<double>(n) * m * m) / static_cast<double>(n - 1)));
  }
  nlohmann::ordered_json to_json() const {
    nlohmann::ordered_json j;
    j["n"] = n;
    j["mean_s"] = mean();
    j["sd_s"] = sd();
    j["min_s"] = n ? min : 0.0;
    j["max_s"] = max;
    return j;
  }
};

/// The per-step lags of the scripted changes towards one true (target) level at one speed.
struct StepLags {
  Durations one_level;         // one-level change: true change -> report at the target
  Durations two_to_mid;        // two-level change: true change -> report at the intermediate level
  Durations two_mid_to_end;    // ... intermediate report -> report at the target
  Durations two_total;         // ... true change -> report at the target (also when no intermediate was published)
  uint64_t two_direct = 0;     // two-level changes published without the intermediate level
  uint64_t never = 0;          // changes whose target was never published within the segment
  uint64_t extra_changes = 0;  // published changes beyond the 1 or 2 the change needs
  /// Steps of the step model taken while the true level is the target: one per one-level
  /// change, two per two-level change; their total time is the sum of the lags to the target.
  uint64_t steps() const noexcept { return one_level.n + 2 * two_total.n; }
  double step_time() const noexcept { return one_level.sum + two_total.sum; }
};

struct SpeedResult {
  StepLags step[3];                // by true (target) level
  Durations startup;               // from the first sample to the first published known level, per drive
  uint64_t startup_first[3] = {};  // which level that first known report was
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

void print_durations(const char* what, const Durations& d) {
  if (d.n == 0) {
    std::printf("    %-36s n %3d\n", what, 0);
    return;
  }
  std::printf("    %-36s n %3llu  mean %.3f s  sd %.3f s  min %.2f  max %.2f  (cv %.2f)\n", what,
              (unsigned long long)d.n, d.mean(), d.sd(), d.min, d.max, d.mean() > 0 ? d.sd() / d.mean() : 0.0);
}

/// The per-step split of the lag, per true (target) level, and the step model's rate per
/// level (steps towards the level / their total time) and pooled over the levels.
void print_steps(const SpeedResult& res) {
  std::printf("per-step lags (time from the true change to each published report change on the way):\n");
  uint64_t steps = 0;
  double time = 0;
  for (int l = 0; l < 3; ++l) {
    const StepLags& sl = res.step[l];
    const char* n = level_name(static_cast<Level>(l));
    std::printf("  to true %s:\n", n);
    print_durations("one-level change, lag", sl.one_level);
    if (sl.two_total.n || sl.never) {
      print_durations("two-level change, to intermediate S", sl.two_to_mid);
      print_durations("two-level change, S to final", sl.two_mid_to_end);
      print_durations("two-level change, total", sl.two_total);
      std::printf("    two-level changes without the intermediate report: %llu\n", (unsigned long long)sl.two_direct);
    }
    std::printf(
        "    never reached %llu, extra published changes %llu; step model: %llu steps in %.2f s, mean %.3f s per step, "
        "kappa %.4f /s\n",
        (unsigned long long)sl.never, (unsigned long long)sl.extra_changes, (unsigned long long)sl.steps(),
        sl.step_time(), sl.steps() ? sl.step_time() / static_cast<double>(sl.steps()) : 0.0,
        sl.step_time() > 0 ? static_cast<double>(sl.steps()) / sl.step_time() : 0.0);
    steps += sl.steps();
    time += sl.step_time();
  }
  std::printf("  step model pooled over the true levels: %llu steps in %.2f s, mean %.3f s per step, kappa %.4f /s\n",
              (unsigned long long)steps, time, steps ? time / static_cast<double>(steps) : 0.0,
              time > 0 ? static_cast<double>(steps) / time : 0.0);
  std::printf(
      "start-up: first known level after mean %.3f s (sd %.3f, min %.2f, max %.2f) over %llu drives; first known "
      "level A %llu, S %llu, I %llu\n",
      res.startup.mean(), res.startup.sd(), res.startup.n ? res.startup.min : 0.0, res.startup.max,
      (unsigned long long)res.startup.n, (unsigned long long)res.startup_first[0],
      (unsigned long long)res.startup_first[1], (unsigned long long)res.startup_first[2]);
}

nlohmann::ordered_json steps_json(const SpeedResult& res) {
  nlohmann::ordered_json j;
  for (int l = 0; l < 3; ++l) {
    const StepLags& sl = res.step[l];
    nlohmann::ordered_json e;
    e["one_level_lag"] = sl.one_level.to_json();
    e["two_level_to_intermediate"] = sl.two_to_mid.to_json();
    e["two_level_intermediate_to_final"] = sl.two_mid_to_end.to_json();
    e["two_level_total"] = sl.two_total.to_json();
    e["two_level_without_intermediate"] = sl.two_direct;
    e["never_reached"] = sl.never;
    e["extra_published_changes"] = sl.extra_changes;
    e["steps"] = sl.steps();
    e["step_time_s"] = sl.step_time();
    j[level_name(static_cast<Level>(l))] = e;
  }
  return j;
}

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
    app.add_option("--signals", signals,
                   "monitor (default: the loop's simulator, SignalModel and VehicleModel) or synthetic (the analyse "
                   "tests' driver)")
        ->check(CLI::IsMember({"monitor", "synthetic"}));
    app.add_option("--drivers", drivers, "drivers per speed (each with its own traits)")->check(CLI::Range(1, 100000));
    app.add_option("--segment-s", segment_s, "journey seconds per level segment (default 30)")
        ->check(CLI::Range(1.0, 36000.0));
    app.add_option("--rate", syn.rate_hz, "sensor rate in Hz (default 10)")->check(CLI::Range(1.0, 10000.0));
    app.add_option("--speeds-kmh", speeds_kmh,
                   "speed set-points to evaluate at, nominal first (default 60; monitor signals only)")
        ->check(CLI::Range(0.0, 300.0));
    app.add_option(
        "--speed-names", speed_names,
        "the spec's speed level names for --perception-out, one per --speeds-kmh (default: nominal reduced)");
    app.add_option("--noise", syn.noise, "synthetic signals: sensor-noise scale")->check(CLI::Range(0.0, 10.0));
    app.add_option("--spread", syn.driver_spread, "synthetic signals: inter-driver spread scale")
        ->check(CLI::Range(0.0, 10.0));
    app.add_option("--dropout", syn.dropout, "synthetic signals: per-field dropout probability")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--seed", seed, "first driver's seed (default 1)");
    app.add_option("--perception-out", perception_out,
                   "write the measurement as a perception model (safescad-perception JSON)");
    std::string on_change = "hold", step_rates = "level";
    app.add_option(
           "--on-change", on_change,
           "--perception-out model: hold (default: report held, caught up after 1 / mean lag) or step (one level "
           "per redraw, rate 1 / mean time per step)")
        ->check(CLI::IsMember({"hold", "step"}));
    app.add_option(
           "--step-rates", step_rates,
           "--on-change step: level (default: one rate per speed and true level) or speed (pooled over the levels)")
        ->check(CLI::IsMember({"level", "speed"}));
    CLI11_PARSE(app, argc, argv);
    if (app.count("--step-rates") && on_change != "step") {
      std::fprintf(stderr, "safescad-analyse-eval: --step-rates: only for --on-change step\n");
      return 2;
    }
    if (signals == "synthetic" && speeds_kmh.size() != 1) {
      std::fprintf(stderr, "safescad-analyse-eval: --speeds-kmh: synthetic signals have one speed (60 km/h)\n");
      return 2;
    }
    if (speed_names.empty()) {
      const std::vector<std::string> dflt{"nominal", "reduced"};
      for (size_t i = 0; i < speeds_kmh.size(); ++i)
        speed_names.push_back(i < dflt.size() ? dflt[i] : "v" + std::to_string(i));
    }
    if (speed_names.size() != speeds_kmh.size()) {
      std::fprintf(stderr, "safescad-analyse-eval: --speed-names: %zu names for %zu --speeds-kmh values\n",
                   speed_names.size(), speeds_kmh.size());
      return 2;
    }

    const AnalyserRegistry registry = builtin_registry();
    ConfigReader cfg = ConfigReader::from_file(config_path);
    LoadedConfig loaded = load_config(cfg, registry, analyser);
    const StageSettings& st = loaded.stage;

    // Segments A S I S A I A: every transition once, plus returns.
    const Level plan[] = {Level::Attentive, Level::Semi,        Level::Inattentive, Level::Semi,
                          Level::Attentive, Level::Inattentive, Level::Attentive};
    const double settle_s = st.window.length_s + 1.0;  // exclude the window's fill after each change
    std::vector<SpeedResult> results(speeds_kmh.size());
    LatencyHistogram proc;
    std::printf("analyser %s, %s signals, %d drivers per speed, %.0f s segments (A S I S A I A), %.0f Hz\n",
                st.analyser.c_str(), signals.c_str(), drivers, segment_s, syn.rate_hz);
    for (size_t v = 0; v < speeds_kmh.size(); ++v) {
      SpeedResult& res = results[v];
      for (int d = 0; d < drivers; ++d) {
        Source drv(signals, seed + static_cast<uint64_t>(d), syn, speeds_kmh[v]);
        Pipeline pipe(st, loaded.analysers.at(st.analyser).make(), "vehicle-1", 0);
        const auto* rules = dynamic_cast<const RulesAnalyser*>(&pipe.analyser());
        int64_t t = 0;
        Level prev_pub = Level::Unknown;
        bool first_seg = true, known = false;
        Level from = Level::Unknown;
        for (Level L : plan) {
          const int64_t seg_start = t;
          bool reached = false;
          // The step split: a change of `span` levels; the intermediate level of a two-level one.
          const int span = first_seg ? 0 : std::abs(static_cast<int>(L) - static_cast<int>(from));
          const Level mid = span == 2 ? Level::Semi : Level::Unknown;
          double t_mid = -1;
          uint64_t seg_changes = 0;
          StepLags& sl = res.step[static_cast<int>(L)];
          for (; t < seg_start + seconds_to_ns(segment_s); t += drv.period_ns()) {
            auto m = pipe.on_sample(drv.next(L, t), t);
            if (!m) continue;
            const Level pub = static_cast<Level>(static_cast<int>(m->level));
            if (pub != prev_pub && prev_pub != Level::Unknown) ++res.changes, ++seg_changes;
            prev_pub = pub;
            const double since = ns_to_seconds(t - seg_start);
            if (!known && pub != Level::Unknown) {
              known = true;
              res.startup.add(since);
              ++res.startup_first[static_cast<int>(pub)];
            }
            if (span == 2 && !reached && t_mid < 0 && pub == mid) t_mid = since;
            if (!reached && pub == L) {
              reached = true;
              if (!first_seg) {
                res.lag_sum += since;
                res.lag_max = std::max(res.lag_max, since);
                ++res.lag_n;
                if (span == 1) {
                  sl.one_level.add(since);
                } else {
                  sl.two_total.add(since);
                  if (t_mid >= 0) {
                    sl.two_to_mid.add(t_mid);
                    sl.two_mid_to_end.add(since - t_mid);
                  } else {
                    ++sl.two_direct;
                  }
                }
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
          if (!first_seg && !reached) ++sl.never;
          if (!first_seg && seg_changes > static_cast<uint64_t>(span))
            sl.extra_changes += seg_changes - static_cast<uint64_t>(span);
          from = L;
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
      if (res.raw_n)
        std::printf(" (undebounced %.4f)", static_cast<double>(res.raw_ok) / static_cast<double>(res.raw_n));
      std::printf("\nlevel changes published %llu for %llu true transitions (%.2f per transition)\n",
                  (unsigned long long)res.changes, (unsigned long long)res.transitions,
                  res.transitions ? static_cast<double>(res.changes) / static_cast<double>(res.transitions) : 0.0);
      std::printf(
          "detection lag after a change: mean %.2f s, max %.2f s; segments whose level was never published: %llu\n",
          res.lag_mean(), res.lag_max, (unsigned long long)res.never_reached);
      print_steps(res);
    }
    std::printf("per-sample processing (%llu samples): mean %.0f ns, median %lld ns, p99 %lld ns, max %lld ns\n",
                (unsigned long long)proc.count(), proc.mean(), (long long)proc.quantile(0.5),
                (long long)proc.quantile(0.99), (long long)proc.max());

    if (!perception_out.empty()) {
      // Steady-state confusion per speed (UNKNOWN counted as the least attentive level: the
      // planner reads it so), the report held on a change and caught up after the measured
      // mean detection lag (exponential, rate 1 / lag).
      synth::Perception model;
      model.analyser = st.analyser;
      model.hold_on_change = true;
      std::ostringstream cmd;
      for (int i = 0; i < argc; ++i) cmd << (i ? " " : "") << argv[i];
      const bool step = on_change == "step";
      model.step_on_change = step;
      if (!step)
        model.description =
            "Detection-lag model of the " + st.analyser + " analyser measured by safescad-analyse-eval on " + signals +
            " signals: steady-state confusion after the window settles, the report held on a true change and caught up "
            "after an exponential lag with the measured mean (docs/synthesis.md, 'Perception-aware design space').";
      else
        model.description =
            "Stepwise catch-up model of the " + st.analyser + " analyser measured by safescad-analyse-eval on " +
            signals +
            " signals: steady-state confusion after the window settles; a true change keeps the report, "
            "which then moves one "
            "level per redraw (on_change = step: A -> I is reported A -> S -> I), each step an "
            "exponential time whose rate is "
            "1 / the measured mean time per step, " +
            (step_rates == "level" ? std::string("per speed and true level")
                                   : std::string("per speed, pooled over the true levels")) +
            " (measurement.redraw_rate_fit; docs/synthesis.md, 'Perception-aware design space'). The "
            "start-up time before the "
            "first known report (measurement.<speed>.startup_first_known) is not part of the model.";
      nlohmann::ordered_json meas;
      meas["tool"] = cmd.str();
      if (step)
        meas["redraw_rate_fit"] =
            "kappa(speed, true level l) = (number of steps towards l) / (their total time): every scripted change to l "
            "at that speed whose target was published counts 1 step (one-level change, its lag) or 2 steps (two-level "
            "change, its lag to the final report = time to the intermediate report + time from it to the final one)" +
            std::string(step_rates == "speed" ? "; pooled over the three true levels of the speed" : "") +
            ". Changes never published (never_reached) are left out. Exponential steps are the model's assumption; "
            "per_step_lags gives the measured mean, sd and range.";
      const std::vector<std::string> levels{"A", "S", "I"};
      const int n = static_cast<int>(levels.size()), q = static_cast<int>(speeds_kmh.size());
      model.confusion.resize(static_cast<size_t>(n * n * q));
      model.redraw.resize(static_cast<size_t>(n * q));
      for (size_t v = 0; v < speeds_kmh.size(); ++v) {
        const SpeedResult& res = results[v];
        if (res.lag_n == 0) {
          std::fprintf(stderr,
                       "safescad-analyse-eval: --perception-out: at %s no true level was ever published after a "
                       "change, so there is no lag to measure\n",
                       speed_names[v].c_str());
          return 2;
        }
        const int vi = static_cast<int>(v);
        for (int i = 0; i < 3; ++i) {
          double c[3] = {static_cast<double>(res.confusion[i][0]), static_cast<double>(res.confusion[i][1]),
                         static_cast<double>(res.confusion[i][2] + res.confusion[i][3])};
          const double tot = c[0] + c[1] + c[2];
          for (int x = 0; x < 3; ++x)
            model.confusion[static_cast<size_t>((vi * n + i) * n + x)] =
                synth::number(tot > 0 ? c[x] / tot : (x == i ? 1.0 : 0.0));
        }
        auto set_redraw = [&](int l, double k) { model.redraw[static_cast<size_t>(vi * n + l)] = synth::number(k); };
        if (!step) {
          for (int l = 0; l < n; ++l) set_redraw(l, 1.0 / res.lag_mean());
        } else {
          uint64_t steps = 0;
          double time = 0;
          std::vector<double> per_level;
          for (int l = 0; l < 3; ++l) {
            const StepLags& sl = res.step[l];
            if (sl.steps() == 0 || !(sl.step_time() > 0)) {
              std::fprintf(stderr,
                           "safescad-analyse-eval: --on-change step: at %s no change to true level %s was published, "
                           "so there is no step to measure\n",
                           speed_names[v].c_str(), level_name(static_cast<Level>(l)));
              return 2;
            }
            steps += sl.steps();
            time += sl.step_time();
            per_level.push_back(static_cast<double>(sl.steps()) / sl.step_time());
          }
          for (int l = 0; l < n; ++l)
            set_redraw(l,
                       step_rates == "level" ? per_level[static_cast<size_t>(l)] : static_cast<double>(steps) / time);
        }
        nlohmann::ordered_json m;
        m["speed_kmh"] = speeds_kmh[v];
        m["steady_state_accuracy"] = res.accuracy();
        m["detection_lag_mean_s"] = res.lag_mean();
        m["detection_lag_max_s"] = res.lag_max;
        m["segments_never_published"] = res.never_reached;
        m["counts_rows_true_cols_A_S_I_unknown"] = res.confusion;
        m["per_step_lags"] = steps_json(res);
        nlohmann::ordered_json su = res.startup.to_json();
        su["first_known_level_counts_A_S_I"] = res.startup_first;
        m["startup_first_known"] = su;
        meas[speed_names[v]] = m;
      }
      // The one writer of the format (synth); one redraw rate per speed unless fitted per level.
      nlohmann::ordered_json j = synth::perception_json(model, levels, speed_names,
                                                        /*redraw_scalar_when_uniform=*/step_rates != "level" || !step);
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
