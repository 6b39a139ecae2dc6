// safescad-synth: the offline controller synthesiser. Sub-commands: evaluate, search,
// export-prism, dominated (docs/synthesis.md).
#include <cmath>
#include <iostream>
#include <limits>

#include <CLI/CLI.hpp>

#include "safescad/synth/commands.hpp"

int main(int argc, char** argv) {
  using namespace safescad::synth;
  CLI::App app{"safescad-synth: controller synthesis (exact CTMC evaluation, NSGA-II Pareto search)"};
  app.require_subcommand(1);
  const double nan = std::numeric_limits<double>::quiet_NaN();

  EvaluateOptions ev;
  std::string method = "deviation";
  auto* e = app.add_subcommand("evaluate", "evaluate one controller; prints JSON");
  e->add_option("--spec", ev.spec_path, "spec file (default: the default instance)");
  e->add_option("--controller", ev.controller, "options o1,...,oL in parameter order")->required();
  e->add_option("--method", method, "deviation (default) or uniformisation")
      ->check(CLI::IsMember({"deviation", "uniformisation"}));
  e->add_option("--epsilon", ev.epsilon, "target relative truncation bound")->check(CLI::Range(1e-15, 1e-3));

  SearchOptions so;
  so.choice = Choice{nan, nan, nan};
  bool quiet = false;
  auto* s = app.add_subcommand("search", "NSGA-II Pareto search; writes the front, tables, pictures");
  s->add_option("--spec", so.spec_path, "spec file (default: the default instance)");
  s->add_option("--out", so.out_dir, "output directory")->required();
  s->add_option("--population", so.search.population, "population size")->check(CLI::Range(4, 1000000));
  s->add_option("--generations", so.search.generations, "generations")->check(CLI::Range(0, 1000000));
  s->add_option("--seed", so.search.seed, "random seed");
  s->add_option("--threads", so.search.threads, "evaluation threads")->check(CLI::Range(1, 256));
  s->add_option("--epsilon", so.search.eval.epsilon, "target relative truncation bound")
      ->check(CLI::Range(1e-15, 1e-3));
  s->add_option("--max-nuisance", so.choice.max_nuisance, "bound for choosing the default");
  s->add_option("--min-progress", so.choice.min_progress, "bound for choosing the default (km)");
  s->add_option("--max-risk", so.choice.max_risk, "bound for choosing the default");
  bool no_archive = false;
  s->add_option("--archive-limit", so.search.archive_limit, "cap on the archive (front) size")
      ->check(CLI::Range(2, 100000000));
  s->add_flag("--no-archive", no_archive, "front = final population's first front (textbook NSGA-II)");
  s->add_flag("--quiet", quiet, "no progress line");
  bool no_seeds = false;
  s->add_flag("--no-seeds", no_seeds, "no structural seeds (stateless controllers, ladders, weighted-sum optima)");
  s->add_option("--local-search-budget", so.local_search_budget,
                "Pareto local search after the generations: paid evaluations (0: none; default 5 x population x "
                "(generations + 1), at most 50000)")
      ->check(CLI::Range(0L, 1000000000L));
  s->add_option("--seed-controllers", so.seed_controllers_path,
                "file of controllers to seed the search with (one o1,...,oL per line)");
  s->add_option("--weight-divisions", so.weight_divisions, "weighted-sum seeds: simplex lattice steps (0: none)")
      ->check(CLI::Range(0, 200));
  s->add_flag("--exhaustive", so.exhaustive,
              "enumerate every controller up to chain equivalence (small design spaces only)");
  s->add_option("--max-controllers", so.max_controllers, "--exhaustive: refuse above this many controllers")
      ->check(CLI::Range(1L, 1000000000000L));

  DominatedOptions dom;
  auto* d = app.add_subcommand("dominated", "is a controller weakly dominated by a written front? exit 0 yes, 4 no");
  d->add_option("--spec", dom.spec_path, "spec file (default: the default instance)");
  d->add_option("--front", dom.front_dir, "front directory written by search --out")->required();
  d->add_option("--controller", dom.controllers, "options o1,...,oL (repeatable)");
  d->add_option("--controllers", dom.controllers_path, "file: one controller o1,...,oL per line");

  ExportOptions xo;
  auto* x = app.add_subcommand("export-prism", "write the design space in the PRISM language + CSL properties");
  x->add_option("--spec", xo.spec_path, "spec file (default: the default instance)");
  x->add_option("--controller", xo.controller, "define the option constants (default: left undefined)");
  x->add_option("--out", xo.out_dir, "output directory (default: .)");

  for (auto [cmd, src] : {std::pair{e, &ev.perception}, std::pair{s, &so.perception}, std::pair{x, &xo.perception},
                          std::pair{d, &dom.perception}}) {
    cmd->add_option("--confusion", src->confusion_path,
                    "analyser perception model (JSON, docs/synthesis.md): the controller acts on the reported level");
    cmd->add_flag("--perfect-perception", src->perfect,
                  "ignore the spec's perception model (controller sees the true level)");
    cmd->add_option_function<double>(
           "--redraw-rate", [src](double k) { src->redraw_rate = k; },
           "redraw rate (1/s) of the analyser's report for every level and speed (needed for a safescad-validate "
           "counts file)")
        ->check(CLI::Range(0.0, 1e6));
  }
  for (auto [cmd, src] : {std::pair{e, &ev.population}, std::pair{s, &so.population}, std::pair{d, &dom.population}}) {
    cmd->add_option("--population-model", src->path,
                    "a population of drivers (a safescad-population file, or a directory of per-driver perception "
                    "files): the objectives are statistics over its members (docs/synthesis.md, \"Populations\")");
    cmd->add_option("--population-statistic", src->statistics,
                    "per objective the mean (default) or a quantile, e.g. risk=0.9 (repeatable)");
  }
  PopulationOptions po;
  auto* pp = app.add_subcommand("population", "draw a population of drivers (rate factors from the adapt prior)");
  pp->add_option("--spec", po.spec_path, "spec file (default: the default instance)");
  pp->add_option("--members", po.members, "number of drivers (default 50)")->check(CLI::Range(1, 100000));
  pp->add_option("--factor-events", po.factor_events,
                 "k of the Gamma(k, k) prior on each level change's rate factor (default 5: adapt's "
                 "factor_prior_events)")
      ->check(CLI::Range(0.01, 1e6));
  pp->add_option("--seed", po.seed, "random seed (default 1)");
  pp->add_option("--out", po.out, "the population file to write")->required();
  for (auto [cmd, src] :
       {std::pair{e, &ev.mrm}, std::pair{s, &so.mrm}, std::pair{x, &xo.mrm}, std::pair{d, &dom.mrm}}) {
    cmd->add_option_function<double>(
        "--mrm-window", [src](double t) { src->window = t; },
        "take-over window tau (s): the chain includes execute's minimum-risk manoeuvre (replaces the spec's [mrm])");
    cmd->add_option_function<int>(
        "--mrm-phases", [src](int k) { src->phases = k; },
        "Erlang phases approximating the deterministic window (default 30)");
    cmd->add_flag("--no-mrm", src->off, "no minimum-risk manoeuvre in the chain, whatever the spec says");
  }

  CLI11_PARSE(app, argc, argv);
  try {
    if (e->parsed()) {
      ev.method = method == "uniformisation" ? Method::uniformisation : Method::deviation;
      std::cout << evaluate_command(ev);
      return 0;
    }
    if (s->parsed()) {
      so.progress = !quiet;
      so.search.archive = !no_archive;
      so.structural_seeds = !no_seeds;
      return search_command(so, std::cout);
    }
    if (d->parsed()) return dominated_command(dom, std::cout);
    if (pp->parsed()) {
      population_command(po, std::cout);
      return 0;
    }
    if (x->parsed()) {
      export_prism_command(xo, std::cout);
      return 0;
    }
  } catch (const std::exception& ex) {
    std::cerr << "safescad-synth: " << ex.what() << "\n";
    return 2;
  }
  return 1;
}
