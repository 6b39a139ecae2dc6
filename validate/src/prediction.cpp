#include "safescad/validate/prediction.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "safescad/synth/design_space.hpp"

namespace safescad::validation {

synth::Spec with_journey_length(synth::Spec spec, double journey_s) {
  spec.journey_length = synth::number(journey_s);
  synth::validate_spec(spec);
  return spec;
}

synth::Spec with_planning_rate(synth::Spec spec, double mu) {
  spec.planning_rate = synth::number(mu);
  synth::validate_spec(spec);
  return spec;
}

synth::Spec with_mrm(synth::Spec spec, double tau, int phases) {
  spec.mrm = synth::Mrm{synth::number(tau), phases};
  synth::validate_spec(spec);
  return spec;
}

double loop_planning_rate(const LoopDelays& d) noexcept {
  const double s = d.monitor_to_analyse_s + d.analyse_to_plan_s + d.plan_to_execute_s + d.execute_to_monitor_s;
  return s > 1e-3 ? 1.0 / s : 1000.0;
}

Prediction predict(const synth::Spec& spec, const ControllerTable& table, double journey_s, double epsilon) {
  if (!(table.dims == spec.dims))
    throw std::invalid_argument(
        "controller table '" + table.id + "' has dimensions (n=" + std::to_string(table.dims.levels) +
        ", m=" + std::to_string(table.dims.alerts) + ", q=" + std::to_string(table.dims.speeds) + "), the spec '" +
        spec.id + "' has (n=" + std::to_string(spec.dims.levels) + ", m=" + std::to_string(spec.dims.alerts) +
        ", q=" + std::to_string(spec.dims.speeds) + ")");
  const synth::DesignSpace ds(with_journey_length(spec, journey_s));
  synth::Evaluator ev(ds);
  synth::EvalSettings st;
  st.epsilon = epsilon;
  const synth::Options opts(table.options.begin(), table.options.end());
  ds.check(opts);
  const synth::Evaluation e = ev.evaluate(opts, st);
  Prediction p;
  p.value = e.value;
  p.bound = e.bound;
  p.journey_s = journey_s;
  p.spec_id = spec.id;
  p.method = std::string(synth::method_name(e.method)) + (e.fallback_used ? " (uniformisation fallback)" : "");
  p.states = e.states;
  p.planning_rate = spec.planning_rate.value;
  if (ds.has_mrm()) {
    // The loop's journey account has no per-MRM impulse: compare its risk with the state
    // part, and the MRM count separately.
    const synth::MrmMeasures m = ev.mrm_measures(opts, st);
    p.risk_with_impulses = e.value[2];
    p.value[2] = m.risk_state;
    p.bound[2] = m.risk_state_bound;
    p.mrms = m.mrms;
    p.mrms_bound = m.mrms_bound;
    p.takeover_window_s = spec.mrm->window.value;
    p.mrm_phases = spec.mrm->phases;
  }
  return p;
}

MrmComparison compare_mrms(const Prediction& p, const std::vector<JourneyResult>& journeys, double confidence) {
  if (!p.mrms) throw std::invalid_argument("compare_mrms: the prediction has no MRM model");
  MrmComparison c;
  c.predicted = *p.mrms;
  c.bound = p.mrms_bound;
  c.takeover_window_s = p.takeover_window_s;
  c.phases = p.mrm_phases;
  std::vector<double> x;
  for (const auto& j : journeys) {
    x.push_back(static_cast<double>(j.mrms));
    c.total += j.mrms;
  }
  c.measured = summarise(x, confidence);
  return c;
}

nlohmann::json MrmComparison::to_json() const {
  return {{"takeover_window_s", takeover_window_s},    {"phases", phases}, {"predicted", predicted}, {"bound", bound},
          {"measured", validation::to_json(measured)}, {"total", total},   {"inside", inside()}};
}

std::string MrmComparison::line() const {
  char b[256];
  std::snprintf(b, sizeof b,
                "MRMs per journey (MRM model: tau %g s, %d Erlang phases): predicted %.4f, measured %.4f [%.4f, %.4f] "
                "(%llu in all), %s\n",
                takeover_window_s, phases, predicted, measured.mean, measured.lo, measured.hi,
                static_cast<unsigned long long>(total), inside() ? "inside" : "OUTSIDE");
  return b;
}

std::vector<std::string> instance_mismatches(const synth::Spec& spec, const LoopSetup& setup) {
  std::vector<std::string> out;
  auto differ = [](double a, double b) { return std::abs(a - b) > 1e-9 * std::max({1.0, std::abs(a), std::abs(b)}); };
  const Dimensions& d = spec.dims;
  if (!(d == setup.plan.dims)) {
    out.push_back("dimensions: spec (n=" + std::to_string(d.levels) + ", m=" + std::to_string(d.alerts) +
                  ", q=" + std::to_string(d.speeds) + "), planner (n=" + std::to_string(setup.plan.dims.levels) +
                  ", m=" + std::to_string(setup.plan.dims.alerts) + ", q=" + std::to_string(setup.plan.dims.speeds) +
                  ")");
    return out;
  }
  if (d.levels != 3) {
    out.push_back("the simulator's driver has 3 levels, the spec " + std::to_string(d.levels));
    return out;
  }
  static const char* L[] = {"A", "S", "I"};
  for (int a = 0; a < (1 << d.alerts); ++a)
    for (int v = 0; v < d.speeds; ++v)
      for (int from = 0; from < 3; ++from)
        for (int to = 0; to < 3; ++to) {
          if (from == to) continue;
          const double s = spec.driver_rate(from, to, a * d.speeds + v);
          const double m = setup.sim.rates.rate(static_cast<uint32_t>(a), v, from, to);
          if (differ(s, m))
            out.push_back(std::string("driver rate ") + L[from] + "->" + L[to] + " at alerts " + std::to_string(a) +
                          ", speed " + std::to_string(v) + ": spec " + std::to_string(s) + "/s, simulator " +
                          std::to_string(m) + "/s");
        }
  const monitor::Rewards& rw = setup.sim.rewards;
  for (int a = 0; a < (1 << d.alerts); ++a) {
    const double m = static_cast<size_t>(a) < rw.nuisance.size() ? rw.nuisance[static_cast<size_t>(a)] : NAN;
    if (differ(spec.nuisance[static_cast<size_t>(a)].value, m) || std::isnan(m))
      out.push_back("nuisance rate at alerts " + std::to_string(a) + ": spec " +
                    std::to_string(spec.nuisance[static_cast<size_t>(a)].value) + ", monitor " + std::to_string(m));
  }
  for (int l = 0; l < 3; ++l)
    for (int v = 0; v < d.speeds; ++v) {
      const auto& row = rw.risk[static_cast<size_t>(l)];
      const double m = static_cast<size_t>(v) < row.size() ? row[static_cast<size_t>(v)] : NAN;
      const double s = spec.risk[static_cast<size_t>(l * d.speeds + v)].value;
      if (differ(s, m) || std::isnan(m))
        out.push_back(std::string("risk rate at ") + L[l] + ", speed " + std::to_string(v) + ": spec " +
                      std::to_string(s) + ", monitor " + std::to_string(m));
    }
  for (int v = 0; v < d.speeds; ++v) {
    const double s = spec.progress[static_cast<size_t>(v)].value;
    const double m = setup.execute.speeds_kmh[static_cast<size_t>(v)] / 3600.0;
    if (differ(s, m))
      out.push_back("progress at speed " + std::to_string(v) + ": spec " + std::to_string(s) +
                    " km/s, execute set-point " + std::to_string(setup.execute.speeds_kmh[static_cast<size_t>(v)]) +
                    " km/h");
  }
  if (differ(setup.sim.vehicle.initial_speed_kmh, setup.execute.speeds_kmh[0]) ||
      differ(setup.sim.initial.setpoint_kmh, setup.execute.speeds_kmh[0]))
    out.push_back("the vehicle does not start at the nominal set-point (" +
                  std::to_string(setup.execute.speeds_kmh[0]) + " km/h)");
  return out;
}

monitor::DriverRates driver_rates_of(const synth::Spec& spec) {
  const auto& d = spec.dims;
  if (d.levels != 3)
    throw std::invalid_argument("spec " + spec.id + " has " + std::to_string(d.levels) +
                                " levels; the simulated driver has 3 (A, S, I)");
  monitor::DriverRates r(d.alerts, d.speeds);
  for (int a = 0; a < (1 << d.alerts); ++a)
    for (int v = 0; v < d.speeds; ++v)
      for (int from = 0; from < 3; ++from)
        for (int to = 0; to < 3; ++to)
          if (from != to) r.set(static_cast<uint32_t>(a), v, from, to, spec.driver_rate(from, to, a * d.speeds + v));
  return r;
}

}  // namespace safescad::validation
