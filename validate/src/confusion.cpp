#include "safescad/validate/confusion.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "safescad/synth/perception.hpp"

namespace safescad::validation {

Confusion::Confusion(int speeds) : c_(static_cast<size_t>(speeds > 0 ? speeds : 0), Matrix{}) {}

void Confusion::add(int speed, int t, int r, uint64_t n) noexcept {
  if (speed < 0 || speed >= speeds() || t < 0 || t >= kTrueLevels || r < 0 || r >= kReportedLevels) {
    ignored_ += n;
    return;
  }
  c_[static_cast<size_t>(speed)][static_cast<size_t>(t)][static_cast<size_t>(r)] += n;
}

void Confusion::merge(const Confusion& o) {
  if (c_.empty()) c_.assign(o.c_.size(), Matrix{});
  if (o.c_.size() != c_.size())
    throw std::invalid_argument("confusion matrices with " + std::to_string(c_.size()) + " and " +
                                std::to_string(o.c_.size()) + " speed levels cannot be merged");
  for (size_t v = 0; v < c_.size(); ++v)
    for (size_t t = 0; t < kTrueLevels; ++t)
      for (size_t r = 0; r < kReportedLevels; ++r) c_[v][t][r] += o.c_[v][t][r];
  ignored_ += o.ignored_;
}

uint64_t Confusion::count(int v, int t, int r) const noexcept {
  if (v < 0 || v >= speeds() || t < 0 || t >= kTrueLevels || r < 0 || r >= kReportedLevels) return 0;
  return c_[static_cast<size_t>(v)][static_cast<size_t>(t)][static_cast<size_t>(r)];
}

uint64_t Confusion::row_total(int v, int t) const noexcept {
  uint64_t s = 0;
  for (int r = 0; r < kReportedLevels; ++r) s += count(v, t, r);
  return s;
}

uint64_t Confusion::total() const noexcept {
  uint64_t s = 0;
  for (int v = 0; v < speeds(); ++v)
    for (int t = 0; t < kTrueLevels; ++t) s += row_total(v, t);
  return s;
}

double Confusion::probability(int v, int t, int r) const noexcept {
  const uint64_t n = row_total(v, t);
  return n ? static_cast<double>(count(v, t, r)) / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN();
}

double Confusion::accuracy() const noexcept {
  uint64_t agree = 0;
  for (int v = 0; v < speeds(); ++v)
    for (int t = 0; t < kTrueLevels; ++t) agree += count(v, t, t);
  const uint64_t n = total();
  return n ? static_cast<double>(agree) / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN();
}

nlohmann::json Confusion::to_json(const nlohmann::json& meta) const {
  synth::ConfusionCounts counts(static_cast<size_t>(speeds()));
  for (int v = 0; v < speeds(); ++v)
    for (int t = 0; t < kTrueLevels; ++t) {
      std::vector<uint64_t>& row = counts[static_cast<size_t>(v)].emplace_back();
      for (int r = 0; r < kReportedLevels; ++r) row.push_back(count(v, t, r));
    }
  // The format's one writer (synth/src/perception.cpp); parsed back so the member order of
  // the ordered object is kept in the dump.
  return nlohmann::json::parse(
      synth::confusion_counts_json(counts, {"A", "S", "I"}, {"A", "S", "I", "unknown"}, meta).dump());
}

Result<Confusion> Confusion::from_json(const nlohmann::json& j, const std::string& source) {
  auto read = synth::read_confusion_counts(j, kTrueLevels, kReportedLevels, kReportedLevels);
  if (!read) return make_error(source + ": " + read.error().message);
  Confusion c(static_cast<int>(read->size()));
  for (size_t v = 0; v < read->size(); ++v)
    for (size_t t = 0; t < kTrueLevels; ++t)
      for (size_t r = 0; r < kReportedLevels; ++r)
        c.add(static_cast<int>(v), static_cast<int>(t), static_cast<int>(r), (*read)[v][t][r]);
  return c;
}

}  // namespace safescad::validation
