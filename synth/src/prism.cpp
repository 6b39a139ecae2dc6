// The design space in the PRISM language (CTMC) with its CSL properties, for checking the
// evaluator against PRISM or Storm (docs/synthesis.md).
#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "safescad/synth/export.hpp"

namespace safescad::synth {

namespace {
std::string prism_number(const Number& x) {
  if (!x.text.empty()) return x.text;
  std::ostringstream o;
  o << std::setprecision(17) << x.value;
  return o.str();
}

// The reward structures: nuisance by the alerts, progress by the speed (none during an MRM:
// the car stops), risk by the true level and speed; with MRMs also the per-MRM risk impulse
// and the MRM count, both on the [mrm] action.
void prism_rewards(const Spec& s, bool mrm, std::ostringstream& m) {
  const int n = s.dims.levels, q = s.dims.speeds, C = s.alert_sets() * q;
  m << "rewards \"nuisance\"\n";
  for (int k = 0; k < C; ++k)
    if (s.nuisance[static_cast<size_t>(k / q)].value != 0)
      m << "  k=" << k << " : " << prism_number(s.nuisance[static_cast<size_t>(k / q)]) << ";\n";
  m << "endrewards\n\nrewards \"progress\"\n";
  for (int k = 0; k < C; ++k)
    if (s.progress[static_cast<size_t>(k % q)].value != 0)
      m << "  " << (mrm ? "!z & " : "") << "k=" << k << " : " << prism_number(s.progress[static_cast<size_t>(k % q)])
        << ";\n";
  m << "endrewards\n\nrewards \"risk\"\n";
  for (int l = 0; l < n; ++l)
    for (int k = 0; k < C; ++k) {
      const Number& r = s.risk[static_cast<size_t>(l * q + k % q)];
      if (r.value != 0) m << "  l=" << l << " & k=" << k << " : " << prism_number(r) << ";\n";
    }
  if (mrm && s.risk_mrm.value != 0) m << "  [mrm] true : " << prism_number(s.risk_mrm) << ";\n";
  m << "endrewards\n";
  if (mrm) m << "\nrewards \"mrms\"\n  [mrm] true : 1;\nendrewards\n";
}
}  // namespace

namespace {
// on_change = "step" with a step fraction (docs/synthesis.md): its constants sf_<speed> (the
// probability of one level for a draw two or more levels away) and sj_<speed> = 1 - sf.
void prism_step_fraction_constants(const Perception& pm, const Spec& s, std::ostringstream& m) {
  if (!pm.step_on_change || pm.step_fraction.empty()) return;
  for (int v = 0; v < s.dims.speeds; ++v) {
    const std::string& sp = s.speed_names[static_cast<size_t>(v)];
    m << "const double sf_" << sp << " = " << prism_number(pm.step_fraction[static_cast<size_t>(v)])
      << "; // step_fraction: a redraw two or more levels away moves the report one level\n";
    m << "const double sj_" << sp << " = 1 - sf_" << sp
      << "; // ... and jumps to the drawn level with this probability\n";
  }
}
// The updates of the redraw of x from report r at speed v: {rate factor, new report}. Without
// "step" straight to x; with it one level towards x, or for a draw two or more levels away
// split by the step fraction: one level at sf, to x at sj (a zero share is left out).
std::vector<std::pair<std::string, int>> prism_redraw_updates(const Perception& pm, const Spec& s, int v, int r,
                                                              int x) {
  if (!pm.step_on_change) return {{"", x}};
  const int one = r + (x > r ? 1 : -1);
  if (pm.step_fraction.empty() || std::abs(x - r) < 2) return {{"", one}};
  const std::string& sp = s.speed_names[static_cast<size_t>(v)];
  const double f = pm.step_fraction_at(v);
  std::vector<std::pair<std::string, int>> out;
  if (f > 0) out.push_back({"*sf_" + sp, one});
  if (f < 1) out.push_back({"*sj_" + sp, x});
  return out;
}

// The perception model's constants: p_<speed>_<true>_<reported> and kappa_<speed>_<true>.
std::string prism_report_name(const Spec& s, int v, int l, int r) {
  return "p_" + s.speed_names[static_cast<size_t>(v)] + "_" + s.level_names[static_cast<size_t>(l)] + "_" +
         s.level_names[static_cast<size_t>(r)];
}
std::string prism_redraw_name(const Spec& s, int v, int l) {
  return "kappa_" + s.speed_names[static_cast<size_t>(v)] + "_" + s.level_names[static_cast<size_t>(l)];
}

// Every P(reported | true, speed), each redraw rate and the step fractions, as constants;
// for the perception model with and without the MRM.
void prism_perception_constants(const Perception& pm, const Spec& s, std::ostringstream& m) {
  const int n = s.dims.levels, q = s.dims.speeds;
  for (int v = 0; v < q; ++v)
    for (int l = 0; l < n; ++l) {
      double sum = 0;
      for (int r = 0; r < n; ++r) sum += pm.confusion[static_cast<size_t>((v * n + l) * n + r)].value;
      for (int r = 0; r < n; ++r) {
        const Number& x = pm.confusion[static_cast<size_t>((v * n + l) * n + r)];
        // Exactly the written number when the row sums to 1; otherwise the normalised value.
        m << "const double " << prism_report_name(s, v, l, r) << " = "
          << (sum == 1.0 ? prism_number(x) : prism_number(Number{pm.probability(n, v, l, r), ""})) << "; // P(reported "
          << s.level_names[static_cast<size_t>(r)] << " | true " << s.level_names[static_cast<size_t>(l)] << ", speed "
          << s.speed_names[static_cast<size_t>(v)] << ")\n";
      }
      m << "const double " << prism_redraw_name(s, v, l) << " = "
        << prism_number(pm.redraw[static_cast<size_t>(v * n + l)])
        << "; // redraw rate of the report while the true level stays\n";
    }
  prism_step_fraction_constants(pm, s, m);
}

// The perception-aware commands outside an MRM (docs/synthesis.md, "Perception"): driver
// changes, the report's redraws, the timer, the attentive reset and the options, all by the
// reported level r. With `mrm` (prism_mrm_perceived_commands) each is guarded by !z, and a
// report change also restarts the take-over timer (j'=0).
template <class P, class Kn>
void prism_perceived_commands(const DesignSpace& ds, std::ostringstream& m, P&& pname, Kn&& kname, bool mrm) {
  const Spec& s = ds.spec();
  const Perception& pm = *s.perception;
  const int n = s.dims.levels, C = ds.combinations(), q = s.dims.speeds;
  const char* z = mrm ? "!z & " : "";
  const char* restart = mrm ? " & (j'=0)" : "";
  if (mrm)
    m << (pm.hold_on_change
              ? "  // driver changes; the report lags: unchanged (and so the timer)\n"
              : "  // driver changes; the report is redrawn from the new level's row, a changed report wakes the"
                " controller and restarts or resets the timer\n");
  else
    m << (pm.hold_on_change
              ? (pm.step_on_change
                     ? "  // driver changes; the report lags (on_change = step): unchanged until the next redraw\n"
                     : "  // driver changes; the report lags (on_change = hold): unchanged until the next redraw\n")
              : "  // driver changes; the report is redrawn from the new level's row, a changed report wakes the "
                "controller\n");
  for (int f = 0; f < n; ++f)
    for (int t = 0; t < n; ++t) {
      if (f == t) continue;
      for (int k = 0; k < C; ++k) {
        const int a = k / q, v = k % q;
        const Number& rate = s.driver[static_cast<size_t>(((f * n + t) * s.alert_sets() + a) * q + v)];
        if (rate.value <= 0) continue;
        if (pm.hold_on_change) {  // the report lags: unchanged, the controller stays idle
          m << "  [] " << z << "l=" << f << " & k=" << k << " & !c -> " << prism_number(rate) << " : (l'=" << t
            << ");\n";
          continue;
        }
        for (int r = 0; r < n; ++r)
          for (int x = 0; x < n; ++x) {
            if (!(pm.probability(n, v, t, x) > 0)) continue;
            m << "  [] " << z << "l=" << f << " & r=" << r << " & k=" << k << " & !c -> (" << prism_number(rate) << ")*"
              << pname(v, t, x) << " : (l'=" << t << ")";
            if (x != r) m << " & (r'=" << x << ") & (c'=true)" << restart;
            m << ";\n";
          }
      }
    }
  if (mrm)
    m << "  // the report is redrawn while the true level stays; a change wakes the controller, phase 0\n";
  else
    m << (pm.step_on_change ? (pm.step_fraction.empty() ? "  // the report is redrawn while the true level stays "
                                                          "(on_change = step): it moves one level towards the"
                                                          " drawn level x; a change wakes the controller\n"
                                                        : "  // the report is redrawn while the true level stays "
                                                          "(on_change = step): it moves one level towards the"
                                                          " drawn level x, or for x two or more levels away\n  // one "
                                                          "level at sf and to x at sj; a change wakes"
                                                          " the controller\n")
                            : "  // the report is redrawn while the true level stays; a change wakes the controller\n");
  for (int l = 0; l < n; ++l)
    for (int k = 0; k < C; ++k) {
      const int v = k % q;
      if (!(pm.redraw_rate(n, v, l) > 0)) continue;
      for (int r = 0; r < n; ++r)
        for (int x = 0; x < n; ++x)
          if (x != r && pm.probability(n, v, l, x) > 0)
            for (const auto& [factor, to] : prism_redraw_updates(pm, s, v, r, x))
              m << "  [] " << z << "l=" << l << " & r=" << r << " & k=" << k << " & !c -> " << kname(v, l) << "*"
                << pname(v, l, x) << factor << " : (r'=" << to << ") & (c'=true)" << restart << ";\n";
    }
  m << "  // timer while the reported level is not attentive\n  [] " << z << "r>0 & !c -> theta : (c'=true);\n";
  m << "  // attentive (as reported) reset\n  [] " << z << "r=0 & c -> mu : (k'=0) & (c'=false);\n";
  m << "  // controller options, by the reported level\n";
  for (int l = 1; l < n; ++l)
    for (int k = 0; k < C; ++k)
      m << "  [] " << z << "r=" << l << " & k=" << k << " & c -> mu : (k'=o_" << (l - 1) * C + k + 1
        << ") & (c'=false);\n";
}

// The perception-aware design space (docs/synthesis.md, "Perception"): variable r is the
// reported level. Probabilities are constants p_<speed>_<true>_<reported> (normalised
// to row sum 1 exactly as the evaluator uses them), redraw rates kappa_<speed>_<true>.
std::string prism_perception_model(const DesignSpace& ds, const Options* controller) {
  const Spec& s = ds.spec();
  const Perception& pm = *s.perception;
  const int n = s.dims.levels, C = ds.combinations();
  std::ostringstream m;
  m << "// Safe-SCAD controller design space for spec '" << s.id << "' with the perception model of analyser '"
    << pm.analyser
    << "'\n// (generated by safescad-synth export-prism). States (l, r, k, c): l true attentiveness level"
    << " (0 = " << s.level_names[0]
    << "),\n// r level reported by the analyser (the controller acts on it), k = index(a, v) ="
    << " (a1..am) * q + v, c = controller active.\n// Options o_1..o_" << ds.option_count()
    << " in parameter order (reported levels 1..n-1, combinations 0..C-1).\nctmc\n\n";
  m << "const double T = " << prism_number(s.journey_length) << "; // journey length (s)\n";
  m << "const double mu = " << prism_number(s.planning_rate) << "; // planning rate\n";
  m << "const double theta = " << prism_number(s.timer_rate) << "; // timer rate\n\n";
  auto pname = [&](int v, int l, int r) { return prism_report_name(s, v, l, r); };
  auto kname = [&](int v, int l) { return prism_redraw_name(s, v, l); };
  prism_perception_constants(pm, s, m);
  m << "\n";
  for (int l = 1; l < n; ++l)
    for (int k = 0; k < C; ++k) {
      const int idx = (l - 1) * C + k;
      m << "const int o_" << idx + 1;
      if (controller) m << " = " << (*controller)[static_cast<size_t>(idx)];
      m << "; // reported level " << s.level_names[static_cast<size_t>(l)] << ", combination " << k << " ("
        << s.combination_name(k) << ")\n";
    }
  m << "\nmodule safescad\n";
  m << "  l : [0.." << n - 1 << "] init 0;\n  r : [0.." << n - 1 << "] init 0;\n  k : [0.." << C - 1
    << "] init 0;\n  c : bool init false;\n\n";
  prism_perceived_commands(ds, m, pname, kname, false);
  m << "endmodule\n\n";
  return m.str();
}
}  // namespace

namespace {
// The design space with the take-over window and its MRM (docs/synthesis.md, "Minimum-risk
// manoeuvres"): the timer phase is the counter j (0..K-1), z the MRM. With a perception model
// also r, the reported level, as in prism_perception_model; the timer follows r.
// In an MRM, k = C-1 (all alerts, lowest speed) and c = false; an MRM starts by the action
// [mrm] (transition rewards: risk_mrm per MRM, and the count "mrms").
template <class P, class Kn>
void prism_mrm_perceived_commands(const DesignSpace& ds, std::ostringstream& m, P&& pname, Kn&& kname) {
  const Spec& s = ds.spec();
  const Perception& pm = *s.perception;
  const int n = s.dims.levels, C = ds.combinations(), q = s.dims.speeds, L = n - 1;
  const int vM = q - 1, kM = C - 1;
  const char* end = " & (z'=false) & (k'=0) & (c'=true)";  // the report attentive: the MRM ends in the reset
  prism_perceived_commands(ds, m, pname, kname, true);
  m << "  // take-over timer while the reported level is " << L
    << " (whatever the controller does) and the MRM's start\n";
  m << "  [] !z & r=" << L << " & j<K-1 -> nu : (j'=j+1);\n";
  m << "  [mrm] !z & r=" << L << " & j=K-1 -> nu : (z'=true) & (j'=0) & (k'=" << kM << ") & (c'=false);\n";
  m << "  // during the MRM: all alerts at the lowest speed; the report follows the same rules; attentive ends it\n";
  for (int f = 0; f < n; ++f)
    for (int t = 0; t < n; ++t) {
      if (f == t) continue;
      const Number& rate = s.driver[static_cast<size_t>(((f * n + t) * s.alert_sets() + kM / q) * q + vM)];
      if (rate.value <= 0) continue;
      if (pm.hold_on_change) {
        m << "  [] z & l=" << f << " -> " << prism_number(rate) << " : (l'=" << t << ");\n";
        continue;
      }
      for (int r = 1; r < n; ++r)
        for (int x = 0; x < n; ++x) {
          if (!(pm.probability(n, vM, t, x) > 0)) continue;
          m << "  [] z & l=" << f << " & r=" << r << " -> (" << prism_number(rate) << ")*" << pname(vM, t, x)
            << " : (l'=" << t << ") & (r'=" << x << ")" << (x == 0 ? end : "") << ";\n";
        }
    }
  for (int l = 0; l < n; ++l) {
    if (!(pm.redraw_rate(n, vM, l) > 0)) continue;
    for (int r = 1; r < n; ++r)
      for (int x = 0; x < n; ++x) {
        if (x == r || !(pm.probability(n, vM, l, x) > 0)) continue;
        for (const auto& [factor, to] : prism_redraw_updates(pm, s, vM, r, x))
          m << "  [] z & l=" << l << " & r=" << r << " -> " << kname(vM, l) << "*" << pname(vM, l, x) << factor
            << " : (r'=" << to << ")" << (to == 0 ? end : "") << ";\n";
      }
  }
}

std::string prism_mrm_model(const DesignSpace& ds, const Options* controller) {
  const Spec& s = ds.spec();
  const int n = s.dims.levels, C = ds.combinations(), q = s.dims.speeds, L = n - 1, K = ds.mrm_phases();
  std::ostringstream m;
  m << "// Safe-SCAD controller design space for spec '" << s.id << "' with the take-over window and its minimum-risk"
    << " manoeuvre\n// (generated by safescad-synth export-prism). States (l, k, c, j, z): l attentiveness level (0 = "
    << s.level_names[0]
    << "),\n// k = index(a, v) = (a1..am) * q + v, c = controller active, j = phase of the take-over"
    << " timer (Erlang, K = " << K << " phases\n// of rate nu = K / tau, running while l = " << L
    << "), z = minimum-risk manoeuvre (then k = " << C - 1 << ": all alerts, lowest speed; progress 0).\n"
    << (ds.perceived() ? "// With the perception model of analyser '" + s.perception->analyser +
                             "': r is the reported level; the controller, the timer and the MRM's end follow it.\n"
                       : std::string())
    << "// Options o_1..o_" << ds.option_count()
    << " in parameter order (levels 1..n-1, combinations 0..C-1).\nctmc\n\n";
  m << "const double T = " << prism_number(s.journey_length) << "; // journey length (s)\n";
  m << "const double mu = " << prism_number(s.planning_rate) << "; // planning rate\n";
  m << "const double theta = " << prism_number(s.timer_rate) << "; // timer rate\n";
  m << "const double tau = " << prism_number(s.mrm->window) << "; // take-over window (s)\n";
  m << "const int K = " << K << "; // Erlang phases of the window\n";
  m << "const double nu = K / tau; // phase rate\n\n";
  const bool per = ds.perceived();
  auto pname = [&](int v, int l, int r) { return prism_report_name(s, v, l, r); };
  auto kname = [&](int v, int l) { return prism_redraw_name(s, v, l); };
  if (per) {
    prism_perception_constants(*s.perception, s, m);
    m << "\n";
  }
  for (int l = 1; l < n; ++l)
    for (int k = 0; k < C; ++k) {
      const int idx = (l - 1) * C + k;
      m << "const int o_" << idx + 1;
      if (controller) m << " = " << (*controller)[static_cast<size_t>(idx)];
      m << "; // level " << s.level_names[static_cast<size_t>(l)] << ", combination " << k << " ("
        << s.combination_name(k) << ")\n";
    }
  m << "\nmodule safescad\n";
  m << "  l : [0.." << n - 1 << "] init 0;\n";
  if (per) m << "  r : [0.." << n - 1 << "] init 0;\n";
  m << "  k : [0.." << C - 1 << "] init 0;\n  c : bool init false;\n  j : [0.." << K - 1
    << "] init 0;\n  z : bool init false;\n\n";
  if (per) {
    prism_mrm_perceived_commands(ds, m, pname, kname);
  } else {
    m << "  // driver changes (the controller wakes up; the timer starts or is reset: phase 0)\n";
    for (int f = 0; f < n; ++f)
      for (int t = 0; t < n; ++t) {
        if (f == t) continue;
        for (int k = 0; k < C; ++k) {
          const int a = k / q, v = k % q;
          const Number& r = s.driver[static_cast<size_t>(((f * n + t) * s.alert_sets() + a) * q + v)];
          if (r.value <= 0) continue;
          m << "  [] !z & l=" << f << " & k=" << k << " & !c -> " << prism_number(r) << " : (l'=" << t
            << ") & (c'=true) & (j'=0);\n";
        }
      }
    m << "  // timer while not attentive\n  [] !z & l>0 & !c -> theta : (c'=true);\n";
    m << "  // attentive reset\n  [] !z & l=0 & c -> mu : (k'=0) & (c'=false);\n";
    m << "  // controller options\n";
    for (int l = 1; l < n; ++l)
      for (int k = 0; k < C; ++k)
        m << "  [] !z & l=" << l << " & k=" << k << " & c -> mu : (k'=o_" << (l - 1) * C + k + 1 << ") & (c'=false);\n";
    m << "  // take-over timer (whatever the controller does) and the MRM's start\n";
    m << "  [] !z & l=" << L << " & j<K-1 -> nu : (j'=j+1);\n";
    m << "  [mrm] !z & l=" << L << " & j=K-1 -> nu : (z'=true) & (j'=0) & (k'=" << C - 1 << ") & (c'=false);\n";
    m << "  // during the MRM the driver evolves under all alerts at the lowest speed; attentive ends it (alerts off, "
         "nominal"
      << " speed,\n  // the controller's attentive reset follows)\n";
    for (int f = 1; f < n; ++f)
      for (int t = 0; t < n; ++t) {
        if (f == t) continue;
        const int a = (C - 1) / q, v = (C - 1) % q;
        const Number& r = s.driver[static_cast<size_t>(((f * n + t) * s.alert_sets() + a) * q + v)];
        if (r.value <= 0) continue;
        m << "  [] z & l=" << f << " -> " << prism_number(r) << " : (l'=" << t << ")";
        if (t == 0) m << " & (z'=false) & (k'=0) & (c'=true)";
        m << ";\n";
      }
  }
  m << "endmodule\n\n";
  prism_rewards(s, true, m);
  return m.str();
}
}  // namespace

std::string prism_model(const DesignSpace& ds, const Options* controller) {
  const Spec& s = ds.spec();
  const int n = s.dims.levels, C = ds.combinations(), q = s.dims.speeds;
  if (ds.has_mrm()) return prism_mrm_model(ds, controller);
  std::ostringstream m;
  if (ds.perceived()) {
    m << prism_perception_model(ds, controller);
  } else {
    m << "// Safe-SCAD controller design space for spec '" << s.id << "' (generated by safescad-synth export-prism).\n"
      << "// States (l, k, c): l attentiveness level (0 = " << s.level_names[0]
      << "), k = index(a, v) = (a1..am) * q + v,\n"
      << "// c = controller active. Options o_1..o_" << ds.option_count()
      << " in parameter order (levels 1..n-1, combinations 0..C-1).\n"
      << "ctmc\n\n";
    m << "const double T = " << prism_number(s.journey_length) << "; // journey length (s)\n";
    m << "const double mu = " << prism_number(s.planning_rate) << "; // planning rate\n";
    m << "const double theta = " << prism_number(s.timer_rate) << "; // timer rate\n\n";
    for (int l = 1; l < n; ++l)
      for (int k = 0; k < C; ++k) {
        const int idx = (l - 1) * C + k;
        m << "const int o_" << idx + 1;
        if (controller) m << " = " << (*controller)[static_cast<size_t>(idx)];
        m << "; // level " << s.level_names[static_cast<size_t>(l)] << ", combination " << k << " ("
          << s.combination_name(k) << ")\n";
      }
    m << "\nmodule safescad\n";
    m << "  l : [0.." << n - 1 << "] init 0;\n  k : [0.." << C - 1 << "] init 0;\n  c : bool init false;\n\n";
    m << "  // driver changes (the controller wakes up)\n";
    for (int f = 0; f < n; ++f)
      for (int t = 0; t < n; ++t) {
        if (f == t) continue;
        for (int k = 0; k < C; ++k) {
          const int a = k / q, v = k % q;
          const Number& r = s.driver[static_cast<size_t>(((f * n + t) * s.alert_sets() + a) * q + v)];
          if (r.value <= 0) continue;
          m << "  [] l=" << f << " & k=" << k << " & !c -> " << prism_number(r) << " : (l'=" << t << ") & (c'=true);\n";
        }
      }
    m << "  // timer while not attentive\n  [] l>0 & !c -> theta : (c'=true);\n";
    m << "  // attentive reset\n  [] l=0 & c -> mu : (k'=0) & (c'=false);\n";
    m << "  // controller options\n";
    for (int l = 1; l < n; ++l)
      for (int k = 0; k < C; ++k)
        m << "  [] l=" << l << " & k=" << k << " & c -> mu : (k'=o_" << (l - 1) * C + k + 1 << ") & (c'=false);\n";
    m << "endmodule\n\n";
  }
  // Rewards depend on the true level and the combination only (with or without perception).
  prism_rewards(s, false, m);
  return m.str();
}

std::string prism_properties(const DesignSpace& ds) {
  std::ostringstream p;
  p << "// Objectives of spec '" << ds.spec().id << "': expected reward accrued in [0, T] from the initial state.\n";
  p << "// Check at tight accuracy (termination epsilon / precision 1e-12 or below; defaults give ~1e-5 here).\n";
  for (const char* r : kObjectiveNames) p << "R{\"" << r << "\"}=? [ C<=T ]\n";
  if (ds.has_mrm()) p << "// expected number of minimum-risk manoeuvres\nR{\"mrms\"}=? [ C<=T ]\n";
  return p.str();
}

}  // namespace safescad::synth
