// Outputs of the synthesiser: the Pareto front (CSV, JSON, one controller table per member,
// the chosen default, SVG pictures of the pairwise projections) and the PRISM-language
// export of the design space with its CSL properties.
#pragma once
#include <string>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/synth/search.hpp"

namespace safescad::synth {

/// A sealed controller table for one controller, in the format safescad-plan loads.
ControllerTable make_table(const DesignSpace& ds, const Options& o, const std::array<double, 3>& value,
                           const std::string& id);

struct FrontFiles {
  std::string csv, json, default_table;
  std::vector<std::string> tables, pictures;
};
/// Writes everything under `dir` (created if missing). `chosen` indexes `res.front` (-1:
/// none eligible; no default table then). `meta` is copied into front.json. Throws
/// std::runtime_error naming the file on I/O failure.
FrontFiles write_front(const std::string& dir, const DesignSpace& ds, const SearchResult& res, int chosen,
                       const std::string& meta_json);

/// SVG scatter plot of objective `x` against `y` (0 nuisance, 1 progress, 2 risk).
std::string front_svg(const Spec& spec, const std::vector<Individual>& front, int chosen, int x, int y);

/// The design space in the PRISM language (CTMC). With `controller` the option constants
/// are defined; without, they are left undefined for -const on the PRISM/Storm command line.
std::string prism_model(const DesignSpace& ds, const Options* controller);
/// CSL properties: R{"nuisance"}=? [ C<=T ] and the other two.
std::string prism_properties(const DesignSpace& ds);

}  // namespace safescad::synth
