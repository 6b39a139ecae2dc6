#include "safescad/analyse/dnn_model.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/config.hpp"
#include "safescad/result.hpp"

namespace safescad::analyse::dnn {

namespace {
constexpr int kMaxWidth = 256;  // widest layer the stack buffers of the int8 kernels hold

[[noreturn]] void bad(const std::string& file, const std::string& field, const std::string& what) {
  throw StartupError("model file " + file + ": field '" + field + "': " + what);
}

template <class T>
T need(const nlohmann::json& j, const std::string& key, const std::string& file, const std::string& where) {
  const std::string field = where.empty() ? key : where + "." + key;
  if (!j.is_object() || !j.contains(key)) bad(file, field, "missing");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception& e) {
    bad(file, field, "wrong type (value " + j.at(key).dump().substr(0, 60) + ")");
  }
}
}  // namespace

Input Model::normalise(const Features& f) const noexcept {
  Input x;
  for (int i = 0; i < kInputs; ++i)
    x(i) = f.support[static_cast<size_t>(i)] > 0
               ? static_cast<float>((f.value[static_cast<size_t>(i)] - mean[static_cast<size_t>(i)]) /
                                    sd[static_cast<size_t>(i)])
               : 0.0f;
  return x;
}

Vec Model::logits(const Input& xn) const {
  Vec a = xn;
  for (size_t l = 0; l < layers.size(); ++l) {
    Vec z = layers[l].w * a + layers[l].b;
    a = l + 1 < layers.size() ? Vec(z.cwiseMax(0.0f)) : z;
  }
  return a;
}

std::string Model::check() const {
  if (version.empty() || version.size() > 32) return "version '" + version + "' must be 1..32 characters";
  if (feature_set_version != kFeatureSetVersion)
    return "feature_set_version " + std::to_string(feature_set_version) + " != the stage's " +
           std::to_string(kFeatureSetVersion);
  for (int i = 0; i < kInputs; ++i)
    if (!std::isfinite(mean[static_cast<size_t>(i)]) || !(sd[static_cast<size_t>(i)] > 0.0f) ||
        !std::isfinite(sd[static_cast<size_t>(i)]))
      return "normalisation of feature " + std::string(feature_name(static_cast<Feature>(i))) + " (sd must be > 0)";
  if (layers.empty()) return "no layers";
  int in = kInputs;
  for (size_t l = 0; l < layers.size(); ++l) {
    const Layer& L = layers[l];
    if (L.w.cols() != in)
      return "layer " + std::to_string(l) + " has " + std::to_string(L.w.cols()) + " inputs, expected " +
             std::to_string(in);
    if (L.b.size() != L.w.rows()) return "layer " + std::to_string(l) + " bias size";
    if (L.w.rows() < 1 || L.w.rows() > kMaxWidth)
      return "layer " + std::to_string(l) + " width out of 1.." + std::to_string(kMaxWidth);
    if (!L.w.allFinite() || !L.b.allFinite()) return "layer " + std::to_string(l) + " has non-finite values";
    in = static_cast<int>(L.w.rows());
  }
  if (in != kOutputs) return "last layer has " + std::to_string(in) + " outputs, expected " + std::to_string(kOutputs);
  if (!(labels.time_lo_s < labels.time_hi_s)) return "labels: time_lo_s must be < time_hi_s";
  if (!(labels.quality_lo < labels.quality_hi)) return "labels: quality_lo must be < quality_hi";
  if (!act_range.empty()) {
    if (act_range.size() != layers.size()) return "act_range needs one value per layer";
    for (float r : act_range)
      if (!(r > 0.0f) || !std::isfinite(r)) return "act_range values must be finite and > 0";
  }
  return "";
}

Decision decide(const float* z) noexcept {
  Decision d;
  for (int h = 0; h < kHeads; ++h) {
    int best = kHeadOffset[static_cast<size_t>(h)];
    for (int k = best + 1; k < kHeadOffset[static_cast<size_t>(h) + 1]; ++k)
      if (z[k] > z[best]) best = k;
    d.cls[static_cast<size_t>(h)] = best - kHeadOffset[static_cast<size_t>(h)];
  }
  return d;
}

ClassSets only(const Decision& d) noexcept {
  ClassSets s{};
  for (int h = 0; h < kHeads; ++h)
    s[static_cast<size_t>(h)] = static_cast<uint8_t>(1u << d.cls[static_cast<size_t>(h)]);
  return s;
}

bool contains(const ClassSets& s, const Decision& d) noexcept {
  for (int h = 0; h < kHeads; ++h)
    if (!(s[static_cast<size_t>(h)] >> d.cls[static_cast<size_t>(h)] & 1u)) return false;
  return true;
}

float head_probability(const float* z, int h, int cls) noexcept {
  const int o = kHeadOffset[static_cast<size_t>(h)], e = kHeadOffset[static_cast<size_t>(h) + 1];
  float mx = z[o];
  for (int k = o + 1; k < e; ++k) mx = std::max(mx, z[k]);
  float s = 0.0f;
  for (int k = o; k < e; ++k) s += std::exp(z[k] - mx);
  return std::exp(z[o + cls] - mx) / s;
}

Model load_model(const std::string& path) {
  if (const std::string why = unreadable_reason(path, kMaxModelFileBytes); !why.empty())
    throw StartupError("model file " + path + ": " + why);
  std::ifstream in(path);
  if (!in) throw StartupError("model file " + path + ": cannot open");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw StartupError("model file " + path + ": not JSON: " + e.what());
  }
  const std::string format = need<std::string>(j, "format", path, "");
  if (format != "safescad-dnn-model") bad(path, "format", "'" + format + "' is not 'safescad-dnn-model'");
  const int fv = need<int>(j, "format_version", path, "");
  if (fv != kModelFormatVersion)
    bad(path, "format_version", std::to_string(fv) + " (this build reads " + std::to_string(kModelFormatVersion) + ")");
  Model m;
  m.version = need<std::string>(j, "model_version", path, "");
  m.feature_set_version = need<int>(j, "feature_set_version", path, "");
  if (j.contains("provenance")) m.provenance = need<std::string>(j, "provenance", path, "");
  const auto names = need<std::vector<std::string>>(j, "features", path, "");
  if (names.size() != static_cast<size_t>(kInputs))
    bad(path, "features", std::to_string(names.size()) + " names, expected " + std::to_string(kInputs));
  for (int i = 0; i < kInputs; ++i)
    if (names[static_cast<size_t>(i)] != feature_name(static_cast<Feature>(i)))
      bad(path, "features[" + std::to_string(i) + "]",
          "'" + names[static_cast<size_t>(i)] + "', expected '" + std::string(feature_name(static_cast<Feature>(i))) +
              "'");
  const auto& nj = j.contains("normalisation") ? j["normalisation"] : nlohmann::json();
  const auto mean = need<std::vector<float>>(nj, "mean", path, "normalisation");
  const auto sd = need<std::vector<float>>(nj, "sd", path, "normalisation");
  if (mean.size() != static_cast<size_t>(kInputs) || sd.size() != static_cast<size_t>(kInputs))
    bad(path, "normalisation", "mean and sd need " + std::to_string(kInputs) + " values");
  std::copy(mean.begin(), mean.end(), m.mean.begin());
  std::copy(sd.begin(), sd.end(), m.sd.begin());
  const auto& lj = j.contains("labels") ? j["labels"] : nlohmann::json();
  m.labels.time_lo_s = need<double>(lj, "time_lo_s", path, "labels");
  m.labels.time_hi_s = need<double>(lj, "time_hi_s", path, "labels");
  m.labels.quality_lo = need<double>(lj, "quality_lo", path, "labels");
  m.labels.quality_hi = need<double>(lj, "quality_hi", path, "labels");
  m.labels.time_class_s = need<std::array<double, 3>>(lj, "time_class_s", path, "labels");
  m.labels.quality_class = need<std::array<double, 3>>(lj, "quality_class", path, "labels");
  if (!j.contains("layers") || !j["layers"].is_array()) bad(path, "layers", "missing or not an array");
  for (size_t l = 0; l < j["layers"].size(); ++l) {
    const auto& L = j["layers"][l];
    const std::string where = "layers[" + std::to_string(l) + "]";
    if (L.is_object())
      for (const auto& [key, value] : L.items())
        if (key != "in" && key != "out" && key != "activation" && key != "weights" && key != "bias")
          bad(path, where + "." + key, "unknown field (a layer has in, out, activation, weights, bias)");
    const int rows = need<int>(L, "out", path, where), cols = need<int>(L, "in", path, where);
    if (rows < 1 || rows > kMaxWidth || cols < 1 || cols > kMaxWidth)
      bad(path, where, "shape " + std::to_string(rows) + "x" + std::to_string(cols));
    const auto w = need<std::vector<float>>(L, "weights", path, where);
    const auto b = need<std::vector<float>>(L, "bias", path, where);
    if (w.size() != static_cast<size_t>(rows * cols))
      bad(path, where + ".weights",
          std::to_string(w.size()) + " values, expected out*in = " + std::to_string(rows * cols));
    if (b.size() != static_cast<size_t>(rows))
      bad(path, where + ".bias", std::to_string(b.size()) + " values, expected " + std::to_string(rows));
    Layer layer;
    layer.w = Eigen::Map<const Mat>(w.data(), rows, cols);
    layer.b = Eigen::Map<const Vec>(b.data(), rows);
    m.layers.push_back(std::move(layer));
  }
  if (j.contains("baseline")) {
    const auto& bj = j["baseline"];
    BaselineSpec& b = m.baseline;
    b.enabled = true;
    b.updates = need<int>(bj, "updates", path, "baseline");
    b.period_s = need<double>(bj, "period_s", path, "baseline");
    b.min_span_s = need<double>(bj, "min_span_s", path, "baseline");
    const auto lf = need<std::string>(bj, "level_feature", path, "baseline");
    b.level_feature = feature_index(lf);
    if (b.level_feature < 0) bad(path, "baseline.level_feature", "'" + lf + "' is not a feature");
    b.level_anchors = need<std::array<double, 3>>(bj, "level_anchors", path, "baseline");
    if (!bj.contains("corrected") || !bj["corrected"].is_array())
      bad(path, "baseline.corrected", "missing or not an array");
    for (size_t k = 0; k < bj["corrected"].size(); ++k) {
      const std::string where = "baseline.corrected[" + std::to_string(k) + "]";
      const auto& c = bj["corrected"][k];
      const auto name = need<std::string>(c, "feature", path, where);
      const int i = feature_index(name);
      if (i < 0) bad(path, where + ".feature", "'" + name + "' is not a feature");
      if (b.corrected[static_cast<size_t>(i)]) bad(path, where + ".feature", "'" + name + "' is listed twice");
      b.corrected[static_cast<size_t>(i)] = true;
      b.anchors[static_cast<size_t>(i)] = need<std::array<double, 3>>(c, "anchors", path, where);
    }
    if (const std::string why = b.check(); !why.empty()) bad(path, "baseline", why);
  }
  if (j.contains("quantisation"))
    m.act_range = need<std::vector<float>>(j["quantisation"], "activation_range", path, "quantisation");
  if (std::string p = m.check(); !p.empty()) throw StartupError("model file " + path + ": " + p);
  return m;
}

// Round half away from zero after clamping (so the conversion cannot overflow): monotone
// in the argument, which the interval bounds in certify() rely on, and branch-light.
int8_t requantise(int32_t acc, float m, int lo) noexcept {
  const float v = std::clamp(static_cast<float>(acc) * m, static_cast<float>(lo), 127.0f);
  return static_cast<int8_t>(static_cast<int>(v + (v >= 0.0f ? 0.5f : -0.5f)));
}

int8_t Int8Model::quantise_input(float x, float inv_scale) noexcept {
  const float v = std::clamp(x * inv_scale, -127.0f, 127.0f);  // NaN never reaches here (features are finite)
  return static_cast<int8_t>(static_cast<int>(v + (v >= 0.0f ? 0.5f : -0.5f)));
}

Int8Model::Int8Model(const Model& m) {
  if (m.act_range.size() != m.layers.size())
    throw StartupError("model " + m.version + " is not calibrated for int8 (no quantisation.activation_range)");
  const size_t L = m.layers.size();
  std::vector<float> sa(L);
  for (size_t l = 0; l < L; ++l) sa[l] = m.act_range[l] / 127.0f;
  inv_in_scale_ = 1.0f / sa[0];
  for (size_t l = 0; l < L; ++l) {
    const Layer& ly = m.layers[l];
    const int rows = static_cast<int>(ly.w.rows()), cols = static_cast<int>(ly.w.cols());
    std::vector<int16_t> w(static_cast<size_t>(rows * cols));
    std::vector<int32_t> b(static_cast<size_t>(rows));
    std::vector<float> rq(static_cast<size_t>(rows));
    for (int r = 0; r < rows; ++r) {
      const float mx = ly.w.row(r).cwiseAbs().maxCoeff();
      const float sw = mx > 0.0f ? mx / 127.0f : 1.0f;
      for (int c = 0; c < cols; ++c)
        w[static_cast<size_t>(r * cols + c)] =
            static_cast<int16_t>(std::clamp(std::nearbyint(ly.w(r, c) / sw), -127.0f, 127.0f));
      const double bq = std::nearbyint(static_cast<double>(ly.b(r)) / (static_cast<double>(sa[l]) * sw));
      b[static_cast<size_t>(r)] = static_cast<int32_t>(std::clamp(bq, -1073741824.0, 1073741824.0));
      rq[static_cast<size_t>(r)] = l + 1 < L ? sa[l] * sw / sa[l + 1] : sa[l] * sw;
    }
    w_.push_back(std::move(w));
    b_.push_back(std::move(b));
    requant_.push_back(std::move(rq));
    in_.push_back(cols);
    out_.push_back(rows);
    max_width_ = std::max({max_width_, rows, cols});
  }
}

void Int8Model::logits(const Input& xn, float* out) const noexcept {
  int16_t q0[kInputs];
  for (int i = 0; i < kInputs; ++i) q0[i] = quantise_input(xn(i), inv_in_scale_);
  logits_quantised(q0, out);
}

void Int8Model::logits_quantised(const int16_t* q0, float* out) const noexcept {
  int16_t buf[2][kMaxWidth];  // int8 values
  for (int i = 0; i < kInputs; ++i) buf[0][i] = q0[i];
  int cur = 0;
  const size_t L = w_.size();
  for (size_t l = 0; l < L; ++l) {
    const int rows = out_[l], cols = in_[l];
    const int16_t* W = w_[l].data();
    const int16_t* a = buf[cur];
    for (int r = 0; r < rows; ++r) {
      int32_t acc = b_[l][static_cast<size_t>(r)];
      const int16_t* wr = W + r * cols;
      for (int c = 0; c < cols; ++c) acc += static_cast<int32_t>(wr[c]) * static_cast<int32_t>(a[c]);
      if (l + 1 < L)
        buf[cur ^ 1][r] = requantise(acc, requant_[l][static_cast<size_t>(r)], 0);
      else
        out[r] = static_cast<float>(acc) * requant_[l][static_cast<size_t>(r)];
    }
    cur ^= 1;
  }
}

Decision Int8Model::decide(const Input& xn) const noexcept {
  float z[kOutputs];
  logits(xn, z);
  return dnn::decide(z);
}

bool Int8Model::certify(const Input& lo, const Input& hi, const Decision& d) const {
  std::vector<int32_t> qlo(static_cast<size_t>(kInputs)), qhi(static_cast<size_t>(kInputs));
  for (int i = 0; i < kInputs; ++i) {
    qlo[static_cast<size_t>(i)] = quantise_input(lo(i), inv_in_scale_);
    qhi[static_cast<size_t>(i)] = quantise_input(hi(i), inv_in_scale_);
  }
  const size_t L = w_.size();
  for (size_t l = 0; l + 1 < L; ++l) {
    const int rows = out_[l], cols = in_[l];
    std::vector<int32_t> nlo(static_cast<size_t>(rows)), nhi(static_cast<size_t>(rows));
    for (int r = 0; r < rows; ++r) {
      int64_t alo = b_[l][static_cast<size_t>(r)], ahi = alo;
      for (int c = 0; c < cols; ++c) {
        const int64_t w = w_[l][static_cast<size_t>(r * cols + c)];
        alo += w * (w >= 0 ? qlo[static_cast<size_t>(c)] : qhi[static_cast<size_t>(c)]);
        ahi += w * (w >= 0 ? qhi[static_cast<size_t>(c)] : qlo[static_cast<size_t>(c)]);
      }
      // Monotone steps (round, clamp, ReLU) map the accumulator's bounds to the output's.
      nlo[static_cast<size_t>(r)] = requantise(static_cast<int32_t>(alo), requant_[l][static_cast<size_t>(r)], 0);
      nhi[static_cast<size_t>(r)] = requantise(static_cast<int32_t>(ahi), requant_[l][static_cast<size_t>(r)], 0);
    }
    qlo.swap(nlo);
    qhi.swap(nhi);
  }
  // Last layer: logit_k = m_k * (b_k + sum_c w_kc q_c). For each rival k of the decided class
  // j, bound the difference logit_j - logit_k as one linear function of q.
  const size_t l = L - 1;
  const int cols = in_[l];
  for (int h = 0; h < kHeads; ++h) {
    const int o = kHeadOffset[static_cast<size_t>(h)], e = kHeadOffset[static_cast<size_t>(h) + 1];
    const int j = o + d.cls[static_cast<size_t>(h)];
    const double mj = requant_[l][static_cast<size_t>(j)];
    for (int k = o; k < e; ++k) {
      if (k == j) continue;
      const double mk = requant_[l][static_cast<size_t>(k)];
      double low = mj * b_[l][static_cast<size_t>(j)] - mk * b_[l][static_cast<size_t>(k)];
      double mag = std::abs(mj * b_[l][static_cast<size_t>(j)]) + std::abs(mk * b_[l][static_cast<size_t>(k)]);
      for (int c = 0; c < cols; ++c) {
        const double wj = w_[l][static_cast<size_t>(j * cols + c)], wk = w_[l][static_cast<size_t>(k * cols + c)];
        const double coef = mj * wj - mk * wk;
        low += coef * (coef >= 0 ? qlo[static_cast<size_t>(c)] : qhi[static_cast<size_t>(c)]);
        const double qm = std::max(std::abs(static_cast<double>(qlo[static_cast<size_t>(c)])),
                                   std::abs(static_cast<double>(qhi[static_cast<size_t>(c)])));
        mag += (std::abs(mj * wj) + std::abs(mk * wk)) * qm;
      }
      // The run time computes each logit in float (one rounding of float(acc) * m, relative
      // error <= 2^-24); the margin covers both logits' rounding. Ties go to the lower index.
      const double margin = 1e-6 * mag + 1e-30;
      if (!(low > margin)) return false;
    }
  }
  return true;
}

namespace {
/// Two lines enclosing f(acc) = requantise(acc, m, 0) for integer acc in [L, U]:
/// al acc + bl <= f(acc) <= au acc + bu, with slopes >= 0.
struct Relax {
  double al = 0, bl = 0, au = 0, bu = 0;
};
Relax relax(double L, double U, float mf) {
  const double fL = requantise(static_cast<int32_t>(L), mf, 0), fU = requantise(static_cast<int32_t>(U), mf, 0);
  if (fL == fU) return {0, fL, 0, fL};  // constant on the interval (exact)
  // |f - clamp(acc m, 0, 127)| <= 0.5 (rounding) + float rounding of acc * m and of v + 0.5
  // (each <= 128 * 2^-24 ~ 8e-6): the slack e covers both.
  const double m = mf, e = 0.5 + 1e-4, Q = 127.0 / m;
  auto h = [&](double a) { return std::clamp(a * m, 0.0, 127.0); };
  Relax R;
  // Lower line.
  if (L >= 0 && U <= Q) {
    R.al = m, R.bl = -e;  // linear part: exact up to rounding
  } else if (U <= Q) {    // ReLU-shaped (L < 0): the line through 0 with slope m or 0, as CROWN does
    if (U > -L)
      R.al = m, R.bl = -e;
    else
      R.al = 0, R.bl = fL;
  } else if (L >= 0) {  // saturating at 127 (concave): the chord lies below
    const double s = (h(U) - h(L)) / (U - L);
    R.al = s, R.bl = h(L) - s * L - e;
  } else {  // both kinks: slope 127/U through 0 lies below the clamp on [L, U]
    if (U > -L)
      R.al = 127.0 / U, R.bl = -e;
    else
      R.al = 0, R.bl = fL;
  }
  // Upper line.
  if (L >= 0 && U <= Q) {
    R.au = m, R.bu = e;
  } else if (U <= Q) {  // ReLU-shaped: the chord lies above
    const double s = h(U) / (U - L);
    R.au = s, R.bu = -s * L + e;
  } else if (L >= 0) {  // concave: the slope-m line through (L, h(L)) or the constant f(U)
    if (U - Q > Q - L)
      R.au = 0, R.bu = fU;
    else
      R.au = m, R.bu = h(L) - m * L + e;
  } else {  // both kinks: the line through (Q, 127) with slope 127/(Q - L) lies above
    const double s = 127.0 / (Q - L);
    if (-L > U - Q)
      R.au = s, R.bu = 127.0 - s * Q + e;
    else
      R.au = 0, R.bu = fU;
  }
  return R;
}
}  // namespace

Int8Model::LinearBound Int8Model::certify_linear(const Input& lo, const Input& hi, const Decision& d) const {
  return certify_linear(lo, hi, only(d));
}

Int8Model::LinearBound Int8Model::certify_linear(const Input& lo, const Input& hi, const ClassSets& allowed) const {
  const size_t L = w_.size();
  std::vector<double> ql(static_cast<size_t>(kInputs)), qh(static_cast<size_t>(kInputs));
  for (int i = 0; i < kInputs; ++i) {
    ql[static_cast<size_t>(i)] = quantise_input(lo(i), inv_in_scale_);
    qh[static_cast<size_t>(i)] = quantise_input(hi(i), inv_in_scale_);
  }
  std::vector<std::vector<Relax>> rel(L);
  // Lower bound of c . acc_l over the box, back-substituting through the relaxations of
  // the layers below; the inputs' coefficients go to *coef when asked. Computed in double:
  // `mag` is the same computation on absolute values, so the double rounding error of the
  // result is below (number of operations x 2^-53) x mag, far below the 1e-9 x mag that the
  // callers subtract.
  struct Bound {
    double k = 0, mag = 0;
  };
  auto backward = [&](size_t l, std::vector<double> c, std::vector<double>* coef) {
    Bound B;
    std::vector<double> cabs(c.size());
    for (size_t i = 0; i < c.size(); ++i) cabs[i] = std::abs(c[i]);
    for (size_t layer = l + 1; layer-- > 0;) {
      const int rows = out_[layer], cols = in_[layer];
      std::vector<double> lam(static_cast<size_t>(cols), 0.0), lab(static_cast<size_t>(cols), 0.0);
      for (int r = 0; r < rows; ++r) {
        const double cr = c[static_cast<size_t>(r)], ca = cabs[static_cast<size_t>(r)];
        if (ca == 0.0) continue;
        B.k += cr * b_[layer][static_cast<size_t>(r)];
        B.mag += ca * std::abs(static_cast<double>(b_[layer][static_cast<size_t>(r)]));
        const int16_t* wr = w_[layer].data() + r * cols;
        for (int col = 0; col < cols; ++col) {
          lam[static_cast<size_t>(col)] += cr * wr[col];
          lab[static_cast<size_t>(col)] += ca * std::abs(static_cast<double>(wr[col]));
        }
      }
      if (layer == 0) {
        for (int col = 0; col < cols; ++col) {
          const double a = lam[static_cast<size_t>(col)];
          B.k += a * (a >= 0 ? ql[static_cast<size_t>(col)] : qh[static_cast<size_t>(col)]);
          B.mag += lab[static_cast<size_t>(col)] *
                   std::max(std::abs(ql[static_cast<size_t>(col)]), std::abs(qh[static_cast<size_t>(col)]));
        }
        if (coef) *coef = std::move(lam);
        return B;
      }
      c.assign(static_cast<size_t>(cols), 0.0);
      cabs.assign(static_cast<size_t>(cols), 0.0);
      for (int col = 0; col < cols; ++col) {
        const double a = lam[static_cast<size_t>(col)], aa = lab[static_cast<size_t>(col)];
        const Relax& R = rel[layer - 1][static_cast<size_t>(col)];
        const double slope = a >= 0 ? R.al : R.au, icpt = a >= 0 ? R.bl : R.bu;
        c[static_cast<size_t>(col)] = a * slope, B.k += a * icpt;
        cabs[static_cast<size_t>(col)] = aa * std::abs(slope), B.mag += aa * std::abs(icpt);
      }
    }
    return B;
  };
  auto lower = [](const Bound& B) { return B.k - 1e-9 * B.mag; };
  // Forward: accumulator bounds per layer (interval, tightened by the linear bound from
  // layer 1 on), then the relaxation of each hidden neuron.
  std::vector<double> al = ql, ah = qh, lastL, lastU;
  for (size_t l = 0; l < L; ++l) {
    const int rows = out_[l], cols = in_[l];
    std::vector<double> accL(static_cast<size_t>(rows)), accU(static_cast<size_t>(rows));
    for (int r = 0; r < rows; ++r) {
      double lo_ = b_[l][static_cast<size_t>(r)], hi_ = lo_;
      const int16_t* wr = w_[l].data() + r * cols;
      for (int col = 0; col < cols; ++col) {
        const double w = wr[col];
        lo_ += w * (w >= 0 ? al[static_cast<size_t>(col)] : ah[static_cast<size_t>(col)]);
        hi_ += w * (w >= 0 ? ah[static_cast<size_t>(col)] : al[static_cast<size_t>(col)]);
      }
      if (l > 0 && l + 1 < L && lo_ < hi_) {
        std::vector<double> c(static_cast<size_t>(rows), 0.0);
        c[static_cast<size_t>(r)] = 1.0;
        lo_ = std::max(lo_, lower(backward(l, c, nullptr)));
        c[static_cast<size_t>(r)] = -1.0;
        hi_ = std::min(hi_, -lower(backward(l, c, nullptr)));
      }
      // The accumulator is an integer: rounding the bounds outwards keeps them sound.
      accL[static_cast<size_t>(r)] = std::floor(lo_ - 1e-6 * std::abs(lo_) - 1e-6);
      accU[static_cast<size_t>(r)] = std::ceil(hi_ + 1e-6 * std::abs(hi_) + 1e-6);
    }
    if (l + 1 == L) {
      lastL = std::move(accL), lastU = std::move(accU);
      break;
    }
    rel[l].resize(static_cast<size_t>(rows));
    al.assign(static_cast<size_t>(rows), 0.0), ah.assign(static_cast<size_t>(rows), 0.0);
    for (int r = 0; r < rows; ++r) {
      const double A = std::clamp(accL[static_cast<size_t>(r)], -2147483647.0, 2147483647.0);
      const double B = std::clamp(accU[static_cast<size_t>(r)], -2147483647.0, 2147483647.0);
      rel[l][static_cast<size_t>(r)] = relax(A, B, requant_[l][static_cast<size_t>(r)]);
      al[static_cast<size_t>(r)] = requantise(static_cast<int32_t>(A), requant_[l][static_cast<size_t>(r)], 0);
      ah[static_cast<size_t>(r)] = requantise(static_cast<int32_t>(B), requant_[l][static_cast<size_t>(r)], 0);
    }
  }
  LinearBound out;
  out.certified = true;
  out.worst_margin = std::numeric_limits<double>::infinity();
  const size_t l = L - 1;
  std::vector<double> coef;
  for (int h = 0; h < kHeads; ++h) {
    const int o = kHeadOffset[static_cast<size_t>(h)], e = kHeadOffset[static_cast<size_t>(h) + 1];
    const unsigned set = allowed[static_cast<size_t>(h)];
    std::vector<int> in_set;
    for (int k = o; k < e; ++k)
      if (set >> (k - o) & 1u) in_set.push_back(k);
    if (in_set.empty()) {  // nothing allowed: nothing can be proved
      out.certified = false, out.worst_margin = -std::numeric_limits<double>::infinity();
      continue;
    }
    // The candidate objectives per excluded class k: each allowed j alone, and the mean of
    // the first two allowed (sum lambda_j logit_j - logit_k > 0 with lambda >= 0 summing to
    // 1 implies max_j logit_j > logit_k).
    std::vector<std::vector<std::pair<int, double>>> combos;
    for (int j : in_set) combos.push_back({{j, 1.0}});
    if (in_set.size() >= 2) combos.push_back({{in_set[0], 0.5}, {in_set[1], 0.5}});
    for (int k = o; k < e; ++k) {
      if (set >> (k - o) & 1u) continue;
      const double mk = requant_[l][static_cast<size_t>(k)];
      const double magk =
          mk * std::max(std::abs(lastL[static_cast<size_t>(k)]), std::abs(lastU[static_cast<size_t>(k)]));
      double best = -std::numeric_limits<double>::infinity();
      std::vector<double> best_coef;
      for (const auto& combo : combos) {
        std::vector<double> c(static_cast<size_t>(out_[l]), 0.0);
        double mag = magk;
        for (const auto& [j, lam] : combo) {
          const double mj = requant_[l][static_cast<size_t>(j)];
          c[static_cast<size_t>(j)] = lam * mj;
          mag += lam * mj * std::max(std::abs(lastL[static_cast<size_t>(j)]), std::abs(lastU[static_cast<size_t>(j)]));
        }
        c[static_cast<size_t>(k)] = -mk;
        const double low = lower(backward(l, c, &coef));
        // The run time's float logits: float(acc) * m, two roundings of relative 2^-24 each
        // (1.2e-7); 2e-6 of the logits' magnitudes covers them.
        const double margin = low - (2e-6 * mag + 1e-9);
        if (margin > best) best = margin, best_coef = coef;
        if (margin > 0) break;
      }
      if (!(best > 0)) out.certified = false;
      if (best < out.worst_margin) {
        out.worst_margin = best;
        for (int i = 0; i < kInputs; ++i)
          out.split_score[static_cast<size_t>(i)] =
              std::abs(best_coef[static_cast<size_t>(i)]) * (qh[static_cast<size_t>(i)] - ql[static_cast<size_t>(i)]);
      }
    }
  }
  return out;
}

}  // namespace safescad::analyse::dnn
