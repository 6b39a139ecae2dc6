#include "safescad/validate/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "safescad/markup.hpp"

namespace safescad::validation {

namespace {
std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
std::string pad(std::string s, size_t w) {
  if (s.size() < w) s.append(w - s.size(), ' ');
  return s;
}
// Significant digits enough to show differences within an interval.
std::string num(double v) { return fmt("%.6g", v); }

const char* kUnits[] = {"", " km", ""};
}  // namespace

bool Report::all_inside() const noexcept {
  return std::all_of(objectives.begin(), objectives.end(), [](const ObjectiveResult& o) { return o.inside; });
}

Report make_report(const ReportInfo& info, const Prediction& p, std::vector<JourneyResult> journeys, double confidence,
                   std::vector<std::string> mismatches) {
  if (journeys.empty()) throw std::invalid_argument("a report needs at least one journey");
  Report r;
  r.info = info;
  r.prediction = p;
  r.instance_mismatches = std::move(mismatches);
  r.confusion = Confusion(journeys.front().confusion.speeds());
  for (const auto& j : journeys) r.confusion.merge(j.confusion);
  for (int o = 0; o < 3; ++o) {
    std::vector<double> x;
    x.reserve(journeys.size());
    for (const auto& j : journeys) x.push_back(j.value(o));
    ObjectiveResult& res = r.objectives[static_cast<size_t>(o)];
    res.measured = summarise(x, confidence);
    res.predicted = p.value[static_cast<size_t>(o)];
    res.predicted_bound = p.bound[static_cast<size_t>(o)];
    res.inside = res.predicted + res.predicted_bound >= res.measured.lo &&
                 res.predicted - res.predicted_bound <= res.measured.hi;
    res.relative_difference = res.predicted != 0 ? (res.measured.mean - res.predicted) / res.predicted
                                                 : std::numeric_limits<double>::quiet_NaN();
  }
  r.journeys = std::move(journeys);
  return r;
}

void set_paired(Report& r, const std::vector<Prediction>& per_journey, std::string model,
                nlohmann::json per_journey_models) {
  if (per_journey.size() != r.journeys.size())
    throw std::invalid_argument("paired comparison: " + std::to_string(per_journey.size()) + " predictions for " +
                                std::to_string(r.journeys.size()) + " journeys");
  if (per_journey.size() < 2) throw std::invalid_argument("paired comparison: needs at least 2 journeys");
  PairedComparison pc;
  pc.model = std::move(model);
  pc.per_journey_models = std::move(per_journey_models);
  const double conf = r.objectives[0].measured.confidence;
  Prediction mean = per_journey.front();
  for (size_t o = 0; o < 3; ++o) {
    std::vector<double> d;
    double sum = 0;
    for (size_t i = 0; i < per_journey.size(); ++i) {
      const double p = per_journey[i].value[o];
      d.push_back(r.journeys[i].value(static_cast<int>(o)) - p);
      sum += p;
      pc.max_bound[o] = std::max(pc.max_bound[o], per_journey[i].bound[o]);
    }
    pc.difference[o] = summarise(d, conf);
    mean.value[o] = sum / static_cast<double>(per_journey.size());
    mean.bound[o] = pc.max_bound[o];
    ObjectiveResult& res = r.objectives[o];
    res.predicted = mean.value[o];
    res.predicted_bound = pc.max_bound[o];
    // Paired: 0 must lie in the differences' interval, widened by the predictions' bound.
    res.inside = pc.difference[o].lo - pc.max_bound[o] <= 0 && pc.difference[o].hi + pc.max_bound[o] >= 0;
    res.relative_difference = res.predicted != 0 ? (res.measured.mean - res.predicted) / res.predicted
                                                 : std::numeric_limits<double>::quiet_NaN();
  }
  for (const auto& p : per_journey) mean.states = std::max(mean.states, p.states);
  if (std::all_of(per_journey.begin(), per_journey.end(), [](const Prediction& p) { return p.mrms.has_value(); })) {
    double mrms = 0;  // the mean MRMs per journey, as the objectives
    for (const auto& p : per_journey) mrms += *p.mrms;
    mean.mrms = mrms / static_cast<double>(per_journey.size());
  }
  pc.predicted.reserve(per_journey.size());
  for (const auto& p : per_journey) pc.predicted.push_back(p.value);
  r.prediction = mean;
  r.paired = std::move(pc);
}

std::string format_table(const Report& r) {
  std::ostringstream o;
  const size_t k = r.journeys.size();
  const double conf = r.objectives[0].measured.confidence;
  o << "closed-loop validation: controller " << r.info.controller << ", analyser " << r.info.analyser << ", mode "
    << r.info.mode << "\n"
    << "  " << k << " journeys of " << num(r.prediction.journey_s) << " s (seeds " << r.info.first_seed << ".."
    << r.info.first_seed + k - 1 << "), take-over window " << num(r.info.takeover_window_s)
    << " s, prediction from spec '" << r.prediction.spec_id << "' (" << r.prediction.method << ", "
    << r.prediction.states << " states, planning rate " << num(r.prediction.planning_rate) << " /s)\n";
  o << "  perception: "
    << (r.info.perception.empty() ? std::string("perfect (the controller acts on the true level)")
                                  : "perception-aware, model " + r.info.perception)
    << "\n";
  if (r.spec_prediction)
    o << "  the spec's own prediction (planning rate " << num(r.spec_prediction->planning_rate) << " /s): nuisance "
      << num(r.spec_prediction->value[0]) << ", progress " << num(r.spec_prediction->value[1]) << " km, risk "
      << num(r.spec_prediction->value[2]) << "\n";
  o << "\n";
  const std::string ci = fmt("%.4g", 100 * conf) + " % interval";
  o << pad("objective", 11) << pad("predicted", 14) << pad("measured mean", 15) << pad(ci, 28) << pad("half-width", 12)
    << pad("mean - pred.", 14) << "prediction inside\n";
  for (int i = 0; i < 3; ++i) {
    const ObjectiveResult& x = r.objectives[static_cast<size_t>(i)];
    o << pad(kObjectives[static_cast<size_t>(i)], 11) << pad(num(x.predicted) + kUnits[i], 14)
      << pad(num(x.measured.mean) + kUnits[i], 15)
      << pad("[" + num(x.measured.lo) + ", " + num(x.measured.hi) + "]", 28) << pad(num(x.measured.half_width()), 12)
      << pad(std::isnan(x.relative_difference) ? std::string("-") : fmt("%+.2f %%", 100 * x.relative_difference), 14)
      << (x.inside ? "yes" : "NO") << "\n";
  }
  if (r.paired) {
    o << "\npaired comparison (" << r.paired->model << "): per journey measured - predicted; the prediction column is "
      << "the mean of the " << k << " per-journey predictions\n";
    for (int i = 0; i < 3; ++i) {
      const Summary& d = r.paired->difference[static_cast<size_t>(i)];
      o << "  " << pad(kObjectives[static_cast<size_t>(i)], 10) << "difference " << pad(num(d.mean) + kUnits[i], 14)
        << pad("[" + num(d.lo) + ", " + num(d.hi) + "]", 28) << "sd " << pad(num(d.stddev), 12)
        << (r.objectives[static_cast<size_t>(i)].inside ? "0 inside" : "0 OUTSIDE") << "\n";
    }
  }
  // Events per journey.
  double mrms = 0, demands = 0, raised = 0, lw = 0, tw = 0, sw = 0, changes = 0;
  std::array<double, 3> in_level{};
  for (const auto& j : r.journeys) {
    mrms += static_cast<double>(j.mrms);
    demands += static_cast<double>(j.transition_demands);
    raised += static_cast<double>(j.alerts_raised);
    lw += static_cast<double>(j.level_wakes);
    tw += static_cast<double>(j.timer_wakes);
    sw += static_cast<double>(j.stale_wakes);
    changes += static_cast<double>(j.level_changes);
    for (size_t l = 0; l < 3; ++l) in_level[l] += j.time_in_level_s[l];
  }
  const double n = static_cast<double>(k);
  o << "\nper journey (mean): " << fmt("%.2f", changes / n) << " level changes, time in A/S/I "
    << fmt("%.0f", in_level[0] / n) << " / " << fmt("%.0f", in_level[1] / n) << " / " << fmt("%.0f", in_level[2] / n)
    << " s; plans: " << fmt("%.1f", lw / n) << " on level change, " << fmt("%.1f", tw / n) << " timer, "
    << fmt("%.2f", sw / n) << " stale; " << fmt("%.2f", raised / n) << " alerts raised, " << fmt("%.3f", demands / n)
    << " transition demands, " << fmt("%.3f", mrms / n) << " MRMs\n";
  if (r.confusion.total() > 0) {
    o << "\nconfusion matrix (true level -> reported level, per commanded speed; accuracy "
      << fmt("%.4f", r.confusion.accuracy()) << " over " << r.confusion.total() << " classifications)\n";
    static const char* L[] = {"A", "S", "I", "unknown"};
    for (int v = 0; v < r.confusion.speeds(); ++v) {
      o << "  speed " << v << "    " << pad("A", 10) << pad("S", 10) << pad("I", 10) << pad("unknown", 10)
        << "samples\n";
      for (int t = 0; t < kTrueLevels; ++t) {
        o << "    true " << L[t] << "  ";
        for (int rep = 0; rep < kReportedLevels; ++rep) {
          const double p = r.confusion.probability(v, t, rep);
          o << pad(std::isnan(p) ? std::string("-") : fmt("%.4f", p), 10);
        }
        o << r.confusion.row_total(v, t) << "\n";
      }
    }
  }
  if (!r.instance_mismatches.empty()) {
    o << "\nWARNING: the loop does not simulate the spec's instance:\n";
    for (const auto& m : r.instance_mismatches) o << "  " << m << "\n";
  }
  o << "\nwall time " << fmt("%.2f", r.info.wall_s) << " s (" << fmt("%.1f", 1000 * r.info.wall_s / n)
    << " ms per journey, " << r.info.threads << (r.info.mode == "dds" ? " concurrent loop(s)" : " thread(s)") << ")\n";
  return o.str();
}

nlohmann::json to_json(const Report& r) {
  nlohmann::ordered_json j;
  j["format"] = "safescad-validation";
  j["format_version"] = 1;
  j["mode"] = r.info.mode;
  j["controller"] = r.info.controller;
  j["controller_file"] = r.info.controller_file;
  j["spec_file"] = r.info.spec_file;
  j["spec_id"] = r.prediction.spec_id;
  j["analyser"] = r.info.analyser;
  j["journeys"] = r.journeys.size();
  j["journey_s"] = r.prediction.journey_s;
  j["first_seed"] = r.info.first_seed;
  j["time_scale"] = r.info.time_scale;
  j["takeover_window_s"] = r.info.takeover_window_s;
  j["perception"] = r.info.perception;
  j["confidence"] = r.objectives[0].measured.confidence;
  j["wall_s"] = r.info.wall_s;
  j["threads"] = r.info.threads;
  j["prediction"] = {
      {"method", r.prediction.method}, {"states", r.prediction.states}, {"planning_rate", r.prediction.planning_rate}};
  if (r.spec_prediction)
    j["spec_prediction"] = {{"planning_rate", r.spec_prediction->planning_rate},
                            {"nuisance", r.spec_prediction->value[0]},
                            {"progress", r.spec_prediction->value[1]},
                            {"risk", r.spec_prediction->value[2]}};
  nlohmann::ordered_json objs = nlohmann::ordered_json::object();
  for (size_t i = 0; i < 3; ++i) {
    const ObjectiveResult& x = r.objectives[i];
    nlohmann::ordered_json o;
    o["predicted"] = x.predicted;
    o["predicted_bound"] = x.predicted_bound;
    o["measured"] = nlohmann::ordered_json::parse(validation::to_json(x.measured).dump());
    o["inside"] = x.inside;
    o["relative_difference"] = std::isnan(x.relative_difference) ? nlohmann::ordered_json(nullptr)
                                                                 : nlohmann::ordered_json(x.relative_difference);
    objs[kObjectives[i]] = o;
  }
  j["objectives"] = objs;
  if (r.paired) {
    nlohmann::ordered_json p;
    p["model"] = r.paired->model;
    nlohmann::ordered_json diff = nlohmann::ordered_json::object();
    for (size_t i = 0; i < 3; ++i) {
      diff[kObjectives[i]] = nlohmann::ordered_json::parse(validation::to_json(r.paired->difference[i]).dump());
      diff[kObjectives[i]]["max_prediction_bound"] = r.paired->max_bound[i];
    }
    p["difference_measured_minus_predicted"] = diff;
    nlohmann::ordered_json pj = nlohmann::ordered_json::array();
    for (const auto& v : r.paired->predicted) pj.push_back({{"nuisance", v[0]}, {"progress", v[1]}, {"risk", v[2]}});
    p["predicted_per_journey"] = pj;
    if (!r.paired->per_journey_models.is_null())
      p["models_per_journey"] = nlohmann::ordered_json::parse(r.paired->per_journey_models.dump());
    j["paired"] = p;
  }
  j["all_inside"] = r.all_inside();
  j["instance_mismatches"] = r.instance_mismatches;
  j["confusion"] = nlohmann::ordered_json::parse(r.confusion.to_json({{"analyser", r.info.analyser}}).dump());
  nlohmann::ordered_json per = nlohmann::ordered_json::array();
  for (const auto& x : r.journeys) per.push_back(nlohmann::ordered_json::parse(x.to_json().dump()));
  j["per_journey"] = per;
  return nlohmann::json::parse(j.dump());
}

std::string to_svg(const Report& r) {
  // One panel per objective (their scales differ by orders of magnitude): a vertical axis
  // around the interval and the prediction; the interval as an error bar with the mean as
  // a dot, the prediction as a dashed line (with its certified bound, usually invisible).
  const int W = 660, H = 360, panel_w = 200, top = 60, plot_h = 220;
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W
    << " " << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  const double conf = r.objectives[0].measured.confidence;
  s << "<text x=\"" << W / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\">"
    << markup_escape("Predicted vs measured: " + r.info.controller + ", analyser " + r.info.analyser + ", " +
                     r.info.mode)
    << "</text>\n<text x=\"" << W / 2 << "\" y=\"38\" text-anchor=\"middle\" fill=\"#555\">"
    << markup_escape(std::to_string(r.journeys.size()) + " journeys of " + num(r.prediction.journey_s) + " s; bars: " +
                     fmt("%.4g", 100 * conf) + " % confidence interval of the mean; dashed: exact prediction")
    << "</text>\n";
  for (int i = 0; i < 3; ++i) {
    const ObjectiveResult& x = r.objectives[static_cast<size_t>(i)];
    const int x0 = 20 + i * (panel_w + 10), cx = x0 + panel_w / 2 + 20;
    double lo = std::min({x.measured.lo, x.predicted - x.predicted_bound});
    double hi = std::max({x.measured.hi, x.predicted + x.predicted_bound});
    double span = hi - lo;
    if (!(span > 0)) span = std::max(1e-9, std::abs(hi) * 0.01);
    lo -= 0.25 * span;
    hi += 0.25 * span;
    auto y = [&](double v) { return top + plot_h * (hi - v) / (hi - lo); };
    s << "<g>\n<rect x=\"" << x0 + 40 << "\" y=\"" << top << "\" width=\"" << panel_w - 40 << "\" height=\"" << plot_h
      << "\" fill=\"none\" stroke=\"#bbb\"/>\n";
    for (int t = 0; t <= 4; ++t) {
      const double v = lo + (hi - lo) * t / 4.0;
      s << "<text x=\"" << x0 + 36 << "\" y=\"" << fmt("%.1f", y(v) + 4) << "\" text-anchor=\"end\" font-size=\"10\">"
        << num(v) << "</text>\n";
    }
    const double yp = y(x.predicted);
    s << "<line x1=\"" << x0 + 40 << "\" x2=\"" << x0 + panel_w << "\" y1=\"" << fmt("%.2f", yp) << "\" y2=\""
      << fmt("%.2f", yp) << "\" stroke=\"#c0392b\" stroke-width=\"2\" stroke-dasharray=\"6,4\"/>\n";
    const double ylo = y(x.measured.lo), yhi = y(x.measured.hi), ym = y(x.measured.mean);
    s << "<line x1=\"" << cx << "\" x2=\"" << cx << "\" y1=\"" << fmt("%.2f", ylo) << "\" y2=\"" << fmt("%.2f", yhi)
      << "\" stroke=\"#2c3e50\" stroke-width=\"2\"/>\n";
    for (double yy : {ylo, yhi})
      s << "<line x1=\"" << cx - 12 << "\" x2=\"" << cx + 12 << "\" y1=\"" << fmt("%.2f", yy) << "\" y2=\""
        << fmt("%.2f", yy) << "\" stroke=\"#2c3e50\" stroke-width=\"2\"/>\n";
    s << "<circle cx=\"" << cx << "\" cy=\"" << fmt("%.2f", ym) << "\" r=\"4\" fill=\"#2c3e50\"/>\n";
    s << "<text x=\"" << x0 + 20 + panel_w / 2 << "\" y=\"" << top + plot_h + 20 << "\" text-anchor=\"middle\">"
      << kObjectives[static_cast<size_t>(i)] << kUnits[i] << "</text>\n";
    s << "<text x=\"" << x0 + 20 + panel_w / 2 << "\" y=\"" << top + plot_h + 36
      << "\" text-anchor=\"middle\" font-size=\"10\" fill=\"" << (x.inside ? "#1e8449" : "#c0392b") << "\">"
      << markup_escape("pred. " + num(x.predicted) + ", mean " + num(x.measured.mean) +
                       (x.inside ? " (inside)" : " (OUTSIDE)"))
      << "</text>\n</g>\n";
  }
  s << "</svg>\n";
  return s.str();
}

}  // namespace safescad::validation
