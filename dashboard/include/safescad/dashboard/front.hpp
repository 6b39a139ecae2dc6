// The front explorer's data: a `safescad-synth search --out DIR` directory (front.json and
// the tables/ it names, docs/synthesis.md) read once at start-up, every member's table
// loaded from its file (the grid the page shows is the file's, not front.json's copy), and
// the marked controllers (the shipped default and the front-*.json of deploy/controllers)
// matched to members by their options.
#pragma once
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "safescad/result.hpp"

namespace safescad::dashboard {

struct Mark {
  std::string label;  // e.g. "shipped default"
  std::string path;   // a controller table file
};

/// The marks of the shipped configuration under `controllers_dir` (default.json and every
/// front-*.json there).
std::vector<Mark> shipped_marks(const std::string& controllers_dir);

/// Reads DIR/front.json and every member's table. Errors name the file and what is wrong.
/// `domain` goes into each member's publish command.
Result<nlohmann::json> load_front(const std::string& dir, const std::vector<Mark>& marks, int domain = 0);

}  // namespace safescad::dashboard
