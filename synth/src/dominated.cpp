// safescad-synth dominated: the check a safety reviewer runs on a hand-written controller
// against a written front (docs/synthesis.md, "Complete fronts").
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "safescad/synth/commands.hpp"
#include "safescad/synth/complete.hpp"

namespace safescad::synth {

std::vector<Options> load_controllers_file(const std::string& path, const DesignSpace& ds) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read controllers file");
  std::vector<Options> out;
  std::string line;
  for (int no = 1; std::getline(in, line); ++no) {
    if (const size_t h = line.find('#'); h != std::string::npos) line.erase(h);
    const size_t b = line.find_first_not_of(" \t\r"), e = line.find_last_not_of(" \t\r");
    if (b == std::string::npos) continue;
    try {
      out.push_back(parse_options(line.substr(b, e - b + 1), ds));
    } catch (const std::exception& ex) {
      throw std::invalid_argument(path + ":" + std::to_string(no) + ": " + ex.what());
    }
  }
  if (out.empty()) throw std::invalid_argument(path + ": no controller in the file (one o1,...,oL per line)");
  return out;
}

namespace {
std::string percent(double diff, double base) {
  if (base == 0) return "";
  char b[32];
  std::snprintf(b, sizeof b, " (%.3g %%)", 100 * diff / std::abs(base));
  return b;
}
}  // namespace

int dominated_command(const DominatedOptions& o, std::ostream& log) {
  if (o.front_dir.empty()) throw std::invalid_argument("--front: a front directory (search --out DIR) is required");
  if (o.controllers.empty() == o.controllers_path.empty())
    throw std::invalid_argument("give exactly one of --controller (repeatable) and --controllers FILE");
  Spec spec = load_spec_with_perception(o.spec_path, o.perception);
  apply_mrm_source(spec, o.mrm);
  const DesignSpace ds(spec);
  namespace fs = std::filesystem;
  const std::string path = (fs::path(o.front_dir) / "front.json").string();
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read (is --front a directory written by search --out?)");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& ex) {
    throw std::runtime_error(path + ": not JSON: " + ex.what());
  }
  if (!j.is_object() || j.value("format", "") != "safescad-synth-front")
    throw std::runtime_error(path + ": key 'format': expected \"safescad-synth-front\"");
  const std::string sid = j.value("spec_id", "");
  if (sid != ds.spec().id)
    throw std::invalid_argument(path + ": the front was synthesised for spec '" + sid + "', the spec given is '" +
                                ds.spec().id + "' (pass the same --spec)");
  // The front's objectives are predictions under its perception and MRM model: the
  // controller must be evaluated under the same ones.
  const nlohmann::json meta = j.value("meta", nlohmann::json::object());
  const nlohmann::json ours_p = nlohmann::json::parse(perception_summary_json(ds.spec(), o.perception));
  const nlohmann::json theirs_p = meta.value("perception", nlohmann::json());
  const bool same_p = ours_p.is_null()
                          ? theirs_p.is_null()
                          : (theirs_p.is_object() && theirs_p.value("model", nlohmann::json()) == ours_p["model"]);
  if (!same_p)
    throw std::invalid_argument(path + ": the front's perception model differs from the one given (" +
                                (theirs_p.is_null() ? std::string("front: perfect perception")
                                                    : "front: " + theirs_p.value("source", std::string("?"))) +
                                "); pass the same --confusion / --perfect-perception");
  const nlohmann::json ours_m = nlohmann::json::parse(mrm_summary_json(ds.spec()));
  if (meta.value("mrm", nlohmann::json()) != ours_m)
    throw std::invalid_argument(path + ": the front's MRM model (" + meta.value("mrm", nlohmann::json()).dump() +
                                ") differs from the one given (" + ours_m.dump() +
                                "); pass the same --mrm-window / --mrm-phases");
  // A population front's objectives are the population's statistics (population.hpp).
  const std::optional<Population> pop = load_population_for(o.population, ds.spec());
  const nlohmann::json theirs_pop = meta.value("population_model", nlohmann::json());
  if (pop.has_value() != theirs_pop.is_object())
    throw std::invalid_argument(path + (pop ? ": the front was synthesised for the spec's one driver, not a population"
                                            : ": the front was synthesised for a population of drivers (" +
                                                  theirs_pop.value("source", std::string("?")) +
                                                  "); pass the same --population-model / --population-statistic"));
  if (pop) {
    const nlohmann::json ours_pop = population_summary(*pop);
    for (const char* k : {"members", "description", "statistic"})
      if (theirs_pop.value(k, nlohmann::json()) != ours_pop[k])
        throw std::invalid_argument(path + ": the front's population model differs from the one given in '" + k +
                                    "' (front: " + theirs_pop.value(k, nlohmann::json()).dump() +
                                    ", given: " + ours_pop[k].dump() + ")");
  }
  std::vector<Individual> front;
  std::vector<std::string> tables;
  if (!j.contains("members") || !j["members"].is_array())
    throw std::runtime_error(path + ": key 'members': expected an array");
  for (size_t i = 0; i < j["members"].size(); ++i) {
    const auto& m = j["members"][i];
    try {
      Individual x;
      x.options = m.at("options").get<Options>();
      ds.check(x.options);
      x.value = {m.at("nuisance").get<double>(), m.at("progress").get<double>(), m.at("risk").get<double>()};
      x.bound = m.at("bound").get<std::array<double, 3>>();
      front.push_back(std::move(x));
      tables.push_back(m.value("table", std::string()));
    } catch (const std::exception& ex) {
      throw std::runtime_error(path + ": members[" + std::to_string(i) + "]: " + ex.what());
    }
  }
  std::vector<Options> cs;
  if (!o.controllers_path.empty()) {
    cs = load_controllers_file(o.controllers_path, ds);
  } else {
    for (const auto& c : o.controllers) {
      try {
        cs.push_back(parse_options(c, ds));
      } catch (const std::exception& ex) {
        throw std::invalid_argument("--controller " + c + ": " + ex.what());
      }
    }
  }
  const Normalisation norm = Normalisation::from_spec(ds.spec());
  Evaluator ev(ds);
  std::unique_ptr<PopulationSpace> ps;
  std::unique_ptr<PopulationEvaluator> pe;
  if (pop) {
    ps = std::make_unique<PopulationSpace>(*pop, ds);
    pe = std::make_unique<PopulationEvaluator>(*ps);
  }
  int undominated = 0;
  for (size_t i = 0; i < cs.size(); ++i) {
    const Evaluation e = pe ? pe->evaluate(cs[i], EvalSettings{}) : ev.evaluate(cs[i]);
    log << "controller " << format_options(cs[i]) << ": nuisance " << e.value[0] << " progress " << e.value[1]
        << " risk " << e.value[2] << "\n";
    const DominanceVerdict v = weakly_dominated_by(front, e.value, e.bound, norm);
    if (v.dominated) {
      const Individual& m = front[static_cast<size_t>(v.member)];
      log << "  weakly dominated by member " << v.member
          << (tables[static_cast<size_t>(v.member)].empty() ? "" : " (" + tables[static_cast<size_t>(v.member)] + ")")
          << " options " << format_options(m.options);
      if (v.equal) {
        log << ": the same objectives (within the certified bounds)\n";
      } else {
        log << ": nuisance " << m.value[0] << " (" << v.improvement[0] << " less"
            << percent(v.improvement[0], e.value[0]) << "), progress " << m.value[1] << " (" << v.improvement[1]
            << " km more" << percent(v.improvement[1], e.value[1]) << "), risk " << m.value[2] << " ("
            << v.improvement[2] << " less" << percent(v.improvement[2], e.value[2]) << ")\n";
      }
    } else {
      ++undominated;
      log << "  NOT weakly dominated by any of the " << front.size()
          << " members: it would enter the front. To add it, put it in a file (one controller per line) and run "
             "search with --seed-controllers FILE (same --spec and model options), or check the front's "
             "completeness with a larger --local-search-budget\n";
    }
  }
  log << (cs.size() - static_cast<size_t>(undominated)) << " of " << cs.size() << " controllers weakly dominated by "
      << path << "\n";
  return undominated ? 4 : 0;
}

}  // namespace safescad::synth
