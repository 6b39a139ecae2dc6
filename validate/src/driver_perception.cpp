#include "safescad/validate/driver_perception.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "safescad/analyse/pipeline.hpp"
#include "safescad/clock.hpp"
#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/source.hpp"
#include "safescad/monitor/vehicle.hpp"
#include "safescad/topics.hpp"

#include "safescad/thread_pool.hpp"

namespace safescad::validation {

namespace {

// The calibration script: every level change once, and returns (as safescad-analyse-eval).
constexpr Level kScript[] = {Level::Attentive, Level::Semi,        Level::Inattentive, Level::Semi,
                             Level::Attentive, Level::Inattentive, Level::Attentive};

int report_index(Level l) noexcept {
  const int i = static_cast<int>(l);
  return i >= 0 && i < 3 ? i : 3;  // UNKNOWN (and anything else) in the last column
}

/// The report a driver usually gets at true level l: the largest count, UNKNOWN read as I
/// (the planner reads it so).
int usual_report(const std::array<uint64_t, 4>& row) noexcept {
  const uint64_t c[3] = {row[0], row[1], row[2] + row[3]};
  return static_cast<int>(std::max_element(c, c + 3) - c);
}

struct Change {
  int from = 0, to = 0;
  /// Journey seconds from the change to the first publication of each report index
  /// (UNKNOWN merged into I), or -1 if it was not published within the segment.
  std::array<double, 3> first{-1, -1, -1};
};

}  // namespace

void CalibrationSettings::validate() const {
  if (!(std::isfinite(segment_s) && segment_s > 0 && segment_s <= 36000))
    throw std::invalid_argument("calibration segment_s = " + std::to_string(segment_s) + " must be in (0, 36000] s");
  if (rounds < 1 || rounds > 1000)
    throw std::invalid_argument("calibration rounds = " + std::to_string(rounds) + " must be in [1, 1000]");
}

nlohmann::json DriverCalibration::to_json() const {
  nlohmann::json speeds = nlohmann::json::array();
  for (size_t v = 0; v < counts.size(); ++v)
    speeds.push_back(
        {{"counts_rows_true_cols_A_S_I_unknown", counts[v]},
         {"lag_mean_s", lag_mean_s[v]},
         {"lag_changes", lag_n[v]},
         {"two_level_changes", two_level[v]},
         {"two_level_via_middle", two_level_via_middle[v]},
         {"redraw_rate", {model.redraw[v * 3].value, model.redraw[v * 3 + 1].value, model.redraw[v * 3 + 2].value}}});
  return {{"seed", seed}, {"speeds", speeds}};
}

DriverCalibration calibrate_driver(const LoopSetup& setup, const synth::Spec& spec, uint64_t journey_seed,
                                   const CalibrationSettings& settings) {
  settings.validate();
  const int n = static_cast<int>(spec.level_names.size());
  const int q = static_cast<int>(spec.speed_names.size());
  if (n != 3)
    throw std::invalid_argument("per-driver calibration needs the loop's 3 levels, the spec has " + std::to_string(n));
  if (static_cast<size_t>(q) != setup.execute.speeds_kmh.size())
    throw std::invalid_argument("the spec has " + std::to_string(q) + " speeds, the execute stage " +
                                std::to_string(setup.execute.speeds_kmh.size()) + " set-points");
  if (!(setup.sim.rate_hz > 0)) throw std::invalid_argument("sensor rate must be > 0 Hz");

  monitor::SimParams journey = setup.sim;
  journey.seed = journey_seed;
  const monitor::DriverTraits traits = monitor::SimSource::driver_traits(journey);
  const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / setup.sim.rate_hz));
  const int64_t segment_ns = seconds_to_ns(settings.segment_s);
  const double settle_s = setup.analyse.window.length_s + 1.0;  // the window refills after a change
  const double period_s = ns_to_seconds(period_ns);

  DriverCalibration out;
  out.seed = journey_seed;
  out.counts.assign(static_cast<size_t>(q), {});
  out.lag_mean_s.assign(static_cast<size_t>(q), 0.0);
  out.lag_n.assign(static_cast<size_t>(q), 0);
  out.steps.assign(static_cast<size_t>(q * 3), 0);
  out.step_time_s.assign(static_cast<size_t>(q * 3), 0.0);
  out.two_level.assign(static_cast<size_t>(q), 0);
  out.two_level_via_middle.assign(static_cast<size_t>(q), 0);
  std::vector<std::vector<Change>> changes(static_cast<size_t>(q));

  for (int v = 0; v < q; ++v) {
    const double kmh = setup.execute.speeds_kmh[static_cast<size_t>(v)];
    monitor::SignalModel sig(setup.sim.signals, traits,
                             journey_seed ^ (settings.noise_salt + static_cast<uint64_t>(v)));
    monitor::VehicleParams vp = setup.sim.vehicle;
    vp.initial_speed_kmh = kmh;
    monitor::VehicleModel car(vp);
    car.set_setpoint(kmh);
    analyse::Pipeline pipe(setup.analyse, setup.make_analyser(), setup.vehicle, 0);
    Stamper stamper;
    int64_t t = 0;
    bool first_sample = true;
    Level prev = Level::Unknown;
    for (int round = 0; round < settings.rounds; ++round) {
      for (Level L : kScript) {
        const bool is_change = prev != Level::Unknown && prev != L;
        Change ch;
        if (is_change) ch.from = static_cast<int>(prev), ch.to = static_cast<int>(L);
        const int64_t start = t;
        for (; t < start + segment_ns; t += period_ns) {
          const double dt = first_sample ? 0.0 : ns_to_seconds(period_ns);
          if (!first_sample) car.advance(dt);
          first_sample = false;
          monitor::Sample s;
          s.t_ns = t;
          sig.physiology(L, s);
          sig.vehicle(car, dt, s);
          s.truth = L;
          msg::SensorSample m{};
          monitor::to_message(s, m);
          copy_bounded(m.vehicle_id, setup.vehicle);
          m.stamp = stamper.next(t);
          const auto a = pipe.on_sample(m, t);
          if (!a) continue;
          const int r = report_index(static_cast<Level>(a->level));
          const double since = ns_to_seconds(t - start);
          if (is_change && ch.first[static_cast<size_t>(std::min(r, 2))] < 0)
            ch.first[static_cast<size_t>(std::min(r, 2))] = since;
          if (since >= settle_s) ++out.counts[static_cast<size_t>(v)][static_cast<size_t>(L)][static_cast<size_t>(r)];
        }
        if (is_change) changes[static_cast<size_t>(v)].push_back(ch);
        prev = L;
      }
    }
  }

  // Lag: from a true change to the first publication of the report this driver usually
  // gets at the new level, over the changes where that report differs from the one usual
  // at the old level (otherwise no change is published to time). A driver read S at both
  // A and S has no lag to measure for A <-> S; one read correctly has every change.
  for (int v = 0; v < q; ++v) {
    const auto& c = out.counts[static_cast<size_t>(v)];
    double sum = 0;
    uint64_t k = 0;
    for (const Change& ch : changes[static_cast<size_t>(v)]) {
      const int to = usual_report(c[static_cast<size_t>(ch.to)]);
      const int from = usual_report(c[static_cast<size_t>(ch.from)]);
      if (to == from) continue;
      const double first = ch.first[static_cast<size_t>(to)];
      // Not published within the segment: count the segment (a lower bound on the lag). At
      // least one sample period (an analyser that answers on the first sample, the oracle,
      // would otherwise get an infinite rate).
      const double lag = first >= 0 ? std::max(first, period_s) : settings.segment_s;
      sum += lag;
      ++k;
      const size_t cell = static_cast<size_t>(v * 3 + ch.to);
      const bool two = std::abs(to - from) == 2;
      const double mid = ch.first[1];
      const bool via_middle = two && mid >= 0 && (first < 0 || mid < first);
      // Redraws the chain needs: one per level passed, but a direct jump is one redraw when
      // the model carries the driver's own fraction of such jumps.
      const bool jumped = two && !via_middle && settings.measured_step_fraction;
      out.steps[cell] += jumped ? 1u : static_cast<uint64_t>(std::abs(to - from));
      out.step_time_s[cell] += lag;
      if (two) {
        ++out.two_level[static_cast<size_t>(v)];
        if (via_middle) ++out.two_level_via_middle[static_cast<size_t>(v)];
      }
    }
    out.lag_n[static_cast<size_t>(v)] = k;
    out.lag_mean_s[static_cast<size_t>(v)] = k ? sum / static_cast<double>(k) : 0.0;
  }
  double pooled = 0;
  uint64_t pooled_n = 0;
  for (int v = 0; v < q; ++v)
    pooled += out.lag_mean_s[static_cast<size_t>(v)] * out.lag_n[static_cast<size_t>(v)],
        pooled_n += out.lag_n[static_cast<size_t>(v)];
  const double fallback = pooled_n ? pooled / static_cast<double>(pooled_n) : setup.analyse.window.length_s;
  for (int v = 0; v < q; ++v)
    if (out.lag_n[static_cast<size_t>(v)] == 0 || !(out.lag_mean_s[static_cast<size_t>(v)] > 0))
      out.lag_mean_s[static_cast<size_t>(v)] = fallback;

  std::vector<std::vector<std::vector<uint64_t>>> counts(static_cast<size_t>(q));
  for (int v = 0; v < q; ++v)
    for (int l = 0; l < 3; ++l)
      counts[static_cast<size_t>(v)].emplace_back(out.counts[static_cast<size_t>(v)][static_cast<size_t>(l)].begin(),
                                                  out.counts[static_cast<size_t>(v)][static_cast<size_t>(l)].end());
  out.model = synth::perception_from_counts(counts, spec, 1.0, setup.analyse.analyser);
  out.model.hold_on_change = true;
  out.model.step_on_change = settings.step;
  if (settings.step && settings.measured_step_fraction)
    for (int v = 0; v < q; ++v) {
      const uint64_t t2 = out.two_level[static_cast<size_t>(v)];
      out.model.step_fraction.push_back(
          t2 ? synth::number(static_cast<double>(out.two_level_via_middle[static_cast<size_t>(v)]) /
                             static_cast<double>(t2))
             : synth::number(1.0));
    }
  for (int v = 0; v < q; ++v)
    for (int l = 0; l < n; ++l) {
      const size_t cell = static_cast<size_t>(v * n + l);
      // Step model: this level's own step rate where steps towards it were seen, else one
      // step per the speed's mean lag.
      const double rate = settings.step && out.steps[cell] > 0 && out.step_time_s[cell] > 0
                              ? static_cast<double>(out.steps[cell]) / out.step_time_s[cell]
                              : 1.0 / out.lag_mean_s[static_cast<size_t>(v)];
      out.model.redraw[cell] = synth::number(rate);
    }
  out.model.description = std::string("per-driver ") +
                          (settings.step ? (settings.measured_step_fraction ? "mixed step" : "step") : "hold") +
                          " model of journey seed " + std::to_string(journey_seed) + "'s driver (" +
                          std::to_string(settings.rounds) + " x A S I S A I A, " + std::to_string(settings.segment_s) +
                          " s segments per speed; safescad-validate --perception per-driver). " + out.model.description;
  return out;
}

std::vector<DriverCalibration> calibrate_drivers(const LoopSetup& setup, const synth::Spec& spec, uint64_t first_seed,
                                                 int count, const CalibrationSettings& settings, int threads) {
  if (count < 1) throw std::invalid_argument("calibrate_drivers: count must be >= 1");
  settings.validate();
  std::vector<DriverCalibration> out(static_cast<size_t>(count));
  ThreadPool(std::min(threads, count)).run(count, [&](int, int i) {
    out[static_cast<size_t>(i)] = calibrate_driver(setup, spec, first_seed + static_cast<uint64_t>(i), settings);
  });
  return out;
}

}  // namespace safescad::validation
