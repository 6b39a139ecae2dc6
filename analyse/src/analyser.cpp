#include "safescad/analyse/analyser.hpp"

#include "safescad/analyse/dnn.hpp"
#include "safescad/analyse/oracle.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/result.hpp"

namespace safescad::analyse {

Level Debouncer::update(Level raw, int64_t t_ns) noexcept {
  if (raw == Level::Unknown) {
    current_ = Level::Unknown;
    candidate_ = Level::Unknown;
    run_ = 0;
    return current_;
  }
  if (raw == current_) {
    run_ = 0;
    candidate_ = current_;
    return current_;
  }
  if (raw == candidate_) {
    ++run_;
  } else {
    candidate_ = raw;
    run_ = 1;
    run_start_ns_ = t_ns;
  }
  // Out of UNKNOWN the count suffices: the loop treats UNKNOWN as inattentive, so holding
  // it longer than needed only raises false alarms; the time bound is for flapping A/S/I.
  if (run_ >= k_ && (current_ == Level::Unknown || t_ns - run_start_ns_ >= min_ns_)) {
    current_ = raw;
    run_ = 0;
  }
  return current_;
}

void AnalyserRegistry::add(std::string name, std::string summary, Configure configure) {
  if (name.empty() || name.size() > 16) throw StartupError("analyser name '" + name + "' must be 1..16 characters");
  if (!entries_.emplace(std::move(name), Entry{std::move(summary), std::move(configure)}).second)
    throw StartupError("analyser registered twice");
}

bool AnalyserRegistry::contains(std::string_view name) const { return entries_.find(name) != entries_.end(); }

std::vector<std::string> AnalyserRegistry::names() const {
  std::vector<std::string> v;
  for (const auto& [n, e] : entries_) v.push_back(n);
  return v;
}

std::string AnalyserRegistry::names_joined() const {
  std::string s;
  for (const auto& [n, e] : entries_) s += (s.empty() ? "" : ", ") + n;
  return s;
}

std::string AnalyserRegistry::summary(std::string_view name) const {
  auto it = entries_.find(name);
  return it == entries_.end() ? std::string() : it->second.summary;
}

const AnalyserRegistry::Configure& AnalyserRegistry::configure(std::string_view name) const {
  auto it = entries_.find(name);
  if (it == entries_.end())
    throw StartupError("unknown analyser '" + std::string(name) + "' (known: " + names_joined() + ")");
  return it->second.configure;
}

std::unique_ptr<Analyser> AnalyserRegistry::create_default(std::string_view name) const {
  ConfigReader empty = ConfigReader::from_string("", "<defaults>");
  return configure(name)(empty).make();
}

AnalyserRegistry builtin_registry() {
  AnalyserRegistry r;
  r.add("oracle", "passes the simulator's ground truth (for validating the rest of the loop)", [](ConfigReader&) {
    return ConfiguredAnalyser{[] { return std::unique_ptr<Analyser>(new OracleAnalyser()); }, "no settings"};
  });
  r.add("rules", "weighted feature scores against per-level anchors, with hysteresis and debounce",
        [](ConfigReader& section) {
          RulesSettings s = load_rules_settings(section);
          std::string d = describe(s);
          return ConfiguredAnalyser{[s] { return std::unique_ptr<Analyser>(new RulesAnalyser(s)); }, std::move(d)};
        });
  r.add("dnn", "int8 take-over predictor (intention, time, quality) with verified robustness regions",
        [](ConfigReader& section) {
          dnn::DnnSettings s = dnn::load_dnn_settings(section);
          std::string d = dnn::describe(s);
          return ConfiguredAnalyser{[s] { return std::unique_ptr<Analyser>(new dnn::DnnAnalyser(s)); }, std::move(d)};
        });
  return r;
}

}  // namespace safescad::analyse
