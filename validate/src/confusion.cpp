#include "safescad/validate/confusion.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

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
  nlohmann::ordered_json j;
  j["format"] = "safescad-confusion";
  j["format_version"] = 1;
  for (auto it = meta.begin(); it != meta.end(); ++it) j[it.key()] = it.value();
  j["true_levels"] = {"A", "S", "I"};
  j["reported_levels"] = {"A", "S", "I", "unknown"};
  j["speeds"] = speeds();
  j["unit"] = "sensor samples";
  nlohmann::ordered_json per_speed = nlohmann::ordered_json::array();
  for (int v = 0; v < speeds(); ++v) {
    nlohmann::ordered_json counts = nlohmann::ordered_json::array(), probs = nlohmann::ordered_json::array();
    for (int t = 0; t < kTrueLevels; ++t) {
      nlohmann::ordered_json cr = nlohmann::ordered_json::array(), pr = nlohmann::ordered_json::array();
      for (int r = 0; r < kReportedLevels; ++r) {
        cr.push_back(count(v, t, r));
        const double p = probability(v, t, r);
        pr.push_back(std::isnan(p) ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(p));
      }
      counts.push_back(cr);
      probs.push_back(pr);
    }
    per_speed.push_back({{"speed", v}, {"counts", counts}, {"probabilities", probs}});
  }
  j["matrices"] = per_speed;
  j["samples"] = total();
  j["accuracy"] = total() ? nlohmann::ordered_json(accuracy()) : nlohmann::ordered_json(nullptr);
  return nlohmann::json::parse(j.dump());  // keeps the member order of the ordered object in the dump
}

Result<Confusion> Confusion::from_json(const nlohmann::json& j, const std::string& source) {
  auto err = [&](const std::string& what) { return make_error(source + ": " + what); };
  if (!j.is_object() || j.value("format", std::string()) != "safescad-confusion")
    return err("member 'format' must be \"safescad-confusion\"");
  if (!j.contains("format_version") || j["format_version"] != 1) return err("member 'format_version' must be 1");
  if (!j.contains("speeds") || !j["speeds"].is_number_integer() || j["speeds"].get<int>() < 1)
    return err("member 'speeds' must be an integer >= 1");
  const int q = j["speeds"].get<int>();
  if (!j.contains("matrices") || !j["matrices"].is_array() || static_cast<int>(j["matrices"].size()) != q)
    return err("member 'matrices' must be an array of " + std::to_string(q) + " entries (one per speed)");
  Confusion c(q);
  for (int v = 0; v < q; ++v) {
    const auto& m = j["matrices"][static_cast<size_t>(v)];
    const std::string where = "matrices[" + std::to_string(v) + "]";
    if (!m.is_object() || !m.contains("speed") || m["speed"] != v)
      return err(where + ".speed must be " + std::to_string(v));
    if (!m.contains("counts") || !m["counts"].is_array() || m["counts"].size() != kTrueLevels)
      return err(where + ".counts must have 3 rows (true A, S, I)");
    for (int t = 0; t < kTrueLevels; ++t) {
      const auto& row = m["counts"][static_cast<size_t>(t)];
      if (!row.is_array() || row.size() != kReportedLevels)
        return err(where + ".counts[" + std::to_string(t) + "] must have 4 entries (reported A, S, I, unknown)");
      for (int r = 0; r < kReportedLevels; ++r) {
        const auto& x = row[static_cast<size_t>(r)];
        if (!x.is_number_unsigned() && !(x.is_number_integer() && x.get<int64_t>() >= 0))
          return err(where + ".counts[" + std::to_string(t) + "][" + std::to_string(r) + "] = " + x.dump() +
                     " is not a count");
        c.add(v, t, r, x.get<uint64_t>());
      }
    }
  }
  return c;
}

}  // namespace safescad::validation
