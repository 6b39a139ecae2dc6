// The state file of safescad-adapt (process.hpp): JSON, written atomically, refused by
// name when damaged. Kept apart from the rest of the process module so the fuzz target
// (fuzz/targets/adapt_state.cpp) needs only the spec and table code.
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/adapt/process.hpp"
#include "safescad/config.hpp"
#include "safescad/result.hpp"

namespace safescad::adapt {

namespace {
using nlohmann::json;

[[noreturn]] void bad(const std::string& source, const std::string& what) {
  throw StartupError(
      "state file " + source + ": " + what +
      " (refusing to start; it is left as it is: repair it, or move it away to start the estimate afresh)");
}

const json& member(const json& j, const char* key, const std::string& source) {
  if (!j.is_object() || !j.contains(key)) bad(source, std::string("missing '") + key + "'");
  return j.at(key);
}
std::string text_field(const json& j, const char* key, const std::string& source) {
  const json& v = member(j, key, source);
  if (!v.is_string()) bad(source, std::string("'") + key + "' must be a string");
  return v.get<std::string>();
}
bool bool_field(const json& j, const char* key, const std::string& source) {
  const json& v = member(j, key, source);
  if (!v.is_boolean()) bad(source, std::string("'") + key + "' must be true or false");
  return v.get<bool>();
}
// Integers are integers in the file (no silent conversion of 1e300 or 2.5), >= 0.
long count_value(const json& v, const std::string& what, const std::string& source) {
  if (!v.is_number_integer()) bad(source, what + " must be an integer");
  if (v.is_number_unsigned() ? v.get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<long>::max())
                             : v.get<int64_t>() < 0)
    bad(source, what + " must be an integer in [0, " + std::to_string(std::numeric_limits<long>::max()) + "]");
  return static_cast<long>(v.get<int64_t>());
}
double seconds_value(const json& v, const std::string& what, const std::string& source) {
  if (!v.is_number()) bad(source, what + " must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < 0) bad(source, what + " must be finite and >= 0");
  return x;
}
long count_field(const json& j, const char* key, const std::string& source) {
  return count_value(member(j, key, source), std::string("'") + key + "'", source);
}
const json& array_field(const json& j, const char* key, const std::string& source) {
  const json& v = member(j, key, source);
  if (!v.is_array()) bad(source, std::string("'") + key + "' must be an array");
  return v;
}
}  // namespace

std::string state_to_json(const AdaptState& s) {
  json j;
  j["format"] = "safescad-adapt-state";
  j["format_version"] = 1;
  j["spec_id"] = s.spec_id;
  j["pooled"] = s.counts.pooled;
  j["n"] = s.counts.n;
  j["exposure_s"] = s.counts.exposure;
  j["observed_seconds"] = s.counts.observed_seconds;
  j["changes"] = s.counts.changes;
  std::vector<double> rates;
  for (const auto& x : s.reference.driver) rates.push_back(x.value);
  j["reference"] = {{"id", s.reference.id}, {"description", s.reference.description}, {"driver_rates", rates}};
  j["resyntheses"] = s.resyntheses;
  j["tables_published"] = s.tables_published;
  j["running_table"] = s.running ? json::parse(to_json_text(*s.running)) : json(nullptr);
  return j.dump(1) + "\n";
}

AdaptState parse_state_json(const std::string& text, const std::string& source, const synth::Spec& shipped) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    bad(source, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) bad(source, "not a JSON object");
  if (text_field(j, "format", source) != "safescad-adapt-state") bad(source, "'format' is not safescad-adapt-state");
  if (count_field(j, "format_version", source) != 1) bad(source, "unsupported 'format_version' (expected 1)");
  AdaptState s;
  s.spec_id = text_field(j, "spec_id", source);
  if (s.spec_id != shipped.id)
    bad(source, "its counts belong to spec '" + s.spec_id + "', not to the configured spec '" + shipped.id + "'");
  s.counts.pooled = bool_field(j, "pooled", source);
  // Sizes are checked against the estimator by RateEstimator::restore; a bound here keeps a
  // huge array from being copied around first.
  constexpr size_t kMaxCells = 1u << 20;
  const json& n = array_field(j, "n", source);
  const json& e = array_field(j, "exposure_s", source);
  if (n.size() > kMaxCells || e.size() > kMaxCells) bad(source, "'n' or 'exposure_s' is larger than any spec's");
  for (size_t i = 0; i < n.size(); ++i)
    s.counts.n.push_back(count_value(n[i], "'n'[" + std::to_string(i) + "]", source));
  for (size_t i = 0; i < e.size(); ++i)
    s.counts.exposure.push_back(seconds_value(e[i], "'exposure_s'[" + std::to_string(i) + "]", source));
  s.counts.observed_seconds = seconds_value(member(j, "observed_seconds", source), "'observed_seconds'", source);
  s.counts.changes = count_field(j, "changes", source);
  const long resyntheses = count_field(j, "resyntheses", source);
  if (resyntheses > 1000000000) bad(source, "'resyntheses' is implausibly large");
  s.resyntheses = static_cast<int>(resyntheses);
  s.tables_published = static_cast<uint64_t>(count_field(j, "tables_published", source));
  const json& ref = member(j, "reference", source);
  if (!ref.is_object()) bad(source, "'reference' must be an object");
  s.reference = shipped;
  s.reference.id = text_field(ref, "id", source);
  s.reference.description = text_field(ref, "description", source);
  const json& rates = array_field(ref, "driver_rates", source);
  if (rates.size() != shipped.driver.size())
    bad(source, "'reference.driver_rates' has " + std::to_string(rates.size()) + " rates, the spec " +
                    std::to_string(shipped.driver.size()));
  for (size_t i = 0; i < rates.size(); ++i)
    s.reference.driver[i] =
        synth::number(seconds_value(rates[i], "'reference.driver_rates'[" + std::to_string(i) + "]", source));
  try {
    synth::validate_spec(s.reference);
  } catch (const std::exception& e) {
    bad(source, std::string("'reference' is not a valid spec: ") + e.what());
  }
  if (j.contains("running_table") && !j["running_table"].is_null()) {
    auto t = parse_table_json(j["running_table"].dump(), source + " running_table");
    if (!t) bad(source, t.error().message);
    if (auto v = validate_for(*t, shipped.dims); !v) bad(source, v.error().message);
    s.running = std::move(*t);
  }
  // The counts' shape is checked against an estimator of the same spec and configuration
  // by the caller (RateEstimator::restore), which names what does not fit.
  return s;
}

std::optional<AdaptState> load_state_file(const std::string& path, const synth::Spec& shipped) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    if (ec) throw StartupError("state file " + path + ": " + ec.message());
    return std::nullopt;
  }
  if (const std::string why = unreadable_reason(path, 64u << 20); !why.empty()) bad(path, why);
  std::ifstream in(path, std::ios::binary);
  if (!in) bad(path, std::string("cannot open: ") + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  return parse_state_json(text.str(), path, shipped);
}

void save_state_file(const AdaptState& s, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("state file " + tmp + ": cannot write: " + std::strerror(errno));
    out << state_to_json(s);
    out.flush();
    if (!out) throw std::runtime_error("state file " + tmp + ": write failed: " + std::strerror(errno));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error("state file " + path + ": cannot replace it with " + tmp + ": " + ec.message());
}

}  // namespace safescad::adapt
