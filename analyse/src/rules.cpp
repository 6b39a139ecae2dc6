#include "safescad/analyse/rules.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "safescad/clock.hpp"
#include "safescad/result.hpp"

namespace safescad::analyse {

std::array<FeatureRule, kFeatureCount> RulesSettings::default_features() {
  std::array<FeatureRule, kFeatureCount> f{};
  auto set = [&](Feature x, double a, double s, double i, double w) {
    // min_support 10: a 3 s window at the monitor's default 10 Hz holds 30 samples, and
    // with 30% dropouts a higher bound makes features drop in and out (level flapping).
    f[static_cast<size_t>(x)] = FeatureRule{{a, s, i}, w, 10};
  };
  // Anchors: the simulator's per-level means (monitor stage); weights favour the features
  // whose level separation is large against the inter-driver spread.
  set(Feature::GazeSdDeg, 4.0, 9.0, 15.0, 1.0);
  set(Feature::FixationMeanMs, 350.0, 500.0, 900.0, 1.0);
  set(Feature::PupilMeanMm, 4.0, 3.6, 3.2, 1.0);
  set(Feature::Perclos, 0.03, 0.10, 0.30, 1.0);
  set(Feature::HeartRateMeanBpm, 75.0, 70.0, 64.0, 0.5);
  set(Feature::HrvRmssdMs, 40.0, 30.0, 20.0, 0.5);
  set(Feature::SkinConductanceMeanUs, 6.0, 5.0, 4.0, 0.5);
  return f;
}

double feature_score(const FeatureRule& r, double x, double clamp) noexcept {
  const auto& a = r.anchors;
  // Below the S anchor (in the feature's own direction) interpolate A..S, above it S..I.
  const bool increasing = a[2] > a[0];
  const bool lower_half = increasing ? x <= a[1] : x >= a[1];
  const double s = lower_half ? (x - a[0]) / (a[1] - a[0]) : 1.0 + (x - a[1]) / (a[2] - a[1]);
  return std::clamp(s, -clamp, 2.0 + clamp);
}

void validate(const RulesSettings& s) {
  int weighted = 0;
  for (int i = 0; i < kFeatureCount; ++i) {
    const FeatureRule& r = s.features[static_cast<size_t>(i)];
    const std::string where = "rules.features." + std::string(feature_name(static_cast<Feature>(i)));
    if (!(r.weight >= 0.0) || !std::isfinite(r.weight)) throw StartupError(where + ".weight must be >= 0");
    if (r.weight == 0.0) continue;
    ++weighted;
    const auto& a = r.anchors;
    const bool inc = a[0] < a[1] && a[1] < a[2];
    const bool dec = a[0] > a[1] && a[1] > a[2];
    if (!inc && !dec) {
      std::ostringstream o;
      o << where << ".anchors [" << a[0] << ", " << a[1] << ", " << a[2]
        << "] must be strictly increasing or strictly decreasing (A, S, I)";
      throw StartupError(o.str());
    }
    if (r.min_support < 1) throw StartupError(where + ".min_support must be >= 1");
  }
  if (weighted == 0) throw StartupError("rules: no feature has a weight > 0");
  if (s.min_features < 1 || s.min_features > weighted)
    throw StartupError("rules.min_features = " + std::to_string(s.min_features) + " must be in 1.." +
                       std::to_string(weighted) + " (the number of weighted features)");
  if (!(s.semi_above < s.inattentive_above))
    throw StartupError("rules.semi_above must be below rules.inattentive_above");
  if (!(s.hysteresis >= 0.0) || !(s.hysteresis < (s.inattentive_above - s.semi_above) / 2.0))
    throw StartupError("rules.hysteresis must be in [0, (inattentive_above - semi_above) / 2)");
  if (s.debounce < 1) throw StartupError("rules.debounce must be >= 1");
  if (!(s.debounce_s >= 0.0)) throw StartupError("rules.debounce_s must be >= 0");
}

RulesSettings load_rules_settings(ConfigReader& c) {
  RulesSettings s;
  c.get("debounce", s.debounce, 1, 100000);
  c.get("debounce_s", s.debounce_s, 0.0, 600.0);
  c.get("hysteresis", s.hysteresis, 0.0, 1.0);
  c.get("min_features", s.min_features, 1, kFeatureCount);
  c.get("semi_above", s.semi_above, -1.0, 3.0);
  c.get("inattentive_above", s.inattentive_above, -1.0, 3.0);
  c.get("score_clamp", s.score_clamp, 0.0, 10.0);
  ConfigReader fs = c.section("features");
  for (int i = 0; i < kFeatureCount; ++i) {
    ConfigReader f = fs.section(feature_name(static_cast<Feature>(i)));
    FeatureRule& r = s.features[static_cast<size_t>(i)];
    std::vector<double> anchors;
    f.get("anchors", anchors);
    if (!anchors.empty()) {
      if (anchors.size() != 3)
        throw StartupError("configuration " + f.where() + ": key 'anchors': expected 3 numbers (A, S, I), got " +
                           std::to_string(anchors.size()));
      r.anchors = {anchors[0], anchors[1], anchors[2]};
    }
    f.get("weight", r.weight, 0.0, 100.0);
    f.get("min_support", r.min_support, 1, 1000000);
    f.finish();
  }
  fs.finish();
  try {
    validate(s);
  } catch (const StartupError& e) {
    throw StartupError("configuration " + c.where() + ": " + e.what());
  }
  return s;
}

std::string describe(const RulesSettings& s) {
  std::ostringstream o;
  o << "debounce " << s.debounce << " evaluations and " << s.debounce_s << " s, hysteresis " << s.hysteresis
    << ", min_features " << s.min_features << ", thresholds S>=" << s.semi_above << " I>=" << s.inattentive_above
    << ", clamp " << s.score_clamp << "; features:";
  for (int i = 0; i < kFeatureCount; ++i) {
    const FeatureRule& r = s.features[static_cast<size_t>(i)];
    if (r.weight == 0.0) continue;
    o << " " << feature_name(static_cast<Feature>(i)) << "[" << r.anchors[0] << "/" << r.anchors[1] << "/"
      << r.anchors[2] << " w" << r.weight << " n>=" << r.min_support << "]";
  }
  return o.str();
}

RulesAnalyser::RulesAnalyser(const RulesSettings& s) : s_(s), deb_(s.debounce, seconds_to_ns(s.debounce_s)) {
  validate(s_);
}

std::string RulesAnalyser::model_version() const {
  char d[16];
  std::snprintf(d, sizeof d, "%g", s_.debounce_s);
  return "rules-v1-fs" + std::to_string(kFeatureSetVersion) + "-k" + std::to_string(s_.debounce) + "-" + d + "s";
}

Assessment RulesAnalyser::assess(const Features& f, const msg::SensorSample& latest) noexcept {
  double wsum = 0.0, ssum = 0.0;
  int used = 0;
  for (int i = 0; i < kFeatureCount; ++i) {
    const FeatureRule& r = s_.features[static_cast<size_t>(i)];
    if (r.weight == 0.0 || f.support[static_cast<size_t>(i)] < static_cast<uint32_t>(r.min_support)) continue;
    ssum += r.weight * feature_score(r, f.value[static_cast<size_t>(i)], s_.score_clamp);
    wsum += r.weight;
    ++used;
  }
  used_ = used;
  Level raw = Level::Unknown;
  if (used >= s_.min_features && wsum > 0.0) {
    score_ = ssum / wsum;
    // Hysteresis: leaving the current level needs the score to pass a boundary by a margin.
    const Level cur = deb_.current();
    const double h = s_.hysteresis;
    double b_as = s_.semi_above, b_si = s_.inattentive_above;
    if (cur == Level::Attentive)
      b_as += h, b_si += h;
    else if (cur == Level::Semi)
      b_as -= h, b_si += h;
    else if (cur == Level::Inattentive)
      b_as -= h, b_si -= h;
    raw = score_ >= b_si ? Level::Inattentive : score_ >= b_as ? Level::Semi : Level::Attentive;
  }
  raw_ = raw;
  Assessment a;
  a.level = deb_.update(raw, latest.stamp.sim_ns);
  return a;
}

}  // namespace safescad::analyse
