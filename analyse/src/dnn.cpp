#include "safescad/analyse/dnn.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/config.hpp"
#include "safescad/result.hpp"

#ifndef SAFESCAD_DEPLOY_DIR
#define SAFESCAD_DEPLOY_DIR ""
#endif

namespace safescad::analyse::dnn {

int Regions::leaf(const Input& xn) const noexcept {
  if (nodes.empty()) return -1;
  int n = 0;
  while (nodes[static_cast<size_t>(n)].dim >= 0) {
    const Node& nd = nodes[static_cast<size_t>(n)];
    n = xn(nd.dim) < nd.threshold ? nd.left : nd.left + 1;
  }
  return n;
}

int Regions::find(const Input& xn) const noexcept {
  const int n = leaf(xn);
  return n >= 0 && nodes[static_cast<size_t>(n)].certified ? n : -1;
}

size_t Regions::certified_leaves() const noexcept {
  size_t k = 0;
  for (const Node& n : nodes) k += n.dim < 0 && n.certified;
  return k;
}

namespace {
// A leaf's class sets in the file: -1 (not certified) or an 8-bit mask over the outputs
// (bits 0-1 intention no/yes, 2-4 time, 5-7 quality), every head's part non-empty.
int sets_code(const ClassSets& s) {
  int c = 0;
  for (int h = 0; h < kHeads; ++h) c |= s[static_cast<size_t>(h)] << kHeadOffset[static_cast<size_t>(h)];
  return c;
}
}  // namespace

Regions load_regions(const std::string& path) {
  if (const std::string why = unreadable_reason(path, kMaxModelFileBytes); !why.empty())
    throw StartupError("regions file " + path + ": " + why);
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
  // A named field of the right type, or an error naming it.
  auto get = [&]<class T>(const nlohmann::json& obj, const std::string& key, const std::string& field, T*) -> T {
    if (!obj.is_object() || !obj.contains(key)) fail(field, "missing");
    try {
      return obj.at(key).get<T>();
    } catch (const nlohmann::json::exception&) {
      fail(field, "wrong type (value " + obj.at(key).dump().substr(0, 60) + ")");
    }
    return T{};
  };
  try {
    const std::string format = j.value("format", "");
    if (format != "safescad-dnn-regions") fail("format", "value \"" + format + "\" is not safescad-dnn-regions");
    const int fv = get(j, "format_version", "format_version", static_cast<int*>(nullptr));
    if (fv != kRegionsFormatVersion)
      fail("format_version", std::to_string(fv) + " (this build reads " + std::to_string(kRegionsFormatVersion) + ")");
    Regions r;
    r.model_version = get(j, "model_version", "model_version", static_cast<std::string*>(nullptr));
    r.radius = get(j, "radius", "radius", static_cast<float*>(nullptr));
    if (!(r.radius >= 0.0f) || !std::isfinite(r.radius))
      fail("radius", std::to_string(r.radius) + " (must be finite and >= 0)");
    if (!j.contains("nodes") || !j["nodes"].is_object()) fail("nodes", "missing or not an object");
    const auto& nj = j["nodes"];
    const auto dim = get(nj, "dim", "nodes.dim", static_cast<std::vector<int>*>(nullptr));
    const auto thr = get(nj, "threshold", "nodes.threshold", static_cast<std::vector<float>*>(nullptr));
    const auto left = get(nj, "left", "nodes.left", static_cast<std::vector<int>*>(nullptr));
    const auto dec = get(nj, "classes", "nodes.classes", static_cast<std::vector<int>*>(nullptr));
    const size_t n = dim.size();
    if (n == 0) fail("nodes.dim", "empty (the root is needed)");
    if (thr.size() != n || left.size() != n || dec.size() != n)
      fail("nodes", "dim, threshold, left and classes need the same length (" + std::to_string(n) + ")");
    std::vector<int> parents(n, 0);
    for (size_t i = 0; i < n; ++i) {
      const std::string w = "nodes[" + std::to_string(i) + "]";
      Regions::Node nd;
      nd.dim = dim[i];
      if (nd.dim < -1 || nd.dim >= kInputs)
        fail(w + ".dim", std::to_string(nd.dim) + " (must be -1 or 0.." + std::to_string(kInputs - 1) + ")");
      if (nd.dim >= 0) {
        nd.threshold = thr[i];
        nd.left = left[i];
        if (!std::isfinite(nd.threshold)) fail(w + ".threshold", "not finite");
        // Children after the parent: the descent always ends.
        if (nd.left <= static_cast<int>(i) || static_cast<size_t>(nd.left) + 1 >= n)
          fail(w + ".left", std::to_string(nd.left) + " (children must follow the node and exist)");
        ++parents[static_cast<size_t>(nd.left)], ++parents[static_cast<size_t>(nd.left) + 1];
        if (dec[i] != -1) fail(w + ".classes", "an inner node has no classes (-1)");
      } else {
        if (dec[i] < -1 || dec[i] > 255)
          fail(w + ".classes", std::to_string(dec[i]) + " (must be -1 or an 8-bit mask)");
        nd.certified = dec[i] >= 0;
        if (nd.certified) {
          for (int h = 0; h < kHeads; ++h) {
            const int width = kHeadOffset[static_cast<size_t>(h) + 1] - kHeadOffset[static_cast<size_t>(h)];
            nd.allowed[static_cast<size_t>(h)] =
                static_cast<uint8_t>(dec[i] >> kHeadOffset[static_cast<size_t>(h)] & ((1 << width) - 1));
            if (nd.allowed[static_cast<size_t>(h)] == 0)
              fail(w + ".classes", std::to_string(dec[i]) + " (no class of head " + std::to_string(h) + ")");
          }
        }
      }
      r.nodes.push_back(nd);
    }
    for (size_t i = 1; i < n; ++i)
      if (parents[i] != 1)
        fail("nodes[" + std::to_string(i) + "]",
             "has " + std::to_string(parents[i]) + " parents (a tree needs exactly 1)");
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
  j["space"] =
      "normalised features (x - mean) / sd of the model file; k-d tree: x[dim] < threshold -> left, else left + 1; "
      "a leaf's classes: -1 if not certified, else the mask of classes (bits 0-1 intention, 2-4 time, 5-7 quality) "
      "the int8 argmax of each head is proved to stay in on the cell widened by radius";
  j["provenance"] = provenance;
  j["radius"] = r.radius;
  std::vector<int> dim, left, dec;
  std::vector<float> thr;
  for (const auto& n : r.nodes) {
    dim.push_back(n.dim);
    thr.push_back(n.dim >= 0 ? n.threshold : 0.0f);
    left.push_back(n.dim >= 0 ? n.left : -1);
    dec.push_back(n.dim < 0 && n.certified ? sets_code(n.allowed) : -1);
  }
  j["nodes"] = {{"dim", dim}, {"threshold", thr}, {"left", left}, {"classes", dec}};
  std::ofstream out(path);
  if (!out) throw StartupError("cannot write regions file " + path);
  out << j.dump() << "\n";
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
    if (!(t.attentive_max_time_s[static_cast<size_t>(i)] > 0.0) ||
        !(t.semi_max_time_s[static_cast<size_t>(i)] >= t.attentive_max_time_s[static_cast<size_t>(i)]))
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

Level uniform_level(const ClassSets& allowed, const LabelInfo& labels, double speed_lo, double speed_hi,
                    const AttentivenessThresholds& t) noexcept {
  bool first = true;
  Level level = Level::Unknown;
  Decision d;
  for (int i = 0; i < 2; ++i) {
    if (!(allowed[0] >> i & 1u)) continue;
    for (int tc = 0; tc < 3; ++tc) {
      if (!(allowed[1] >> tc & 1u)) continue;
      for (int qc = 0; qc < 3; ++qc) {
        if (!(allowed[2] >> qc & 1u)) continue;
        d.cls = {i, tc, qc};
        for (double s : {speed_lo, speed_hi}) {
          const Level l = attentiveness(d, labels, s, true, t);
          if (first)
            level = l, first = false;
          else if (l != level)
            return Level::Unknown;
        }
      }
    }
  }
  return level;
}

bool robust_level(const Regions& r, const Input& xn, bool speed_known, double speed_kmh, double speed_sd,
                  const LabelInfo& labels, const AttentivenessThresholds& t) noexcept {
  const int n = r.find(xn);
  if (n < 0) return false;
  // The same widening as the verifier's boxes.
  const double dv = speed_known ? widened_radius(r.radius) * speed_sd : 0.0;
  const double v = speed_known ? speed_kmh : t.speeds_kmh[1];
  return uniform_level(r.nodes[static_cast<size_t>(n)].allowed, labels, v - dv, v + dv, t) != Level::Unknown;
}

namespace {
void get_pair(ConfigReader& s, const char* key, std::array<double, 2>& out) {
  std::vector<double> v;
  s.get(key, v);
  if (v.empty()) return;
  if (v.size() != 2)
    throw StartupError("configuration " + s.where() + ": key '" + key +
                       "': needs 2 values (at speeds_kmh[0], speeds_kmh[1]), got " + std::to_string(v.size()));
  out = {v[0], v[1]};
}
}  // namespace

DnnSettings load_dnn_settings(ConfigReader& section) {
  DnnSettings s;
  section.get("model", s.model);
  section.get("regions", s.regions);
  section.get("min_features", s.min_features, 0, kFeatureCount);
  section.get("min_support", s.min_support, 1, 100000);
  section.get("lower_outside_regions", s.lower_outside_regions);
  section.get("robustness", s.robustness);
  if (s.robustness != "regions" && s.robustness != "proof")
    throw StartupError("configuration " + section.where() + ": key 'robustness': \"" + s.robustness +
                       "\" (must be \"regions\" or \"proof\")");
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
  o << "model " << s.model << ", regions " << s.regions
    << (s.robustness == "proof" ? " (robust: proved at run time)" : "")
    << (s.lower_outside_regions ? " (one level lower outside them)" : " (flag only)") << ", min_features "
    << s.min_features << " (min_support " << s.min_support << ")"
    << ", debounce " << s.debounce << " / " << s.debounce_s << " s, A: time <= " << t.attentive_max_time_s[0] << ".."
    << t.attentive_max_time_s[1] << " s and quality >= " << t.attentive_min_quality
    << ", S: time <= " << t.semi_max_time_s[0] << ".." << t.semi_max_time_s[1]
    << " s and quality >= " << t.semi_min_quality << " (speeds " << t.speeds_kmh[0] << ".." << t.speeds_kmh[1]
    << " km/h)";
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
    : s_(s),
      model_(std::move(m)),
      q_(model_),
      regions_(std::move(r)),
      deb_(s.debounce, static_cast<int64_t>(s.debounce_s * 1e9)),
      base_(model_.baseline) {
  if (regions_.model_version != model_.version)
    throw StartupError("regions were verified for model '" + regions_.model_version + "', not for '" + model_.version +
                       "'");
}

DnnAnalyser::DnnAnalyser(const DnnSettings& s)
    : DnnAnalyser(load_model(resolve_path(s.model)), load_regions(resolve_path(s.regions)), s) {}

Assessment DnnAnalyser::assess(const Features& raw, const msg::SensorSample& latest) noexcept {
  Assessment a;
  // The driver's own baseline (the model's, if it has one): estimated over the journey's
  // first windows, then removed from the corrected features (baseline.hpp).
  base_.observe(raw, latest.stamp.sim_ns);
  Features f = raw;
  base_.apply(f);
  int avail = 0;
  for (int i = 0; i < kFeatureCount; ++i)
    avail += f.support[static_cast<size_t>(i)] >= static_cast<unsigned>(s_.min_support);
  if (avail < s_.min_features) {
    a.level = deb_.update(Level::Unknown, latest.stamp.sim_ns);
    return a;
  }
  const Input xn = model_.normalise(f);
  float z[kOutputs];
  q_.logits(xn, z);
  const Decision d = decide(z);
  const bool speed_known = f.available(Feature::SpeedMeanKmh);
  const double speed_sd = model_.sd[static_cast<size_t>(Feature::SpeedMeanKmh)];
  // Unknown speed: assume the fastest (least time to spare).
  const double speed = speed_known ? f[Feature::SpeedMeanKmh] : s_.thresholds.speeds_kmh[1];
  // A certified design-time cell (0.1 us) is a proof in either mode.
  a.robust = robust_level(regions_, xn, speed_known, f[Feature::SpeedMeanKmh], speed_sd, model_.labels, s_.thresholds);
  if (!a.robust && s_.robustness == "proof") {
    // The box the verifier would prove for a point cell: x +- radius, widened the same way
    // so the float rounding of x +- radius cannot leave a perturbation outside it. The
    // decision proved constant there keeps the level only if its level is the same over the
    // speeds the radius allows (the limits move with the speed).
    const float r = static_cast<float>(widened_radius(regions_.radius));  // the verifier's box
    const double dv = speed_known ? widened_radius(regions_.radius) * speed_sd : 0.0;
    if (uniform_level(only(d), model_.labels, speed - dv, speed + dv, s_.thresholds) != Level::Unknown) {
      const Input e = Input::Constant(r);
      const Input lo = xn - e, hi = xn + e;
      a.robust = q_.certify(lo, hi, d) || q_.certify_linear(lo, hi, d).certified;
    }
  }
  a.intention = head_probability(z, kIntention, 1);
  a.takeover_time_s = static_cast<float>(model_.labels.time_class_s[static_cast<size_t>(d.cls[kTime])]);
  a.takeover_quality = static_cast<float>(model_.labels.quality_class[static_cast<size_t>(d.cls[kQuality])]);
  a.level = deb_.update(attentiveness(d, model_.labels, speed, a.robust || !s_.lower_outside_regions, s_.thresholds),
                        latest.stamp.sim_ns);
  return a;
}

}  // namespace safescad::analyse::dnn
