#include "safescad/synth/population.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <set>
#include <sstream>

#include "safescad/synth/rng.hpp"

namespace fs = std::filesystem;

namespace safescad::synth {
namespace {

std::string read_text(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SpecError(what + " " + path + ": cannot be read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string transition_name(const Spec& s, int from, int to) {
  return s.level_names[static_cast<size_t>(from)] + "->" + s.level_names[static_cast<size_t>(to)];
}

/// The base spec with `factors` applied to the driver rates.
void apply_factors(Spec& s, const std::vector<double>& factors) {
  const int n = s.dims.levels, a = s.alert_sets(), q = s.dims.speeds;
  for (int from = 0; from < n; ++from)
    for (int to = 0; to < n; ++to) {
      const double f = factors[static_cast<size_t>(from * n + to)];
      if (from == to || f == 1) continue;
      for (int k = 0; k < a * q; ++k) {
        Number& r = s.driver[static_cast<size_t>((from * n + to) * a * q + k)];
        r = number(r.value * f);
      }
    }
}

/// Standard normal (Box-Muller; one of the pair).
double normal(Rng& rng) {
  const double u = rng.uniform_open0(), v = rng.uniform();
  return std::sqrt(-2 * std::log(u)) * std::cos(2 * M_PI * v);
}

/// Gamma(k, 1) by Marsaglia and Tsang (k < 1 through Gamma(k + 1) U^(1/k)).
double gamma1(Rng& rng, double k) {
  if (k < 1) return gamma1(rng, k + 1) * std::pow(rng.uniform_open0(), 1 / k);
  const double d = k - 1.0 / 3, c = 1 / std::sqrt(9 * d);
  for (;;) {
    const double x = normal(rng);
    double v = 1 + c * x;
    if (v <= 0) continue;
    v = v * v * v;
    const double u = rng.uniform_open0();
    if (std::log(u) < 0.5 * x * x + d - d * v + d * std::log(v)) return d * v;
  }
}

}  // namespace

std::string Population::statistic_name(int objective) const {
  const double q = statistic[static_cast<size_t>(objective)];
  return q < 0 ? "mean" : "q" + shortest(q);
}

Population parse_population_json(const std::string& text, const std::string& source, const std::string& dir,
                                 const Spec& base) {
  auto fail = [&](const std::string& key, const std::string& what) -> void {
    throw SpecError("population " + source + ": key '" + key + "': " + what);
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw SpecError("population " + source + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) throw SpecError("population " + source + ": expected a JSON object, got " + j.type_name());
  for (const auto& [k, v] : j.items())
    if (k != "format" && k != "format_version" && k != "description" && k != "members" && k != "spec_id")
      fail(k, "unknown key (expected one of: description, format, format_version, members, spec_id)");
  if (!j.contains("format") || j["format"] != "safescad-population")
    fail("format", "must be \"safescad-population\", got " + (j.contains("format") ? j["format"].dump() : "nothing"));
  if (!j.contains("format_version") || j["format_version"] != 1)
    fail("format_version", "must be 1, got " + (j.contains("format_version") ? j["format_version"].dump() : "nothing"));
  if (j.contains("spec_id") && (!j["spec_id"].is_string() || j["spec_id"].get<std::string>() != base.id))
    fail("spec_id", "the population was written for spec " + j["spec_id"].dump() + ", the spec given is \"" + base.id +
                        "\" (pass the same --spec)");
  Population p;
  p.source = source;
  if (j.contains("description")) {
    if (!j["description"].is_string()) fail("description", "expected a string, got " + j["description"].dump());
    p.description = j["description"].get<std::string>();
  }
  if (!j.contains("members") || !j["members"].is_array() || j["members"].empty())
    fail("members", "expected a non-empty array of members");
  const int n = base.dims.levels;
  std::set<std::string> names;
  for (size_t i = 0; i < j["members"].size(); ++i) {
    const auto& m = j["members"][i];
    const std::string at = "members[" + std::to_string(i) + "]";
    if (!m.is_object()) fail(at, "expected an object, got " + m.dump());
    for (const auto& [k, v] : m.items())
      if (k != "name" && k != "weight" && k != "factors" && k != "perception")
        fail(at + "." + k, "unknown key (expected one of: factors, name, perception, weight)");
    PopulationMember mem;
    mem.name = "member-" + std::to_string(i + 1);
    if (m.contains("name")) {
      if (!m["name"].is_string() || m["name"].get<std::string>().empty())
        fail(at + ".name", "expected a non-empty string, got " + m["name"].dump());
      mem.name = m["name"].get<std::string>();
    }
    if (!names.insert(mem.name).second) fail(at + ".name", "\"" + mem.name + "\" names an earlier member too");
    if (m.contains("weight")) {
      const auto& w = m["weight"];
      if (!w.is_number() || !(w.get<double>() > 0) || !std::isfinite(w.get<double>()))
        fail(at + ".weight", "must be a finite number > 0, got " + w.dump());
      mem.weight = w.get<double>();
    }
    mem.factors.assign(static_cast<size_t>(n * n), 1.0);
    if (m.contains("factors")) {
      const auto& f = m["factors"];
      if (!f.is_object()) fail(at + ".factors", "expected an object {\"A->S\": factor, ...}, got " + f.dump());
      for (const auto& [k, v] : f.items()) {
        int from = -1, to = -1;
        for (int a = 0; a < n; ++a)
          for (int b = 0; b < n; ++b)
            if (a != b && transition_name(base, a, b) == k) from = a, to = b;
        if (from < 0) {
          std::string list;
          for (int a = 0; a < n; ++a)
            for (int b = 0; b < n; ++b)
              if (a != b) list += (list.empty() ? "" : ", ") + transition_name(base, a, b);
          fail(at + ".factors." + k, "is not a level change of spec " + base.id + " (expected one of: " + list + ")");
        }
        if (!v.is_number() || !(v.get<double>() > 0) || !(v.get<double>() <= 1e6))
          fail(at + ".factors." + k, "must be a number in (0, 1e6], got " + v.dump());
        mem.factors[static_cast<size_t>(from * n + to)] = v.get<double>();
      }
    }
    mem.spec = base;
    mem.spec.id = base.id + "#" + mem.name;
    apply_factors(mem.spec, mem.factors);
    if (m.contains("perception")) try {
        const auto& pj = m["perception"];
        if (pj.is_string()) {
          fs::path pp = pj.get<std::string>();
          if (pp.is_relative() && !dir.empty()) pp = fs::path(dir) / pp;
          mem.perception_source = pp.string();
          mem.spec.perception = load_perception_file(pp.string(), base);
        } else if (pj.is_object()) {
          mem.perception_source = source + " " + at + ".perception";
          mem.spec.perception = parse_perception_json(pj.dump(), mem.perception_source, base);
        } else {
          fail(at + ".perception", "expected a file name or a perception object, got " + pj.dump());
        }
      } catch (const SpecError& e) {
        const std::string what = e.what();
        if (what.rfind("population ", 0) == 0) throw;
        throw SpecError("population " + source + ": key '" + at + ".perception' (" + mem.name + "): " + what);
      }
    try {
      validate_spec(mem.spec);
    } catch (const SpecError& e) {
      throw SpecError("population " + source + ": " + at + " (" + mem.name + "): " + e.what());
    }
    p.members.push_back(std::move(mem));
  }
  return p;
}

Population load_population(const std::string& path, const Spec& base) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path))
      if (e.is_regular_file() && e.path().extension() == ".json") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw SpecError("population " + path + ": the directory has no *.json perception file");
    Population p;
    p.source = path;
    p.description = "the perception models in " + path + ", one member each";
    const int n = base.dims.levels;
    for (const auto& f : files) {
      PopulationMember m;
      m.name = f.stem().string();
      m.factors.assign(static_cast<size_t>(n * n), 1.0);
      m.perception_source = f.string();
      m.spec = base;
      m.spec.id = base.id + "#" + m.name;
      m.spec.perception = load_perception_file(f.string(), base);
      p.members.push_back(std::move(m));
    }
    return p;
  }
  if (!fs::is_regular_file(path, ec)) throw SpecError("population " + path + ": no such file or directory");
  return parse_population_json(read_text(path, "population"), path, fs::path(path).parent_path().string(), base);
}

nlohmann::ordered_json population_json(const Population& p, const Spec& base) {
  nlohmann::ordered_json j;
  j["format"] = "safescad-population";
  j["format_version"] = 1;
  j["spec_id"] = base.id;
  j["description"] = p.description;
  j["members"] = nlohmann::ordered_json::array();
  const int n = base.dims.levels;
  for (const auto& m : p.members) {
    nlohmann::ordered_json o;
    o["name"] = m.name;
    o["weight"] = m.weight;
    nlohmann::ordered_json f = nlohmann::ordered_json::object();
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b)
        if (a != b) f[transition_name(base, a, b)] = m.factors[static_cast<size_t>(a * n + b)];
    o["factors"] = f;
    if (m.spec.perception && !m.perception_source.empty())
      o["perception"] = nlohmann::ordered_json::parse(perception_to_json(*m.spec.perception, base));
    j["members"].push_back(std::move(o));
  }
  return j;
}

Population draw_population(const Spec& base, int members, double k, uint64_t seed) {
  if (members < 1) throw std::invalid_argument("--members " + std::to_string(members) + ": must be >= 1");
  if (!(k > 0) || !std::isfinite(k))
    throw std::invalid_argument("--factor-events " + shortest(k) + ": must be a finite number > 0");
  Population p;
  p.source = "drawn";
  p.description = std::to_string(members) + " drivers, each level change's rate factor drawn from Gamma(" +
                  shortest(k) + ", " + shortest(k) + ") (mean 1, cv " + shortest(1 / std::sqrt(k)) +
                  ": the adaptation estimator's factor prior), seed " + std::to_string(seed) + ", spec " + base.id;
  Rng rng(seed);
  const int n = base.dims.levels;
  for (int i = 0; i < members; ++i) {
    PopulationMember m;
    m.name = "driver-" + std::to_string(i + 1);
    m.factors.assign(static_cast<size_t>(n * n), 1.0);
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b)
        if (a != b) {
          m.factors[static_cast<size_t>(a * n + b)] = std::max(1e-6, gamma1(rng, k) / k);
        }
    m.spec = base;
    m.spec.id = base.id + "#" + m.name;
    apply_factors(m.spec, m.factors);
    p.members.push_back(std::move(m));
  }
  return p;
}

void set_population_statistic(Population& p, const std::string& text) {
  const auto eq = text.find('=');
  const std::string what = text.substr(0, eq == std::string::npos ? text.size() : eq);
  int o = -1;
  for (int i = 0; i < 3; ++i)
    if (what == kObjectiveNames[static_cast<size_t>(i)]) o = i;
  if (eq == std::string::npos || o < 0)
    throw std::invalid_argument("--population-statistic '" + text +
                                "': expected OBJECTIVE=mean or OBJECTIVE=Q (objective nuisance, progress or risk; Q "
                                "in (0, 1), e.g. risk=0.9)");
  std::string v = text.substr(eq + 1);
  if (v == "mean") {
    p.statistic[static_cast<size_t>(o)] = kMean;
    return;
  }
  if (!v.empty() && v[0] == 'q') v = v.substr(1);
  double q = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), q);
  if (r.ec != std::errc() || r.ptr != v.data() + v.size() || !(q > 0 && q < 1))
    throw std::invalid_argument("--population-statistic '" + text + "': the quantile level must be in (0, 1)");
  p.statistic[static_cast<size_t>(o)] = q;
}

double population_value(const std::vector<double>& v, const std::vector<double>& w, int objective, double q) {
  const double total = std::accumulate(w.begin(), w.end(), 0.0);
  if (q < 0) {
    double s = 0;
    for (size_t i = 0; i < v.size(); ++i) s += w[i] * v[i];
    return s / total;
  }
  // Quantile of the "bad" direction: ascending for nuisance and risk, descending for progress.
  std::vector<size_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), size_t{0});
  const bool up = objective != 1;
  std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return up ? v[a] < v[b] : v[a] > v[b]; });
  double cum = 0;
  for (size_t i : idx) {
    cum += w[i];
    if (cum >= q * total * (1 - 1e-12)) return v[i];
  }
  return v[idx.back()];
}

PopulationSpace::PopulationSpace(const Population& p, const DesignSpace& layout) : pop_(p) {
  if (p.members.empty()) throw SpecError("population " + p.source + ": no members");
  for (const auto& m : p.members) {
    if (m.spec.dims.levels != layout.dims().levels || m.spec.dims.alerts != layout.dims().alerts ||
        m.spec.dims.speeds != layout.dims().speeds)
      throw SpecError("population " + p.source + ": member " + m.name + " has other dimensions than spec " +
                      layout.spec().id);
    spaces_.push_back(std::make_unique<DesignSpace>(m.spec));
    if (spaces_.back()->option_count() != layout.option_count())
      throw SpecError("population " + p.source + ": member " + m.name + " has " +
                      std::to_string(spaces_.back()->option_count()) + " options, spec " + layout.spec().id + " " +
                      std::to_string(layout.option_count()));
    weights_.push_back(m.weight);
  }
}

std::array<uint64_t, 2> PopulationSpace::equivalence_fingerprint(const Options& o) const {
  uint64_t h0 = 0x6a09e667f3bcc908ull, h1 = 0xbb67ae8584caa73bull;
  for (const auto& ds : spaces_) {
    const auto f = ds->equivalence_fingerprint(o);
    uint64_t x = h0 ^ f[0], y = h1 ^ f[1];
    h0 = Rng::splitmix(x);
    h1 = Rng::splitmix(y);
  }
  return {h0, h1};
}

PopulationEvaluator::PopulationEvaluator(const PopulationSpace& ps) : ps_(ps) {
  for (const auto& ds : ps.spaces()) ev_.push_back(std::make_unique<Evaluator>(*ds));
}

Evaluation PopulationEvaluator::evaluate(const Options& o, const EvalSettings& st, std::vector<Evaluation>* members) {
  const size_t M = ev_.size();
  for (auto& v : v_) v.resize(M);
  std::array<double, 3> bmax{}, bmean{};
  const auto& w = ps_.weights();
  const double total = std::accumulate(w.begin(), w.end(), 0.0);
  Evaluation out;
  if (members) members->resize(M);
  for (size_t i = 0; i < M; ++i) {
    const Evaluation e = ev_[i]->evaluate(o, st);
    if (i == 0) {
      out.method = e.method;
      out.remainder = e.remainder;
      out.states = e.states;
    }
    out.fallback_used = out.fallback_used || e.fallback_used;
    for (size_t k = 0; k < 3; ++k) {
      v_[k][i] = e.value[k];
      bmax[k] = std::max(bmax[k], e.bound[k]);
      bmean[k] += w[i] * e.bound[k] / total;
    }
    if (members) (*members)[i] = e;
  }
  const auto& stat = ps_.population().statistic;
  for (size_t k = 0; k < 3; ++k) {
    out.value[k] = population_value(v_[k], w, static_cast<int>(k), stat[k]);
    out.bound[k] = stat[k] < 0 ? bmean[k] : bmax[k];
  }
  return out;
}

}  // namespace safescad::synth
