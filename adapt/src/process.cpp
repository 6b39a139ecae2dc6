#include "safescad/adapt/process.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/config.hpp"
#include "safescad/result.hpp"

namespace safescad::adapt {

AdaptProcessConfig load_adapt_config(const std::string& path) {
  AdaptProcessConfig c;
  auto r = ConfigReader::from_file(path);
  r.get("spec_file", c.spec_file);
  r.get("table_file", c.table_file);
  r.get("table_private_key", c.table_private_key);
  r.get("table_public_key", c.table_public_key);
  r.get("state_file", c.state_file);
  r.get("publish_interval_s", c.publish_interval_s, 0.001, 1e7);
  r.get("save_interval_s", c.save_interval_s, 0.001, 1e7);
  r.get("input_silence_s", c.input_silence_s, 0.001, 3600.0);
  r.get("check_interval_s", c.adapter.check_interval_s, 0.001, 1e7);
  {
    auto s = r.section("estimator");
    s.get("prior_weight_s", c.adapter.estimator.prior_weight_s, 1e-6, 1e9);
    s.get("credible_level", c.adapter.estimator.credible_level, 0.5, 0.999999);
    s.get("factor_prior_events", c.adapter.estimator.factor_prior_events, 0.0, 1e6);
    std::string speeds = "automatic";
    s.get("speeds", speeds);
    if (speeds == "automatic") c.adapter.estimator.speeds = SpeedPooling::automatic;
    else if (speeds == "separate") c.adapter.estimator.speeds = SpeedPooling::separate;
    else if (speeds == "pooled") c.adapter.estimator.speeds = SpeedPooling::pooled;
    else
      throw StartupError("configuration " + s.where() + ": key 'speeds': expected automatic, separate or pooled, got '" +
                         speeds + "'");
    s.finish();
  }
  {
    auto s = r.section("deviation");
    s.get("margin", c.adapter.deviation.margin, 1.0, 1e6);
    int min_events = static_cast<int>(c.adapter.deviation.min_events);
    s.get("min_events", min_events, 1, 1000000000);
    c.adapter.deviation.min_events = min_events;
    s.get("min_exposure_s", c.adapter.deviation.min_exposure_s, 1e-6, 1e12);
    s.finish();
  }
  {
    auto s = r.section("resynthesis");
    auto& z = c.adapter.resynth;
    s.get("population", z.population, 2, 100000);
    s.get("generations", z.generations, 1, 100000);
    int seed = static_cast<int>(z.seed);
    s.get("seed", seed, 0, std::numeric_limits<int>::max());
    z.seed = static_cast<uint64_t>(seed);
    s.get("threads", z.threads, 1, 64);
    s.get("local_steps", z.local_steps, 0, 1000);
    s.get("min_risk_improvement", z.min_risk_improvement, 0.0, 0.999999);
    s.get("max_nuisance_increase", z.max_nuisance_increase, 0.0, 1e6);
    s.get("max_progress_loss", z.max_progress_loss, 0.0, 0.999999);
    s.get("max_nuisance", z.choice.max_nuisance, 0.0, 1e300);
    s.get("min_progress", z.choice.min_progress, 0.0, 1e300);
    s.get("max_risk", z.choice.max_risk, 0.0, 1e300);
    s.finish();
  }
  r.finish();
  try {
    validate(c.adapter);
  } catch (const ConfigError& e) {
    throw StartupError("configuration " + (path.empty() ? std::string("<built-in defaults>") : path) + ": " + e.what());
  }
  return c;
}

namespace {
using nlohmann::json;

[[noreturn]] void bad(const std::string& source, const std::string& what) {
  throw StartupError("state file " + source + ": " + what +
                     " (refusing to start; it is left as it is: repair it, or move it away to start the estimate afresh)");
}

template <class T>
T field(const json& j, const char* key, const std::string& source) {
  if (!j.contains(key)) bad(source, std::string("missing '") + key + "'");
  try {
    return j.at(key).get<T>();
  } catch (const json::exception& e) {
    bad(source, std::string("'") + key + "' has the wrong type: " + e.what());
  }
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
  if (field<std::string>(j, "format", source) != "safescad-adapt-state") bad(source, "'format' is not safescad-adapt-state");
  if (field<int>(j, "format_version", source) != 1) bad(source, "unsupported 'format_version' (expected 1)");
  AdaptState s;
  s.spec_id = field<std::string>(j, "spec_id", source);
  if (s.spec_id != shipped.id)
    bad(source, "its counts belong to spec '" + s.spec_id + "', not to the configured spec '" + shipped.id + "'");
  s.counts.pooled = field<bool>(j, "pooled", source);
  s.counts.n = field<std::vector<long>>(j, "n", source);
  s.counts.exposure = field<std::vector<double>>(j, "exposure_s", source);
  s.counts.observed_seconds = field<double>(j, "observed_seconds", source);
  s.counts.changes = field<long>(j, "changes", source);
  s.resyntheses = field<int>(j, "resyntheses", source);
  s.tables_published = field<uint64_t>(j, "tables_published", source);
  if (s.resyntheses < 0) bad(source, "'resyntheses' is negative");
  if (!j.contains("reference") || !j["reference"].is_object()) bad(source, "missing object 'reference'");
  const json& ref = j["reference"];
  s.reference = shipped;
  s.reference.id = field<std::string>(ref, "id", source);
  s.reference.description = field<std::string>(ref, "description", source);
  const auto rates = field<std::vector<double>>(ref, "driver_rates", source);
  if (rates.size() != shipped.driver.size())
    bad(source, "'reference.driver_rates' has " + std::to_string(rates.size()) + " rates, the spec " +
                    std::to_string(shipped.driver.size()));
  for (size_t i = 0; i < rates.size(); ++i) {
    if (!std::isfinite(rates[i]) || rates[i] < 0) bad(source, "'reference.driver_rates'[" + std::to_string(i) + "] is not a rate >= 0");
    s.reference.driver[i] = synth::number(rates[i]);
  }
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

void InputTracker::interrupt(double t) {
  if (observing_) {
    a_.interrupt(t);
    ++interruptions_;
  }
  observing_ = false;
}

void InputTracker::on_level(double t, int level) {
  t = clamp(t);
  if (level < 0 || level >= dims_.levels) {
    interrupt(t);
    level_ = -1;
    return;
  }
  if (!mrm_ && (!observing_ || level != level_)) {
    a_.observe(t, level, combination_);
    observing_ = true;
  }
  level_ = level;
}

bool InputTracker::on_command(double t, uint32_t alerts, int speed_level, bool mrm) {
  if (speed_level < 0 || speed_level >= dims_.speeds || alerts >= (1u << dims_.alerts)) return false;
  t = clamp(t);
  mrm_ = mrm;
  if (mrm) {
    interrupt(t);
    return true;
  }
  const int c = combination_index(alerts, speed_level, dims_);
  const bool changed = c != combination_;
  combination_ = c;
  if (level_ >= 0 && (changed || !observing_)) {
    a_.observe(t, level_, combination_);
    observing_ = true;
  }
  return true;
}

void InputTracker::on_silence() {
  interrupt(last_t_);
  level_ = -1;
}

}  // namespace safescad::adapt
