#include "safescad/synth/commands.hpp"

#include <unistd.h>

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "safescad/synth/complete.hpp"
#include "safescad/synth/export.hpp"

namespace safescad::synth {

Spec load_spec_with_perception(const std::string& spec_path, const PerceptionSource& p) {
  if (p.perfect && !p.confusion_path.empty())
    throw std::invalid_argument("--confusion and --perfect-perception contradict each other");
  if (p.perfect && p.redraw_rate)
    throw std::invalid_argument("--redraw-rate and --perfect-perception contradict each other");
  Spec s = load_spec_file(spec_path.empty() ? default_spec_path() : spec_path);
  if (p.perfect) s.perception.reset();
  if (!p.confusion_path.empty()) {
    s.perception = load_perception_file(p.confusion_path, s, p.redraw_rate);
  } else if (p.redraw_rate) {
    if (!s.perception)
      throw std::invalid_argument("--redraw-rate: the spec has no perception model (give --confusion FILE)");
    s.perception->redraw.assign(s.perception->redraw.size(), number(*p.redraw_rate));
    validate_perception(*s.perception, s, "--redraw-rate");
  }
  return s;
}

std::string perception_summary_json(const Spec& s, const PerceptionSource& p) {
  if (!s.perception) return "null";
  nlohmann::ordered_json j;
  j["source"] = p.confusion_path.empty() ? "spec" : p.confusion_path;
  j["analyser"] = s.perception->analyser;
  j["identity"] = s.perception->identity(s.dims.levels);
  j["model"] = nlohmann::json::parse(perception_to_json(*s.perception, s));
  return j.dump();
}

void apply_mrm_source(Spec& s, const MrmSource& m) {
  if (m.off) {
    if (m.window || m.phases) throw std::invalid_argument("--no-mrm contradicts --mrm-window / --mrm-phases");
    s.mrm.reset();
    return;
  }
  if (!m.window && !m.phases) return;
  if (!m.window && !s.mrm)
    throw std::invalid_argument("--mrm-phases " + std::to_string(*m.phases) +
                                ": the spec has no [mrm] table, give the window with --mrm-window TAU");
  Mrm x = s.mrm.value_or(Mrm{Number{}, kDefaultMrmPhases});
  if (m.window) x.window = number(*m.window);
  if (m.phases) x.phases = *m.phases;
  validate_mrm(x, m.phases && !m.window ? "--mrm-phases" : "--mrm-window/--mrm-phases");
  s.mrm = x;
}

std::string mrm_summary_json(const Spec& s) {
  if (!s.mrm) return "null";
  nlohmann::ordered_json j;
  j["takeover_window"] = s.mrm->window.value;
  j["phases"] = s.mrm->phases;
  j["risk_mrm"] = s.risk_mrm.value;
  j["timer_level"] = s.level_names.back();
  return j.dump();
}

namespace {
Spec load_spec_for(const std::string& path, const PerceptionSource& p, const MrmSource& m) {
  Spec s = load_spec_with_perception(path, p);
  apply_mrm_source(s, m);
  return s;
}
}  // namespace

std::optional<Population> load_population_for(const PopulationSource& p, const Spec& base) {
  if (p.path.empty()) {
    if (!p.statistics.empty())
      throw std::invalid_argument("--population-statistic " + p.statistics.front() + ": needs --population-model");
    return std::nullopt;
  }
  Population pop = load_population(p.path, base);
  for (const auto& s : p.statistics) set_population_statistic(pop, s);
  return pop;
}

nlohmann::ordered_json population_summary(const Population& p) {
  nlohmann::ordered_json j;
  j["source"] = p.source;
  j["description"] = p.description;
  j["members"] = p.members.size();
  double w = 0;
  for (const auto& m : p.members) w += m.weight;
  j["total_weight"] = w;
  j["statistic"] = {
      {"nuisance", p.statistic_name(0)}, {"progress", p.statistic_name(1)}, {"risk", p.statistic_name(2)}};
  return j;
}

void population_command(const PopulationOptions& o, std::ostream& log) {
  if (o.out.empty()) throw std::invalid_argument("--out: the population file to write is required");
  const Spec base = load_spec_file(o.spec_path.empty() ? default_spec_path() : o.spec_path);
  const Population p = draw_population(base, o.members, o.factor_events, o.seed);
  const std::string text = population_json(p, base).dump(2) + "\n";
  // Read back before writing: the file must load to the same members.
  (void)parse_population_json(text, o.out, "", base);
  std::ofstream out(o.out, std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write the population to " + o.out);
  log << "wrote " << o.out << ": " << p.description << "\n";
}

std::string evaluate_command(const EvaluateOptions& o) {
  const DesignSpace ds(load_spec_for(o.spec_path, o.perception, o.mrm));
  const Options opts = parse_options(o.controller, ds);
  Evaluator ev(ds);
  EvalSettings st;
  st.method = o.method;
  st.epsilon = o.epsilon;
  if (auto pop = load_population_for(o.population, ds.spec())) {
    // The population's statistics, then every member's own values.
    const PopulationSpace ps(*pop, ds);
    PopulationEvaluator pe(ps);
    std::vector<Evaluation> each;
    const auto t0 = std::chrono::steady_clock::now();
    const Evaluation e = pe.evaluate(opts, st, &each);
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    nlohmann::ordered_json j;
    j["spec_id"] = ds.spec().id;
    j["controller"] = format_options(opts);
    j["population"] = population_summary(*pop);
    j["nuisance"] = e.value[0];
    j["progress"] = e.value[1];
    j["risk"] = e.value[2];
    j["bound"] = {{"nuisance", e.bound[0]}, {"progress", e.bound[1]}, {"risk", e.bound[2]}};
    j["microseconds"] = us;
    j["per_member"] = nlohmann::ordered_json::array();
    for (size_t i = 0; i < each.size(); ++i)
      j["per_member"].push_back({{"name", pop->members[i].name},
                                 {"weight", pop->members[i].weight},
                                 {"nuisance", each[i].value[0]},
                                 {"progress", each[i].value[1]},
                                 {"risk", each[i].value[2]}});
    return j.dump(2) + "\n";
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Evaluation e = ev.evaluate(opts, st);
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::ordered_json j;
  j["spec_id"] = ds.spec().id;
  j["controller"] = format_options(opts);
  j["perception"] = nlohmann::json::parse(perception_summary_json(ds.spec(), o.perception));
  j["nuisance"] = e.value[0];
  j["progress"] = e.value[1];
  j["risk"] = e.value[2];
  j["bound"] = {{"nuisance", e.bound[0]}, {"progress", e.bound[1]}, {"risk", e.bound[2]}};
  j["max_relative_bound"] = e.max_relative_bound();
  if (e.method == Method::deviation)
    j["rounding_indicator"] = {{"nuisance", e.rounding_indicator[0]},
                               {"progress", e.rounding_indicator[1]},
                               {"risk", e.rounding_indicator[2]}};
  j["remainder"] = e.method == Method::deviation ? e.remainder : "none (uniformisation)";
  j["method"] = method_name(e.method);
  j["fallback_used"] = e.fallback_used;
  j["reachable_states"] = e.states;
  if (e.method == Method::deviation) j["gap_certified"] = e.gap_certified;
  if (e.uniformisation_steps) j["uniformisation_steps"] = e.uniformisation_steps;
  j["microseconds"] = us;
  j["mrm"] = nlohmann::json::parse(mrm_summary_json(ds.spec()));
  if (ds.has_mrm()) {
    // The expected MRM count and the risk without the impulses (what the loop accrues).
    const MrmMeasures m = ev.mrm_measures(opts, st);
    j["mrm"]["expected_mrms"] = m.mrms;
    j["mrm"]["expected_mrms_bound"] = m.mrms_bound;
    j["mrm"]["risk_without_impulses"] = m.risk_state;
    j["mrm"]["risk_without_impulses_bound"] = m.risk_state_bound;
  }
  return j.dump(2) + "\n";
}

long default_local_search_budget(const SearchSettings& s) {
  const long n = std::max(2, s.population + (s.population & 1));
  return std::min(kDefaultLocalSearchBudget, 5 * n * (static_cast<long>(s.generations) + 1));
}

int search_command(const SearchOptions& o, std::ostream& log) {
  if (o.out_dir.empty()) throw std::invalid_argument("--out: an output directory is required");
  const DesignSpace ds(load_spec_for(o.spec_path, o.perception, o.mrm));
  SearchSettings st = o.search;
  const std::optional<Population> pop = load_population_for(o.population, ds.spec());
  if (pop && o.exhaustive)
    throw std::invalid_argument(
        "--exhaustive with --population-model: the enumeration is up to one chain's equivalence; search instead");
  if (pop) st.drivers = std::make_shared<const PopulationSpace>(*pop, ds);
  const bool tty = o.progress && ::isatty(2);
  auto last = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  if (tty) {
    st.on_generation = [&](const SearchProgress& p) {
      const auto now = std::chrono::steady_clock::now();
      if (p.generation != p.generations && now - last < std::chrono::milliseconds(100)) return;
      last = now;
      std::fprintf(stderr, "\rgeneration %d/%d  evaluations %ld (paid %ld)  front %d  hypervolume %.6f  %.1f s   ",
                   p.generation, p.generations, p.evaluations, p.unique_evaluations, p.front_size, p.hypervolume,
                   p.seconds);
      if (p.generation == p.generations) std::fprintf(stderr, "\n");
    };
  }
  st.local_search_budget = o.exhaustive                ? 0
                           : o.local_search_budget < 0 ? default_local_search_budget(st)
                                                       : o.local_search_budget;
  Seeds seeds;
  long user_seeds = 0;
  SearchResult res;
  long exhaustive_count = -1;
  if (o.exhaustive) {
    ExhaustiveSettings ex;
    ex.max_controllers = o.max_controllers;
    ex.threads = st.threads;
    ex.eval = st.eval;
    ExhaustiveResult er = exhaustive_front(ds, ex);
    res.front = std::move(er.front);
    res.stats.evaluations = res.stats.unique_evaluations = er.controllers;
    res.stats.front_size = static_cast<int>(res.front.size());
    res.stats.hypervolume = er.hypervolume;
    res.stats.seconds = er.seconds;
    res.max_relative_bound = er.max_relative_bound;
    exhaustive_count = er.controllers;
  } else {
    if (o.structural_seeds) {
      SeedSettings ss;
      ss.stateless_limit = o.stateless_limit;
      ss.weight_divisions = o.weight_divisions;
      seeds = structural_seeds(ds, ss);
      st.seeds = seeds.all;
    }
    if (!o.seed_controllers_path.empty()) {
      for (auto& c : load_controllers_file(o.seed_controllers_path, ds)) st.seeds.push_back(std::move(c));
      user_seeds = static_cast<long>(st.seeds.size() - seeds.all.size());
    }
    res = nsga2(ds, st);
  }
  const int chosen = choose_default(res.front, o.choice);
  nlohmann::ordered_json meta;
  meta["spec"] = o.spec_path.empty() ? default_spec_path() : o.spec_path;
  // The objectives of every table are predictions under this perception model.
  meta["perception"] = nlohmann::json::parse(perception_summary_json(ds.spec(), o.perception));
  meta["mrm"] = nlohmann::json::parse(mrm_summary_json(ds.spec()));
  // With a population every objective below is its statistic over the members.
  if (pop) meta["population_model"] = population_summary(*pop);
  if (o.exhaustive) {
    meta["exhaustive"] = {{"controllers", exhaustive_count},
                          {"equivalence", "controllers agreeing on every option their chain reaches"},
                          {"threads", st.threads},
                          {"epsilon", st.eval.epsilon}};
  } else {
    meta["population"] = st.population;
    meta["generations"] = st.generations;
    meta["seed"] = st.seed;
    meta["threads"] = st.threads;
    meta["epsilon"] = st.eval.epsilon;
    meta["archive"] = st.archive;
    meta["archive_limit"] = st.archive_limit;
    if (res.archive_epsilon > 0) meta["archive_epsilon"] = res.archive_epsilon;
    if (!st.seeds.empty())
      meta["seeds"] = {{"stateless", seeds.stateless},
                       {"ladders", seeds.ladders},
                       {"weighted_sum", seeds.weighted},
                       {"weighted_sum_skipped", seeds.weighted_skipped},
                       {"user", user_seeds},
                       {"paid_evaluations", res.seed_unique_evaluations},
                       {"seconds_building", seeds.seconds},
                       {"seconds_evaluating", res.seconds_seeding}};
    if (st.local_search_budget > 0)
      meta["local_search"] = {
          {"budget", st.local_search_budget},     {"pairs", st.local_search_pairs},
          {"evaluations", res.local.evaluations}, {"paid_evaluations", res.local.unique_evaluations},
          {"rounds", res.local.rounds},           {"explored", res.local.explored},
          {"entered", res.local.entered},         {"converged", res.local.converged},
          {"seconds", res.local.seconds}};
  }
  meta["choice_rule"] =
      "knee: among members meeting the bounds, the one nearest the ideal point after scaling each objective to [0,1] "
      "over those members";
  auto bound = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
  meta["max_nuisance"] = bound(o.choice.max_nuisance);
  meta["min_progress"] = bound(o.choice.min_progress);
  meta["max_risk"] = bound(o.choice.max_risk);
  const FrontFiles files = write_front(o.out_dir, ds, res, chosen, meta.dump());
  if (o.exhaustive) log << "exhaustive: " << exhaustive_count << " controllers up to chain equivalence\n";
  if (!st.seeds.empty())
    log << "seeds: " << st.seeds.size() << " (" << seeds.stateless << " stateless, " << seeds.ladders << " ladders, "
        << seeds.weighted << " new weighted-sum optima"
        << (seeds.weighted_skipped.empty() ? "" : " [skipped: " + seeds.weighted_skipped + "]") << ", " << user_seeds
        << " user), " << res.seed_unique_evaluations << " paid, built in " << seeds.seconds << " s, evaluated in "
        << res.seconds_seeding << " s\n";
  if (st.local_search_budget > 0)
    log << "local search: " << res.local.evaluations << " neighbours (" << res.local.unique_evaluations << " paid), "
        << res.local.explored << " members explored, " << res.local.entered << " entered the front, "
        << (res.local.converged ? "converged" : "budget spent") << ", " << res.local.seconds << " s\n";
  log << "search: " << res.stats.evaluations << " evaluations (" << res.stats.unique_evaluations << " paid) in "
      << res.stats.seconds << " s; front of " << res.front.size() << " controllers, hypervolume "
      << res.stats.hypervolume << "; max relative bound " << res.max_relative_bound << "\n";
  log << "wrote " << files.csv << ", " << files.json << ", " << files.tables.size() << " tables, "
      << files.pictures.size() << " pictures\n";
  if (chosen < 0) {
    log << "no front member meets the bounds (--max-nuisance/--min-progress/--max-risk); no default.json written\n";
    return 3;
  }
  const auto& c = res.front[static_cast<size_t>(chosen)];
  log << "default: " << files.default_table << " options " << format_options(c.options) << " nuisance " << c.value[0]
      << " progress " << c.value[1] << " risk " << c.value[2] << "\n";
  return 0;
}

void export_prism_command(const ExportOptions& o, std::ostream& log) {
  const DesignSpace ds(load_spec_for(o.spec_path, o.perception, o.mrm));
  Options opts;
  if (!o.controller.empty()) opts = parse_options(o.controller, ds);
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) throw std::runtime_error(o.out_dir + ": cannot create directory: " + ec.message());
  const std::string model = (fs::path(o.out_dir) / "design-space.prism").string();
  const std::string props = (fs::path(o.out_dir) / "objectives.props").string();
  for (const auto& [path, text] : {std::pair{model, prism_model(ds, o.controller.empty() ? nullptr : &opts)},
                                   std::pair{props, prism_properties(ds)}}) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out || !(out << text) || !out.flush()) throw std::runtime_error(path + ": cannot write");
  }
  log << "wrote " << model << " and " << props << "\n";
}

}  // namespace safescad::synth
