// The `dnn` analyser: features -> normalised input -> int8 take-over predictor
// (dnn_model.hpp) -> robustness-region lookup -> the attentiveness model -> A / S / I.
// Model and regions are versioned files made at design time by learn/ (docs/dnn.md).
#pragma once
#include <array>
#include <string>
#include <vector>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/dnn_model.hpp"
#include "safescad/config.hpp"

namespace safescad::analyse::dnn {

constexpr int kRegionsFormatVersion = 3;

/// Verified cells: a k-d partition of the normalised input space (a binary tree of
/// axis-aligned splits; the root is all of R^12). A certified leaf's cell, widened by
/// `radius` on every side, is proved (on the int8 arithmetic) to get a decision in the
/// leaf's product set `allowed` (per head a set of classes; one class per head: a single
/// decision): every input in a certified cell keeps its decision inside that set under
/// every L-inf perturbation up to `radius`. The verifier chooses sets whose decisions all
/// map to one attentiveness level, so the run time can conclude that the *level* cannot
/// change (robust_level). Uncertified leaves are "outside every verified region".
struct Regions {
  std::string model_version;  // the model the cells were verified for
  float radius = 0.0f;        // certified perturbation radius, normalised units
  struct Node {
    int dim = -1;            // split dimension; -1: a leaf
    float threshold = 0.0f;  // x[dim] < threshold: child `left`, else `left + 1`
    int left = -1;
    bool certified = false;  // leaves only
    ClassSets allowed{};     // of a certified leaf: the proved set of decisions
  };
  std::vector<Node> nodes;  // nodes[0] is the root; children come after their parent
  /// The certified leaf containing xn, or -1 (a tree descent: O(depth)).
  int find(const Input& xn) const noexcept;
  /// The leaf containing xn, certified or not.
  int leaf(const Input& xn) const noexcept;
  size_t certified_leaves() const noexcept;
};
Regions load_regions(const std::string& path);  // throws StartupError naming file/field/value
void save_regions(const Regions& r, const std::string& path, const std::string& provenance);

/// The attentiveness model's thresholds (config [dnn]). Take-over time and quality of the
/// predicted classes (their training-set medians, from the model file) are compared with
/// limits that are linear in the current speed between speeds_kmh[0] and speeds_kmh[1]
/// (held constant outside): a faster car leaves less time to spare.
struct AttentivenessThresholds {
  std::array<double, 2> speeds_kmh{30.0, 60.0};
  std::array<double, 2> attentive_max_time_s{4.0, 3.5};  // A needs a predicted time at most this
  std::array<double, 2> semi_max_time_s{8.0, 6.0};       // S needs at most this (else I)
  double attentive_min_quality = 0.6;                    // A needs a predicted quality at least this
  double semi_min_quality = 0.3;                         // S needs at least this (else I)
};
void validate(const AttentivenessThresholds& t);  // throws StartupError

/// Negative intention -> I; else time and quality against the speed's limits; outside
/// every verified region -> one level lower (A -> S, S -> I).
Level attentiveness(const Decision& d, const LabelInfo& labels, double speed_kmh, bool robust,
                    const AttentivenessThresholds& t) noexcept;
/// The level (as if robust) that every decision in `allowed` gets at every speed in
/// [speed_lo, speed_hi] km/h, or Unknown if two differ. For a fixed decision the level does
/// not rise with speed (validate(): limits do not grow with speed), so both ends suffice.
Level uniform_level(const ClassSets& allowed, const LabelInfo& labels, double speed_lo, double speed_hi,
                    const AttentivenessThresholds& t) noexcept;
/// The half-width every robustness proof is made on for a claimed radius: a little wider
/// than the radius, so the float rounding of the run time's comparisons cannot admit an
/// unproved point. One value for the verifier's cells, the run-time proof and the speed
/// interval of the level check.
constexpr double widened_radius(double radius) noexcept { return radius * 1.0001 + 1e-6; }
/// Whether no L-inf perturbation up to the regions' radius can change the level of xn: xn
/// lies in a certified leaf whose set maps to one level over the speeds the radius allows
/// (speed +- radius x sd_speed; unknown speed: the assumed fastest, speeds_kmh[1]).
bool robust_level(const Regions& r, const Input& xn, bool speed_known, double speed_kmh, double speed_sd,
                  const LabelInfo& labels, const AttentivenessThresholds& t) noexcept;
double interpolate(const std::array<double, 2>& y, const std::array<double, 2>& x, double at) noexcept;

struct DnnSettings {
  std::string model = "models/takeover-v3.model.json";      // model file (relative: see resolve_path)
  std::string regions = "models/takeover-v3.regions.json";  // regions file of that model
  AttentivenessThresholds thresholds;
  int min_features = 6;  // fewer available features: UNKNOWN
  /// Samples a feature needs in the window to count as available. Like the rules analyser's
  /// min_support: a window still filling at start-up (or after a sensor gap) gives features
  /// the network was never trained on, so the analyser says UNKNOWN instead of guessing.
  int min_support = 10;
  bool lower_outside_regions = true;  // the method's rule; false only reports the robust flag
  /// How `robust` is decided: "proof" (the default: x +- the regions file's radius is proved
  /// at run time by the interval, then the linear bound; microseconds a sample, docs/dnn.md)
  /// or "regions" (the input lies in a certified cell of the regions file, proved at design
  /// time: 0.1 us, but the cells cover few of the loop's inputs, docs/dnn.md).
  std::string robustness = "proof";
  int debounce = 3;         // consecutive evaluations a new level needs
  double debounce_s = 0.5;  // ... spanning at least this much journey time
};
DnnSettings load_dnn_settings(ConfigReader& section);  // does not open the files
std::string describe(const DnnSettings& s);

/// A relative path is taken from the working directory if it exists there, else from the
/// source tree's deploy/ folder compiled in as SAFESCAD_DEPLOY_DIR (so the shipped config
/// works from the build tree). Absolute paths are used as they are.
std::string resolve_path(const std::string& p);

class DnnAnalyser final : public Analyser {
 public:
  /// Loads and checks the files; re-derives the int8 net from the stored calibration.
  explicit DnnAnalyser(const DnnSettings& s);
  DnnAnalyser(Model m, Regions r, const DnnSettings& s);
  std::string_view name() const noexcept override { return "dnn"; }
  std::string model_version() const override { return model_.version; }
  Assessment assess(const Features& features, const msg::SensorSample& latest) noexcept override;
  /// The stream went stale: the debouncer forgets; the driver's baseline is kept (the same
  /// driver, the same journey).
  void reset() noexcept override { deb_.reset(); }
  const Model& model() const noexcept { return model_; }
  const Int8Model& int8() const noexcept { return q_; }
  const Regions& regions() const noexcept { return regions_; }
  const DriverBaseline& baseline() const noexcept { return base_; }

 private:
  DnnSettings s_;
  Model model_;
  Int8Model q_;
  Regions regions_;
  Debouncer deb_;
  DriverBaseline base_;
};

}  // namespace safescad::analyse::dnn
