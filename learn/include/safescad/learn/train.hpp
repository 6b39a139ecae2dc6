// Design-time training of the multi-head MLP with Eigen (Adam, mini-batches, cross-entropy
// summed over the three heads, early stopping on the validation loss), evaluation of the
// float and int8 nets, k-means and the robustness verifier (IBP on the int8 arithmetic).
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
  int patience = 20;                // epochs without a validation-loss improvement before stopping
  int batch = 64;
  double learning_rate = 2e-3;
  double weight_decay = 1e-5;
  uint64_t seed = 1;
  std::string version = "takeover-v1";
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
analyse::dnn::Model train(const std::vector<Row>& train, const std::vector<Row>& validation,
                          const TrainSettings& s, TrainReport* report = nullptr);

/// Per-head accuracy (fraction) of the float net, or of the int8 net when q != nullptr.
std::array<double, 3> accuracy(const analyse::dnn::Model& m, const Encoded& e, const analyse::dnn::Int8Model* q = nullptr);

/// Lloyd's k-means (k-means++ seeding) on the normalised inputs.
std::vector<analyse::dnn::Input> kmeans(const std::vector<analyse::dnn::Input>& x, int k, int iterations, uint64_t seed);

struct VerifySettings {
  int clusters = 64;
  int iterations = 30;
  double max_eps = 4.0;   // search ceiling, normalised units
  int bisections = 20;    // eps is found to max_eps / 2^bisections
  long exhaustive_points = 4096;  // where IBP fails, enumerate quantised grids up to this size (0: IBP only)
  uint64_t seed = 1;
};
/// Per centre: the largest eps (by bisection; certification is monotone in eps, as boxes
/// nest) such that the int8 net provably keeps the centre's decision on the whole box.
analyse::dnn::Regions verify(const analyse::dnn::Model& m, const analyse::dnn::Int8Model& q,
                             const std::vector<analyse::dnn::Input>& train_x, const VerifySettings& s,
                             std::vector<double>* all_eps = nullptr);

}  // namespace safescad::learn
