// safescad-dnn-tail: why the dnn analyser misreads some drivers in the closed loop
// (docs/dnn.md, "Who is misread, and why"). Runs journeys of the in-process loop
// (validate's InProcessLoop, the same stage libraries) with the configured dnn analyser
// wrapped in a probe that sees every window: the features, the true level, the network's
// level before and after the lowering rule, the robust flag, whether an MRM runs. Prints
// one CSV line per journey (the driver's traits beside the journey's errors) and a
// summary: error by trait band, by feature-range excursion, by robustness, during and
// after MRMs. Numbers, not a test (conventions: tools print).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "safescad/analyse/dnn.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/learn/data.hpp"
#include "safescad/monitor/source.hpp"
#include "safescad/result.hpp"
#include "safescad/thread_pool.hpp"
#include "safescad/validate/loop.hpp"

using namespace safescad;
namespace dnn = safescad::analyse::dnn;

namespace {

constexpr int kF = analyse::kFeatureCount;

struct JourneyStats {
  uint64_t seed = 0;
  double zp = 0, zh = 0, zs = 0, zf = 0, arousal = 0;
  uint64_t n = 0, right = 0, two_off = 0, low = 0, high = 0, unknown = 0;
  uint64_t raw_right = 0;      // the network's level before the lowering rule equals the truth (undebounced)
  uint64_t lowered_right = 0;  // ... after it (undebounced)
  uint64_t not_robust = 0;     // the lowering rule applied
  uint64_t lowered_wrong = 0;  // raw level right, lowered level wrong
  uint64_t out_of_range = 0, out_of_range_wrong = 0;
  std::array<uint64_t, kF> feature_out{};  // windows with this feature outside the training range
  uint64_t mrm_n = 0, mrm_right = 0, mrm_true_a = 0, mrm_true_a_read_a = 0;
  uint64_t after_n = 0, after_right = 0;          // the 60 s after an MRM ended
  uint64_t speed_low_n = 0, speed_low_right = 0;  // speed feature below the training range
  double nuisance = 0, time_in_mrm_s = 0;
  uint64_t mrms = 0;
};

struct Range {
  std::array<double, kF> lo{}, hi{};
};

struct Shared {
  bool mrm = false;
  int64_t mrm_end_ns = -1;
};

class Probe final : public analyse::Analyser {
 public:
  Probe(std::unique_ptr<analyse::Analyser> inner, const Range& range, JourneyStats* st, Shared* sh)
      : inner_(std::move(inner)), d_(dynamic_cast<dnn::DnnAnalyser*>(inner_.get())), range_(range), st_(st), sh_(sh) {
    if (!d_) throw StartupError("safescad-dnn-tail: the configured analyser is not dnn");
  }
  std::string_view name() const noexcept override { return inner_->name(); }
  std::string model_version() const override { return inner_->model_version(); }
  void reset() noexcept override { inner_->reset(); }
  analyse::Assessment assess(const analyse::Features& f, const msg::SensorSample& latest) noexcept override {
    const analyse::Assessment a = inner_->assess(f, latest);
    if (!latest.truth_valid) return a;
    const int truth = analyse::raw_true_level(latest);
    if (truth < 0 || truth > 2) return a;
    JourneyStats& s = *st_;
    ++s.n;
    const int rep = static_cast<int>(a.level);
    // The planner reads unknown as the least attentive level.
    const int eff = a.level == Level::Unknown ? 2 : rep;
    s.unknown += a.level == Level::Unknown;
    s.right += eff == truth;
    s.two_off += std::abs(eff - truth) == 2;
    s.low += eff > truth;
    s.high += eff < truth;
    const dnn::Model& m = d_->model();
    analyse::Features g = f;  // what the network sees: after the driver's baseline, if the model has one
    d_->baseline().apply(g);
    const dnn::Input xn = m.normalise(g);
    const dnn::Decision dec = d_->int8().decide(xn);
    const bool speed_known = f.available(analyse::Feature::SpeedMeanKmh);
    const dnn::AttentivenessThresholds t;
    const double speed = speed_known ? f[analyse::Feature::SpeedMeanKmh] : t.speeds_kmh[1];
    const int raw = static_cast<int>(dnn::attentiveness(dec, m.labels, speed, true, t));
    const int low = static_cast<int>(dnn::attentiveness(dec, m.labels, speed, a.robust, t));
    s.raw_right += raw == truth;
    s.lowered_right += low == truth;
    s.not_robust += !a.robust;
    s.lowered_wrong += raw == truth && low != truth;
    bool out = false;
    for (int i = 0; i < kF; ++i) {
      if (f.support[static_cast<size_t>(i)] == 0) continue;
      const double v = f.value[static_cast<size_t>(i)];
      if (v < range_.lo[static_cast<size_t>(i)] || v > range_.hi[static_cast<size_t>(i)]) {
        out = true;
        ++s.feature_out[static_cast<size_t>(i)];
      }
    }
    s.out_of_range += out;
    s.out_of_range_wrong += out && eff != truth;
    if (speed_known && speed < range_.lo[static_cast<size_t>(analyse::Feature::SpeedMeanKmh)]) {
      ++s.speed_low_n;
      s.speed_low_right += eff == truth;
    }
    if (sh_->mrm) {
      ++s.mrm_n;
      s.mrm_right += eff == truth;
      s.mrm_true_a += truth == 0;
      s.mrm_true_a_read_a += truth == 0 && raw == 0;
    } else if (sh_->mrm_end_ns >= 0 && latest.stamp.sim_ns - sh_->mrm_end_ns < 60'000'000'000LL) {
      ++s.after_n;
      s.after_right += eff == truth;
    }
    return a;
  }

 private:
  std::unique_ptr<analyse::Analyser> inner_;
  dnn::DnnAnalyser* d_;
  Range range_;
  JourneyStats* st_;
  Shared* sh_;
};

Range training_range(int drivers, uint64_t seed, double stop_share) {
  learn::GeneratorSettings g;
  g.stop_share = stop_share;
  g.drivers = drivers;
  g.seconds_per_driver = 600;
  g.seed = seed;
  const std::vector<learn::Row> rows = learn::generate(g);
  Range r;
  for (int i = 0; i < kF; ++i) {
    std::vector<double> v;
    for (const auto& row : rows)
      if (std::isfinite(row.x[static_cast<size_t>(i)])) v.push_back(row.x[static_cast<size_t>(i)]);
    std::sort(v.begin(), v.end());
    r.lo[static_cast<size_t>(i)] = v.empty() ? 0 : v.front();
    r.hi[static_cast<size_t>(i)] = v.empty() ? 0 : v.back();
  }
  return r;
}

double pct(uint64_t a, uint64_t b) { return b ? 100.0 * static_cast<double>(a) / static_cast<double>(b) : NAN; }

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

}  // namespace

int main(int argc, char** argv) {
  int journeys = 40, threads = 2, range_drivers = 200;
  double range_stop_share = 0.0;
  uint64_t seed = 1;
  double journey_s = 14400, tau = 15;
  std::string config_dir, csv;
  CLI::App app{"safescad-dnn-tail: per-driver diagnosis of the dnn analyser in the in-process loop (docs/dnn.md)"};
  app.add_option("--journeys", journeys, "journeys (default 40)")->check(CLI::Range(1, 100000));
  app.add_option("--seed", seed, "seed of the first journey (default 1)");
  app.add_option("--journey", journey_s, "journey length in s (default 14400)")->check(CLI::Range(10.0, 1e7));
  app.add_option("--takeover-window", tau, "take-over window tau in s (default 15)")->check(CLI::Range(0.1, 1e6));
  app.add_option("--config-dir", config_dir, "stage configuration directory (default: built-in defaults)");
  app.add_option("--threads", threads, "worker threads (default 2)")->check(CLI::Range(1, 64));
  app.add_option("--range-drivers", range_drivers,
                 "training-range drivers (generator seed 1, 600 s each; default 200, the shipped training set)")
      ->check(CLI::Range(1, 10000));
  app.add_option("--range-stop-share", range_stop_share,
                 "the training set's --stop-share (default 0, the takeover-v2 data)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--csv", csv, "write the per-journey table to this file");
  CLI11_PARSE(app, argc, argv);
  try {
    validation::LoopSetup setup = validation::load_loop_setup(config_dir, "dnn", default_table(), journey_s, 100);
    setup.execute.takeover_window_s = tau;
    const Range range = training_range(range_drivers, 1, range_stop_share);
    std::vector<JourneyStats> st(static_cast<size_t>(journeys));
    ThreadPool(std::min(threads, journeys)).run(journeys, [&](int, int i) {
      JourneyStats& s = st[static_cast<size_t>(i)];
      s.seed = seed + static_cast<uint64_t>(i);
      validation::LoopSetup ls = setup;
      Shared sh;
      auto make = setup.make_analyser;
      ls.make_analyser = [&]() -> std::unique_ptr<analyse::Analyser> {
        return std::make_unique<Probe>(make(), range, &s, &sh);
      };
      validation::InProcessLoop loop(ls, s.seed);
      double mrm_start = 0;
      loop.on_command = [&](double t, const monitor::Command& c) {
        if (c.mrm && !sh.mrm) mrm_start = t;
        if (!c.mrm && sh.mrm) sh.mrm_end_ns = static_cast<int64_t>(t * 1e9), s.time_in_mrm_s += t - mrm_start;
        sh.mrm = c.mrm;
      };
      const validation::JourneyResult r = loop.finish();
      if (sh.mrm) s.time_in_mrm_s += journey_s - mrm_start;
      monitor::SimParams p = setup.sim;
      p.seed = s.seed;
      const monitor::DriverTraits tr = monitor::SimSource::driver_traits(p);
      const monitor::SignalParams& sp = setup.sim.signals;
      s.zp = tr.pupil_mm / sp.driver_pupil_sd_mm;
      s.zh = tr.heart_rate_bpm / sp.driver_hr_sd_bpm;
      s.zs = tr.skin_conductance_us / sp.driver_sc_sd_us;
      s.zf = tr.fixation_ms / sp.driver_fixation_sd_ms;
      s.arousal = 0.5 * s.zh + 0.5 * s.zs;
      s.nuisance = r.nuisance;
      s.mrms = r.mrms;
    });

    std::FILE* out = csv.empty() ? nullptr : std::fopen(csv.c_str(), "w");
    if (!csv.empty() && !out) throw StartupError("cannot write " + csv);
    if (out)
      std::fprintf(out,
                   "seed,z_pupil,z_hr,z_sc,z_fix,arousal,accuracy,two_off,read_low,read_high,raw_accuracy,"
                   "not_robust,lowered_wrong,out_of_range,mrm_share,mrm_accuracy,mrm_true_a_raw_a,after_mrm_accuracy,"
                   "nuisance,mrms,time_in_mrm_s\n");
    for (const auto& s : st)
      if (out)
        std::fprintf(out,
                     "%llu,%.3f,%.3f,%.3f,%.3f,%.3f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.1f,%"
                     "llu,%.0f\n",
                     static_cast<unsigned long long>(s.seed), s.zp, s.zh, s.zs, s.zf, s.arousal, pct(s.right, s.n),
                     pct(s.two_off, s.n), pct(s.low, s.n), pct(s.high, s.n), pct(s.raw_right, s.n),
                     pct(s.not_robust, s.n), pct(s.lowered_wrong, s.n), pct(s.out_of_range, s.n), pct(s.mrm_n, s.n),
                     pct(s.mrm_right, s.mrm_n), pct(s.mrm_true_a_read_a, s.mrm_true_a), pct(s.after_right, s.after_n),
                     s.nuisance, static_cast<unsigned long long>(s.mrms), s.time_in_mrm_s);
    if (out) std::fclose(out);

    JourneyStats tot;
    for (const auto& s : st) {
      tot.n += s.n, tot.right += s.right, tot.two_off += s.two_off, tot.low += s.low, tot.high += s.high;
      tot.raw_right += s.raw_right, tot.lowered_right += s.lowered_right, tot.not_robust += s.not_robust;
      tot.lowered_wrong += s.lowered_wrong, tot.out_of_range += s.out_of_range;
      tot.out_of_range_wrong += s.out_of_range_wrong, tot.mrm_n += s.mrm_n, tot.mrm_right += s.mrm_right;
      tot.mrm_true_a += s.mrm_true_a, tot.mrm_true_a_read_a += s.mrm_true_a_read_a;
      tot.after_n += s.after_n, tot.after_right += s.after_right;
      tot.speed_low_n += s.speed_low_n, tot.speed_low_right += s.speed_low_right;
      for (int i = 0; i < kF; ++i) tot.feature_out[static_cast<size_t>(i)] += s.feature_out[static_cast<size_t>(i)];
    }
    std::printf("journeys %d (seeds %llu..), %g s, tau %g s: %llu windows\n", journeys,
                static_cast<unsigned long long>(seed), journey_s, tau, static_cast<unsigned long long>(tot.n));
    std::printf(
        "accuracy %.1f %% (published, debounced; unknown counted as I), two levels off %.2f %%, read low %.1f %%, "
        "read high %.1f %%\n",
        pct(tot.right, tot.n), pct(tot.two_off, tot.n), pct(tot.low, tot.n), pct(tot.high, tot.n));
    std::printf(
        "undebounced: network level %.1f %% right before the lowering rule, %.1f %% after; not robust %.1f %%; "
        "right only without the lowering %.2f %%\n",
        pct(tot.raw_right, tot.n), pct(tot.lowered_right, tot.n), pct(tot.not_robust, tot.n),
        pct(tot.lowered_wrong, tot.n));
    std::printf("outside the training range (any feature): %.2f %% of windows, wrong there %.1f %%\n",
                pct(tot.out_of_range, tot.n), pct(tot.out_of_range_wrong, tot.out_of_range));
    for (int i = 0; i < kF; ++i)
      if (tot.feature_out[static_cast<size_t>(i)])
        std::printf("  %-26s %.2f %% of windows outside [%.4g, %.4g]\n",
                    std::string(analyse::feature_name(static_cast<analyse::Feature>(i))).c_str(),
                    pct(tot.feature_out[static_cast<size_t>(i)], tot.n), range.lo[static_cast<size_t>(i)],
                    range.hi[static_cast<size_t>(i)]);
    std::printf("speed below the training range: %.2f %% of windows, right %.1f %%\n", pct(tot.speed_low_n, tot.n),
                pct(tot.speed_low_right, tot.speed_low_n));
    std::printf(
        "during MRMs: %.2f %% of windows, right %.1f %%; true A read A by the network %.1f %%; the 60 s after: "
        "right %.1f %%\n",
        pct(tot.mrm_n, tot.n), pct(tot.mrm_right, tot.mrm_n), pct(tot.mrm_true_a_read_a, tot.mrm_true_a),
        pct(tot.after_right, tot.after_n));
    // Error against the driver's arousal trait (the label model's inverted U) and the pupil trait.
    std::printf("by |arousal| (0.5 z_hr + 0.5 z_sc):\n");
    for (double b : {0.0, 0.5, 1.0, 1.5}) {
      std::vector<double> acc, two, nui;
      for (const auto& s : st)
        if (std::fabs(s.arousal) >= b && std::fabs(s.arousal) < b + 0.5)
          acc.push_back(pct(s.right, s.n)), two.push_back(pct(s.two_off, s.n)), nui.push_back(s.nuisance);
      if (acc.empty()) continue;
      double m = 0;
      for (double x : acc) m += x / static_cast<double>(acc.size());
      std::printf(
          "  [%.1f, %.1f): %zu journeys, accuracy mean %.1f %% min %.1f %%, two off max %.1f %%, nuisance "
          "median %.0f max %.0f\n",
          b, b + 0.5, acc.size(), m, quantile(acc, 0), quantile(two, 1), quantile(nui, 0.5), quantile(nui, 1));
    }
    std::printf("by z_pupil:\n");
    for (double b : {-4.0, -2.0, -1.0, 0.0, 1.0, 2.0}) {
      const double e = b == -4.0 ? -2.0 : (b == 2.0 ? 4.0 : b + 1.0);
      std::vector<double> acc, nui;
      for (const auto& s : st)
        if (s.zp >= b && s.zp < e) acc.push_back(pct(s.right, s.n)), nui.push_back(s.nuisance);
      if (acc.empty()) continue;
      double m = 0;
      for (double x : acc) m += x / static_cast<double>(acc.size());
      std::printf("  [%.0f, %.0f): %zu journeys, accuracy mean %.1f %% min %.1f %%, nuisance median %.0f max %.0f\n", b,
                  e, acc.size(), m, quantile(acc, 0), quantile(nui, 0.5), quantile(nui, 1));
    }
    std::vector<double> nui, two;
    for (const auto& s : st) nui.push_back(s.nuisance), two.push_back(pct(s.two_off, s.n));
    std::printf(
        "nuisance median %.0f p95 %.0f max %.0f (p95/median %.2f); two levels off median %.2f %% p95 %.2f %% max "
        "%.2f %%\n",
        quantile(nui, 0.5), quantile(nui, 0.95), quantile(nui, 1), quantile(nui, 0.95) / quantile(nui, 0.5),
        quantile(two, 0.5), quantile(two, 0.95), quantile(two, 1));
    std::vector<const JourneyStats*> worst;
    for (const auto& s : st) worst.push_back(&s);
    std::sort(worst.begin(), worst.end(), [](auto a, auto b) { return a->nuisance > b->nuisance; });
    std::printf("worst journeys by nuisance:\n");
    for (size_t i = 0; i < std::min<size_t>(8, worst.size()); ++i) {
      const JourneyStats& s = *worst[i];
      std::printf(
          "  seed %llu: nuisance %.0f, accuracy %.1f %%, two off %.1f %%, raw %.1f %%, not robust %.1f %%, "
          "out of range %.1f %%, MRMs %llu (%.0f s in MRM, right there %.1f %%), z_p %.2f z_h %.2f z_s %.2f "
          "z_f %.2f a %.2f\n",
          static_cast<unsigned long long>(s.seed), s.nuisance, pct(s.right, s.n), pct(s.two_off, s.n),
          pct(s.raw_right, s.n), pct(s.not_robust, s.n), pct(s.out_of_range, s.n),
          static_cast<unsigned long long>(s.mrms), s.time_in_mrm_s, pct(s.mrm_right, s.mrm_n), s.zp, s.zh, s.zs, s.zf,
          s.arousal);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-dnn-tail: %s\n", e.what());
    return 1;
  }
}
