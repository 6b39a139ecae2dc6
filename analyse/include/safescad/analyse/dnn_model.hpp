// The take-over predictor of the `dnn` analyser: a multi-head MLP (shared ReLU trunk; heads
// intention 2 classes, take-over time 3 classes, take-over quality 3 classes) over the
// fixed-order feature vector (features.hpp), its versioned model file (docs/dnn.md), the
// post-training int8 quantisation with its own saturating kernels, and sound bounds on exactly
// that int8 arithmetic (interval propagation, a CROWN-style linear relaxation, exhaustive
// grid enumeration), used by the design-time robustness verifier and by the tests. Eigen only (a fixed-size
// hand-written forward pass beats a general inference engine for one sample at a time).
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "safescad/analyse/baseline.hpp"
#include "safescad/analyse/features.hpp"

namespace safescad::analyse::dnn {

constexpr int kModelFormatVersion = 1;
/// Model and regions files larger than this are refused unread (the shipped ones are < 1 MiB).
constexpr std::uintmax_t kMaxModelFileBytes = 256u << 20;
constexpr int kInputs = kFeatureCount;
/// Output layout of the last layer: logits of intention (no, yes), time (fast, medium, slow),
/// quality (low, medium, high).
constexpr int kOutputs = 8;
constexpr int kHeads = 3;
constexpr std::array<int, kHeads + 1> kHeadOffset = {0, 2, 5, 8};
enum Head : int { kIntention = 0, kTime = 1, kQuality = 2 };

using Vec = Eigen::VectorXf;
using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Input = Eigen::Matrix<float, kInputs, 1>;

struct Layer {
  Mat w;  // out x in
  Vec b;  // out
};

/// What the labels mean, stored with the model so the run time needs nothing else.
struct LabelInfo {
  double time_lo_s = 0, time_hi_s = 0;    // time class: < lo fast, > hi slow (population mean -/+ sd)
  double quality_lo = 0, quality_hi = 0;  // quality class: < lo low, > hi high (population terciles)
  std::array<double, 3> time_class_s{};   // median take-over time of each time class (training set)
  std::array<double, 3> quality_class{};  // median quality score of each quality class (training set)
};

/// The decision of the network: the argmax class of each head.
struct Decision {
  std::array<int, kHeads> cls{};
  bool operator==(const Decision&) const = default;
};

/// Per head a set of classes (bit c of [h]: class c of head h): a product set of decisions.
using ClassSets = std::array<uint8_t, kHeads>;
/// The set holding only d.
ClassSets only(const Decision& d) noexcept;
/// d's class of every head is in the head's set.
bool contains(const ClassSets& s, const Decision& d) noexcept;

/// Float model: normalisation, layers (ReLU between, none after the last), labels, and the
/// calibrated activation ranges the int8 model is derived from.
struct Model {
  std::string version;  // e.g. "dnn-v1-s1-h32x32" (<= 32 characters are published)
  int feature_set_version = kFeatureSetVersion;
  std::array<float, kInputs> mean{}, sd{};  // x_n = (x - mean) / sd; a missing feature is x_n = 0
  std::vector<Layer> layers;
  LabelInfo labels;
  /// Per layer: max |input| over the calibration set (layer 0: normalised features); empty
  /// when not yet calibrated (then the int8 model cannot be built).
  std::vector<float> act_range;
  std::string provenance;  // free text: generator seed, data set, training settings
  /// Per-driver baseline calibration (optional field `baseline`; absent: disabled, the
  /// features are used as they are). The network was trained on baseline-corrected rows.
  BaselineSpec baseline;

  Input normalise(const Features& f) const noexcept;
  /// Float forward pass of one normalised input; returns the 8 logits.
  Vec logits(const Input& xn) const;
  /// Checks shapes, finiteness, sd > 0, label order; returns "" or the first problem.
  std::string check() const;
};

Decision decide(const float* logits) noexcept;
/// Softmax probability of class `cls` of head `h`.
float head_probability(const float* logits, int h, int cls) noexcept;

/// Reads the JSON model file; errors name the file, the field and the value. Its writer,
/// calibration and the exhaustive certifier are design-time code (learn/: dnn_design.hpp).
Model load_model(const std::string& path);  // throws StartupError

/// The int8 network that runs: per-layer symmetric activation scale s_a = range/127, per
/// output-channel symmetric weight scale s_w = max|w_row|/127, int32 bias at s_a * s_w, int32
/// accumulation, requantisation by a float multiplier with round-to-nearest and saturation to
/// [-127, 127] (after ReLU [0, 127]); the last layer is read dequantised (float logits), so
/// no output can wrap.
class Int8Model {
 public:
  Int8Model() = default;
  explicit Int8Model(const Model& m);  // throws StartupError if m is not calibrated
  /// Writes the 8 logits.
  void logits(const Input& xn, float* out) const noexcept;
  Decision decide(const Input& xn) const noexcept;
  /// The forward pass from already quantised inputs (int8 values).
  void logits_quantised(const int16_t* q0, float* out) const noexcept;

  /// Sound bounds on what logits() can produce for any input in the box [lo, hi]
  /// (normalised units): interval propagation over the same integer arithmetic (every step
  /// is monotone, so bounds are exact per neuron), with the last layer bounded as one
  /// linear function per class difference (tighter than separate logit intervals).
  /// True if every input in the box gives decision `d`.
  bool certify(const Input& lo, const Input& hi, const Decision& d) const;

  /// A linear-relaxation bound (CROWN-style, backward) on the same int8 arithmetic, much
  /// tighter than interval bounds on wide boxes. Each requantisation a = round(clamp(acc m,
  /// 0, 127)) is enclosed between two lines in acc (the clamp relaxed as CROWN relaxes ReLU,
  /// plus +-0.5 for the rounding and a margin for float rounding); the input quantisation
  /// is exact (the box maps to integer bounds); every margin logit_d - logit_k is bounded
  /// below by a linear function of the quantised inputs, minimised over the integer box.
  /// Intermediate accumulator bounds are the tighter of interval and linear bounds.
  struct LinearBound {
    bool certified = false;
    double worst_margin = 0;                    // lowest certified lower bound minus its float margin
    std::array<double, kInputs> split_score{};  // per input: |coefficient| x width in the worst margin's bound
  };
  LinearBound certify_linear(const Input& lo, const Input& hi, const Decision& d) const;
  /// The same bound for a product set of decisions: for every head and every class k outside
  /// the head's set, some allowed class j (or the mean of two allowed classes) is proved to
  /// beat k (logit_j - logit_k, resp. (logit_j1 + logit_j2) / 2 - logit_k, bounded below
  /// > the float margin), so the argmax of every head stays in its set. For a single
  /// decision this is exactly certify_linear.
  LinearBound certify_linear(const Input& lo, const Input& hi, const ClassSets& allowed) const;

  int layers() const noexcept { return static_cast<int>(w_.size()); }
  /// The input quantisation step (normalised units): x is quantised to round(x / step),
  /// clamped to [-127, 127].
  float input_step() const noexcept { return 1.0f / inv_in_scale_; }
  /// x quantised as the forward pass quantises its inputs (the int8 value, in an int16).
  int16_t quantise(float x) const noexcept { return quantise_input(x, inv_in_scale_); }

 private:
  static int8_t quantise_input(float x, float inv_scale) noexcept;
  // Row-major out x in; int8 values held in int16 so the dot products vectorise (pmaddwd).
  std::vector<std::vector<int16_t>> w_;
  std::vector<std::vector<int32_t>> b_;
  std::vector<std::vector<float>> requant_;  // per output: s_a * s_w / s_a_next (hidden), s_a * s_w (last)
  std::vector<int> in_, out_;
  float inv_in_scale_ = 1.0f;
  int max_width_ = 0;
};

/// Saturating requantisation: round(acc * m) clamped to [lo, 127].
int8_t requantise(int32_t acc, float m, int lo) noexcept;

}  // namespace safescad::analyse::dnn
