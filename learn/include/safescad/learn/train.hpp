// Design-time training of the multi-head MLP with Eigen (Adam, mini-batches, cross-entropy
// summed over the three heads, early stopping on the validation loss), evaluation of the
// float and int8 nets, and the robustness verifier (a k-d partition certified cell by cell
// with interval, linear-relaxation and exhaustive bounds on the int8 arithmetic).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "safescad/analyse/dnn.hpp"
#include "safescad/learn/data.hpp"

namespace safescad::learn {

struct TrainSettings {
  std::vector<int> hidden{32, 32};  // empty: the linear (softmax regression) baseline
  int max_epochs = 80;
  int patience = 20;  // epochs without a validation-loss improvement before stopping
  int batch = 64;
  double learning_rate = 2e-3;
  double weight_decay = 1e-5;
  uint64_t seed = 1;
  std::string version = "takeover-v2";
  /// Certified (IBP) training, Gowal et al. 2018: loss = (1 - w) CE(logits) + w CE(worst-case
  /// logits over the L-inf ball of radius eps, from interval bounds: the true class at its
  /// lower bound, the others at their upper bounds), per head. eps and w rise linearly from 0
  /// over the first robust_ramp_epochs epochs (w: from 0 to robust_weight); early stopping
  /// only counts epochs after the ramp. robust_eps = 0: plain training.
  double robust_eps = 0.0;  // normalised units
  double robust_weight = 0.5;
  int robust_ramp_epochs = 20;
};

struct Encoded {
  std::vector<analyse::dnn::Input> x;  // normalised, missing = 0
  std::vector<std::array<int, 3>> y;
};
Encoded encode(const std::vector<Row>& rows, const analyse::dnn::Model& m);

struct TrainReport {
  int epochs = 0, best_epoch = 0;
  double best_validation_loss = 0;
};
/// Fits normalisation and labels on `train`, trains, keeps the best-validation weights.
analyse::dnn::Model train(const std::vector<Row>& train, const std::vector<Row>& validation, const TrainSettings& s,
                          TrainReport* report = nullptr);

/// Mean over `x` of the summed width of the float logits' interval bounds over x +- eps
/// (what IBP training shrinks).
double interval_gap(const analyse::dnn::Model& m, const std::vector<analyse::dnn::Input>& x, double eps);

/// Per-head accuracy (fraction) of the float net, or of the int8 net when q != nullptr.
std::array<double, 3> accuracy(const analyse::dnn::Model& m, const Encoded& e,
                               const analyse::dnn::Int8Model* q = nullptr);

struct VerifySettings {
  double radius = 0.02;  // certified perturbation radius r (normalised units, L-inf)
  int min_points = 6;    // a cell with fewer training inputs is not split further
  int max_depth = 48;
  long max_nodes = 20'000;        // node budget (cells are refined breadth first)
  long exhaustive_points = 4096;  // where the bounds fail, enumerate quantised grids up to this size (0: bounds only)
  /// What a cell is proved to keep: true (the default), the attentiveness level: a product
  /// set of decisions that all map to one level under `thresholds` at the cell's speeds;
  /// false, the single decision (argmax of all three heads).
  bool level = true;
  analyse::dnn::AttentivenessThresholds thresholds;  // the design-time thresholds the sets are chosen for
  int candidates = 3;                                // level mode: largest candidate sets tried per cell
};
struct VerifyReport {
  long nodes = 0, leaves = 0, certified_leaves = 0;
  long bound_calls = 0;       // cells tried (interval, then linear bound)
  long exhaustive_calls = 0;  // of those, decided by enumerating the quantised grid
  long midpoint_splits = 0;   // splits at a cell's midpoint (too few inputs for a median)
  double train_coverage = 0;  // share of the training inputs in certified cells
  long set_leaves = 0;        // certified leaves whose set holds more than one decision
};
/// Partitions the input space by a k-d tree, breadth first from the root (all of R^12): a
/// cell whose training inputs all get one int8 decision (an empty cell: its centre's) is
/// certified if that decision provably holds on the cell widened by the radius (interval
/// bound, then the linear relaxation, then exhaustive enumeration of small grids; the proof
/// covers the closed widened box, the run time's cell is half-open inside it). Otherwise a
/// non-empty cell is split in the dimension whose width contributes most to the failing
/// linear bound: at the median of its inputs while it holds >= 2 min_points of them, else at
/// the midpoint of its finite extent (clipped at the input clamp, while >= 2 quantisation
/// steps wide); up to max_depth and max_nodes. Empty cells are tried once, not split.
analyse::dnn::Regions verify(const analyse::dnn::Model& m, const analyse::dnn::Int8Model& q,
                             const std::vector<analyse::dnn::Input>& train_x, const VerifySettings& s,
                             VerifyReport* report = nullptr);

/// Per-input reference: the share of `x` whose own box x +- radius the linear bound
/// certifies (what a partition can at best reach).
double pointwise_certified_share(const analyse::dnn::Int8Model& q, const std::vector<analyse::dnn::Input>& x,
                                 double radius);

/// The largest half-width w (bisection on [0, max_w], `steps` halvings) for which the box
/// x +- w is proved to keep x's decision (interval, linear, then exhaustive enumeration up to
/// `exhaustive_points`): how far from its decision boundary the proof can place x. A cell
/// containing x can only be certified if it fits into such a box.
double certified_halfwidth(const analyse::dnn::Int8Model& q, const analyse::dnn::Input& x, double max_w = 2.0,
                           int steps = 14, long exhaustive_points = 4096);

/// The same for the attentiveness level of x at speed_kmh (NaN: unknown) under `t`: the
/// largest w for which some product set of decisions, all of one level at the speeds of the
/// box, is proved on x +- w (linear bound, then exhaustive enumeration).
double certified_halfwidth_level(const analyse::dnn::Model& m, const analyse::dnn::Int8Model& q,
                                 const analyse::dnn::Input& x, const analyse::dnn::AttentivenessThresholds& t,
                                 double max_w = 2.0, int steps = 14, long exhaustive_points = 4096);

/// The product sets of decisions holding all of `seen` that map to one level at every
/// speed of the normalised speed range [lo, hi] (and at speeds_kmh[1] if the range holds 0,
/// a missing speed), largest first.
std::vector<analyse::dnn::ClassSets> level_sets(const analyse::dnn::Model& m,
                                                const std::vector<analyse::dnn::Decision>& seen, float speed_lo,
                                                float speed_hi, const analyse::dnn::AttentivenessThresholds& t);

}  // namespace safescad::learn
