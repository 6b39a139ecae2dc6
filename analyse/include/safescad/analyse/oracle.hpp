// The oracle analyser: passes the simulator's ground truth through, marked as such, so
// the rest of the loop can be validated independently of any classifier.
#pragma once
#include "safescad/analyse/analyser.hpp"

namespace safescad::analyse {

class OracleAnalyser final : public Analyser {
 public:
  std::string_view name() const noexcept override { return "oracle"; }
  std::string model_version() const override { return "ground-truth"; }
  /// level = true_level when truth_valid (and in range), else UNKNOWN.
  Assessment assess(const Features& features, const msg::SensorSample& latest) noexcept override;
};

}  // namespace safescad::analyse
