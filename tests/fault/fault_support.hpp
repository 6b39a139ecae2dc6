// Pieces both fault-test files use: the stats reader, the test controller table and the
// start of a loop up to (not including) the observer and the monitor.
#pragma once
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "loop_harness.hpp"
#include "safescad/controller_table.hpp"

namespace safescad::testing {

/// A stage's stats file; an empty object when the stage wrote none.
inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) return nlohmann::json::object();
  return nlohmann::json::parse(in);
}

/// S -> acoustic at nominal speed (combination 4), I -> both alerts at reduced speed (7).
inline ControllerTable acoustic_then_both(const std::string& id = "fault-test") {
  ControllerTable t;
  t.id = id;
  t.version = 1;
  t.dims = {3, 2, 2};
  t.options.assign(8, 4);
  t.options.insert(t.options.end(), 8, 7);
  seal(t);
  return t;
}

/// Saves `t` in the loop's directory and starts execute, plan (with that table and
/// `plan_extra`) and the oracle analyser, each with `env`. Returns the table's path. The
/// caller then calls loop.observe() and starts the monitor with its own drive.
inline std::string start_downstream(Loop& loop, const ControllerTable& t, const std::vector<std::string>& env = {},
                                    const std::vector<std::string>& plan_extra = {}) {
  const std::string table = loop.dir() + "/table.json";
  save_table_file(t, table).value_or_throw();
  std::vector<std::string> plan_args = {"--table", table};
  plan_args.insert(plan_args.end(), plan_extra.begin(), plan_extra.end());
  loop.start("execute", {}, env);
  loop.start("plan", plan_args, env);
  loop.start("analyse", {"--analyser", "oracle"}, env);
  return table;
}

}  // namespace safescad::testing
