#include "safescad/analyse/dnn.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/result.hpp"

#ifndef SAFESCAD_DEPLOY_DIR
#define SAFESCAD_DEPLOY_DIR ""
#endif

namespace safescad::analyse::dnn {

int Regions::find(const Input& xn) const noexcept {
  for (size_t b = 0; b < boxes.size(); ++b) {
    const Box& box = boxes[b];
    int i = 0;
    for (; i < kInputs; ++i)
      if (std::abs(xn(i) - box.centre(i)) > box.eps) break;
    if (i == kInputs) return static_cast<int>(b);
  }
  return -1;
}

Regions load_regions(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw StartupError("regions file " + path + ": cannot open");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw StartupError("regions file " + path + ": not JSON: " + e.what());
  }
  auto fail = [&](const std::string& field, const std::string& what) -> void {
    throw StartupError("regions file " + path + ": field '" + field + "': " + what);
  };
  try {
    const std::string format = j.value("format", "");
    if (format != "safescad-dnn-regions") fail("format", "value \"" + format + "\" is not safescad-dnn-regions");
    const int fv = j.at("format_version").get<int>();
    if (fv != kRegionsFormatVersion) fail("format_version", std::to_string(fv) + " (this build reads " + std::to_string(kRegionsFormatVersion) + ")");
    Regions r;
    r.model_version = j.at("model_version").get<std::string>();
    const auto& bj = j.at("boxes");
    for (size_t b = 0; b < bj.size(); ++b) {
      const std::string w = "boxes[" + std::to_string(b) + "]";
      Regions::Box box;
      const auto c = bj[b].at("centre").get<std::vector<float>>();
      if (c.size() != static_cast<size_t>(kInputs)) fail(w + ".centre", std::to_string(c.size()) + " values, expected " + std::to_string(kInputs));
      for (int i = 0; i < kInputs; ++i) {
        if (!std::isfinite(c[static_cast<size_t>(i)])) fail(w + ".centre", "non-finite value");
        box.centre(i) = c[static_cast<size_t>(i)];
      }
      box.eps = bj[b].at("eps").get<float>();
      if (!(box.eps > 0.0f) || !std::isfinite(box.eps)) fail(w + ".eps", std::to_string(box.eps) + " (must be finite and > 0)");
      const auto d = bj[b].at("decision").get<std::vector<int>>();
      if (d.size() != static_cast<size_t>(kHeads)) fail(w + ".decision", "needs " + std::to_string(kHeads) + " classes");
      for (int h = 0; h < kHeads; ++h) {
        const int n = kHeadOffset[static_cast<size_t>(h) + 1] - kHeadOffset[static_cast<size_t>(h)];
        if (d[static_cast<size_t>(h)] < 0 || d[static_cast<size_t>(h)] >= n) fail(w + ".decision", "class " + std::to_string(d[static_cast<size_t>(h)]) + " out of range");
        box.decision.cls[static_cast<size_t>(h)] = d[static_cast<size_t>(h)];
      }
      r.boxes.push_back(box);
    }
    return r;
  } catch (const nlohmann::json::exception& e) {
    throw StartupError("regions file " + path + ": " + e.what());
  }
}

void save_regions(const Regions& r, const std::string& path, const std::string& provenance) {
  nlohmann::json j;
  j["format"] = "safescad-dnn-regions";
  j["format_version"] = kRegionsFormatVersion;
  j["model_version"] = r.model_version;
  j["space"] = "normalised features (x - mean) / sd of the model file; box = centre +- eps in every coordinate";
  j["provenance"] = provenance;
  j["boxes"] = nlohmann::json::array();
  for (const auto& b : r.boxes) {
    std::vector<float> c(b.centre.data(), b.centre.data() + kInputs);
    j["boxes"].push_back({{"centre", c}, {"eps", b.eps}, {"decision", b.decision.cls}});
  }
  std::ofstream out(path);
  if (!out) throw StartupError("cannot write regions file " + path);
  out << j.dump(1) << "\n";
}

double interpolate(const std::array<double, 2>& y, const std::array<double, 2>& x, double at) noexcept {
  if (!(at > x[0])) return y[0];
  if (at >= x[1]) return y[1];
  return y[0] + (y[1] - y[0]) * (at - x[0]) / (x[1] - x[0]);
}

void validate(const AttentivenessThresholds& t) {
  auto fail = [](const std::string& m) { throw StartupError("[dnn] " + m); };
  if (!(t.speeds_kmh[0] >= 0.0 && t.speeds_kmh[0] < t.speeds_kmh[1] && t.speeds_kmh[1] <= 300.0))
    fail("speeds_kmh must be 0 <= low < high <= 300");
  for (int i = 0; i < 2; ++i) {
    if (!(t.attentive_max_time_s[static_cast<size_t>(i)] > 0.0) || !(t.semi_max_time_s[static_cast<size_t>(i)] >= t.attentive_max_time_s[static_cast<size_t>(i)]))
      fail("need 0 < attentive_max_time_s <= semi_max_time_s at both speeds");
  }
  if (!(t.attentive_max_time_s[1] <= t.attentive_max_time_s[0]) || !(t.semi_max_time_s[1] <= t.semi_max_time_s[0]))
    fail("time limits must not grow with speed (a faster car leaves less time)");
  if (!(t.semi_min_quality <= t.attentive_min_quality)) fail("semi_min_quality must be <= attentive_min_quality");
}

Level attentiveness(const Decision& d, const LabelInfo& labels, double speed_kmh, bool robust,
                    const AttentivenessThresholds& t) noexcept {
  Level l;
  if (d.cls[kIntention] == 0) {
    l = Level::Inattentive;
  } else {
    const double time = labels.time_class_s[static_cast<size_t>(d.cls[kTime])];
    const double quality = labels.quality_class[static_cast<size_t>(d.cls[kQuality])];
    if (time <= interpolate(t.attentive_max_time_s, t.speeds_kmh, speed_kmh) && quality >= t.attentive_min_quality)
      l = Level::Attentive;
    else if (time <= interpolate(t.semi_max_time_s, t.speeds_kmh, speed_kmh) && quality >= t.semi_min_quality)
      l = Level::Semi;
    else
      l = Level::Inattentive;
  }
  if (!robust && l == Level::Attentive) return Level::Semi;
  if (!robust && l == Level::Semi) return Level::Inattentive;
  return l;
}

namespace {
void get_pair(ConfigReader& s, const char* key, std::array<double, 2>& out) {
  std::vector<double> v;
  s.get(key, v);
  if (v.empty()) return;
  if (v.size() != 2) throw StartupError("configuration " + s.where() + ": key '" + key + "': needs 2 values (at speeds_kmh[0], speeds_kmh[1]), got " + std::to_string(v.size()));
  out = {v[0], v[1]};
}
}  // namespace

DnnSettings load_dnn_settings(ConfigReader& section) {
  DnnSettings s;
  section.get("model", s.model);
  section.get("regions", s.regions);
  section.get("min_features", s.min_features, 0, kFeatureCount);
  section.get("lower_outside_regions", s.lower_outside_regions);
  section.get("debounce", s.debounce, 1, 1000);
  section.get("debounce_s", s.debounce_s, 0.0, 60.0);
  get_pair(section, "speeds_kmh", s.thresholds.speeds_kmh);
  get_pair(section, "attentive_max_time_s", s.thresholds.attentive_max_time_s);
  get_pair(section, "semi_max_time_s", s.thresholds.semi_max_time_s);
  section.get("attentive_min_quality", s.thresholds.attentive_min_quality, -1e6, 1e6);
  section.get("semi_min_quality", s.thresholds.semi_min_quality, -1e6, 1e6);
  if (s.model.empty()) throw StartupError("configuration " + section.where() + ": key 'model' must not be empty");
  if (s.regions.empty()) throw StartupError("configuration " + section.where() + ": key 'regions' must not be empty");
  validate(s.thresholds);
  return s;
}

std::string describe(const DnnSettings& s) {
  std::ostringstream o;
  const auto& t = s.thresholds;
  o << "model " << s.model << ", regions " << s.regions << (s.lower_outside_regions ? " (one level lower outside them)" : " (flag only)")
    << ", min_features " << s.min_features << ", debounce "
    << s.debounce << " / " << s.debounce_s << " s, A: time <= " << t.attentive_max_time_s[0] << ".."
    << t.attentive_max_time_s[1] << " s and quality >= " << t.attentive_min_quality << ", S: time <= "
    << t.semi_max_time_s[0] << ".." << t.semi_max_time_s[1] << " s and quality >= " << t.semi_min_quality
    << " (speeds " << t.speeds_kmh[0] << ".." << t.speeds_kmh[1] << " km/h)";
  return o.str();
}

std::string resolve_path(const std::string& p) {
  namespace fs = std::filesystem;
  if (p.empty() || fs::path(p).is_absolute() || fs::exists(p)) return p;
  const std::string deploy = SAFESCAD_DEPLOY_DIR;
  if (!deploy.empty() && fs::exists(fs::path(deploy) / p)) return (fs::path(deploy) / p).string();
  return p;
}

DnnAnalyser::DnnAnalyser(Model m, Regions r, const DnnSettings& s)
    : s_(s), model_(std::move(m)), q_(model_), regions_(std::move(r)), deb_(s.debounce, static_cast<int64_t>(s.debounce_s * 1e9)) {
  if (regions_.model_version != model_.version)
    throw StartupError("regions were verified for model '" + regions_.model_version + "', not for '" + model_.version + "'");
}

DnnAnalyser::DnnAnalyser(const DnnSettings& s)
    : DnnAnalyser(load_model(resolve_path(s.model)), load_regions(resolve_path(s.regions)), s) {}

Assessment DnnAnalyser::assess(const Features& f, const msg::SensorSample& latest) noexcept {
  Assessment a;
  int avail = 0;
  for (int i = 0; i < kFeatureCount; ++i) avail += f.support[static_cast<size_t>(i)] > 0;
  if (avail < s_.min_features) {
    a.level = deb_.update(Level::Unknown, latest.stamp.sim_ns);
    return a;
  }
  const Input xn = model_.normalise(f);
  float z[kOutputs];
  q_.logits(xn, z);
  const Decision d = decide(z);
  a.robust = regions_.find(xn) >= 0;
  // Unknown speed: assume the fastest (least time to spare).
  const double speed = f.available(Feature::SpeedMeanKmh) ? f[Feature::SpeedMeanKmh] : s_.thresholds.speeds_kmh[1];
  a.intention = head_probability(z, kIntention, 1);
  a.takeover_time_s = static_cast<float>(model_.labels.time_class_s[static_cast<size_t>(d.cls[kTime])]);
  a.takeover_quality = static_cast<float>(model_.labels.quality_class[static_cast<size_t>(d.cls[kQuality])]);
  a.level = deb_.update(attentiveness(d, model_.labels, speed, a.robust || !s_.lower_outside_regions, s_.thresholds),
                        latest.stamp.sim_ns);
  return a;
}

}  // namespace safescad::analyse::dnn
