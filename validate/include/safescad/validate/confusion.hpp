// An analyser's confusion matrix as the closed loop measures it: per speed level v (the
// commanded one, as the vehicle runs it), how often a sample whose true level is l was
// reported as level l' (A, S, I or unknown). The file format (docs/validation.md,
// "Confusion matrix format") is what a perception-aware spec takes; its one reader and writer
// are synth's (read_confusion_counts, confusion_counts_json in safescad/synth/perception.hpp).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/result.hpp"

namespace safescad::validation {

constexpr int kTrueLevels = 3;      // A, S, I (what the simulator's driver can be)
constexpr int kReportedLevels = 4;  // A, S, I, unknown (the planner reads unknown as the least attentive level)

class Confusion {
 public:
  Confusion() = default;
  explicit Confusion(int speeds);
  int speeds() const noexcept { return static_cast<int>(c_.size()); }
  /// Adds one sample; out-of-range arguments are ignored (counted in ignored()).
  void add(int speed, int true_level, int reported_level, uint64_t n = 1) noexcept;
  void merge(const Confusion& o);
  uint64_t count(int speed, int true_level, int reported_level) const noexcept;
  uint64_t row_total(int speed, int true_level) const noexcept;
  uint64_t total() const noexcept;
  uint64_t ignored() const noexcept { return ignored_; }
  /// P(reported | true, speed); NaN for a row without samples.
  double probability(int speed, int true_level, int reported_level) const noexcept;
  /// Sample-weighted agreement (true == reported) over all speeds.
  double accuracy() const noexcept;
  /// The documented JSON format; `meta` members (analyser, journeys, seed, ...) are copied in.
  nlohmann::json to_json(const nlohmann::json& meta = nlohmann::json::object()) const;
  /// Parses to_json()'s format back (counts); errors name the member and value.
  static Result<Confusion> from_json(const nlohmann::json& j, const std::string& source);

 private:
  using Matrix = std::array<std::array<uint64_t, kReportedLevels>, kTrueLevels>;
  std::vector<Matrix> c_;
  uint64_t ignored_ = 0;
};

}  // namespace safescad::validation
