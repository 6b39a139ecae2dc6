// The sub-commands as the executable runs them: JSON of evaluate, files of search and
// export-prism, bounds that exclude every member, other dimensions through a spec file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/synth/commands.hpp"

using namespace safescad::synth;
namespace fs = std::filesystem;

namespace {
fs::path tmp(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("synth-commands-test-" + name);
  fs::remove_all(p);
  return p;
}
}  // namespace

TEST(Commands, EvaluatePrintsTheThreeValuesAsJson) {
  EvaluateOptions o;
  o.controller = "4,4,4,4,4,4,4,4,7,7,7,7,7,7,7,7";
  const auto j = nlohmann::json::parse(evaluate_command(o));
  EXPECT_NEAR(j["progress"].get<double>(), 239.796382838, 1e-8);
  EXPECT_NEAR(j["nuisance"].get<double>(), 466.988424185, 1e-8);
  EXPECT_NEAR(j["risk"].get<double>(), 424.142038542, 1e-8);
  EXPECT_LE(j["max_relative_bound"].get<double>(), 1e-10);
  EXPECT_EQ(j["method"], "deviation");
  o.method = Method::uniformisation;
  const auto u = nlohmann::json::parse(evaluate_command(o));
  EXPECT_NEAR(u["risk"].get<double>(), j["risk"].get<double>(), 1e-9);
  o.controller = "4,4";
  EXPECT_THROW(evaluate_command(o), std::invalid_argument);
  o.spec_path = "/nonexistent/spec.toml";
  EXPECT_THROW(evaluate_command(o), SpecError);
}

TEST(Commands, SearchWritesFrontTablesAndDefault) {
  SearchOptions o;
  o.out_dir = tmp("search").string();
  o.search.population = 24;
  o.search.generations = 6;
  o.progress = false;
  std::ostringstream log;
  EXPECT_EQ(search_command(o, log), 0) << log.str();
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "front.csv"));
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "default.json"));
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "front-progress-risk.svg"));
  std::ifstream in(fs::path(o.out_dir) / "front.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["meta"]["seed"], 1);
  size_t tables = 0;
  for (const auto& e : fs::directory_iterator(fs::path(o.out_dir) / "tables"))
    tables += e.path().extension() == ".json";
  EXPECT_EQ(j["members"].size(), tables);
  EXPECT_GT(tables, 0u);
  EXPECT_TRUE(safescad::load_table_file((fs::path(o.out_dir) / "default.json").string()).ok());
  // Bounds no member meets: exit code 3, no default.
  SearchOptions strict = o;
  strict.out_dir = tmp("search-strict").string();
  strict.choice.max_nuisance = 0.5;
  strict.choice.min_progress = 239.99;
  strict.choice.max_risk = 1;
  std::ostringstream log2;
  EXPECT_EQ(search_command(strict, log2), 3);
  EXPECT_FALSE(fs::exists(fs::path(strict.out_dir) / "default.json"));
  fs::remove_all(o.out_dir);
  fs::remove_all(strict.out_dir);
}

TEST(Commands, OtherDimensionsThroughASpecFile) {
  const fs::path dir = tmp("scaled");
  fs::create_directories(dir);
  const std::string spec = (dir / "scaled.toml").string();
  {
    std::ofstream out(spec);
    out << spec_to_toml(make_scaled_spec(3, 3, 2));
  }
  SearchOptions o;
  o.spec_path = spec;
  o.out_dir = (dir / "out").string();
  o.search.population = 20;
  o.search.generations = 4;
  o.progress = false;
  std::ostringstream log;
  EXPECT_EQ(search_command(o, log), 0);
  auto t = safescad::load_table_file((fs::path(o.out_dir) / "default.json").string());
  ASSERT_TRUE(t.ok()) << t.error().message;
  EXPECT_EQ(t->dims, (safescad::Dimensions{3, 3, 2}));
  EXPECT_EQ(t->options.size(), 32u);
  ExportOptions x;
  x.spec_path = spec;
  x.out_dir = (dir / "prism").string();
  export_prism_command(x, log);
  EXPECT_TRUE(fs::exists(dir / "prism" / "design-space.prism"));
  EXPECT_TRUE(fs::exists(dir / "prism" / "objectives.props"));
  fs::remove_all(dir);
}

TEST(Commands, PerceptionModelFromAFile) {
  const fs::path dir = tmp("perception");
  fs::create_directories(dir);
  const Spec spec = load_spec_file(default_spec_path());
  Perception p;
  p.analyser = "test";
  const double m[3][3] = {{0.96, 0.03, 0.01}, {0.07, 0.88, 0.05}, {0.02, 0.10, 0.88}};
  for (int v = 0; v < 2; ++v)
    for (const auto& row : m)
      for (double x : row) p.confusion.push_back(Number{x, ""});
  p.redraw.assign(6, Number{0.05, "0.05"});
  const std::string file = (dir / "confusion.json").string();
  {
    std::ofstream out(file);
    out << perception_to_json(p, spec);
  }
  EvaluateOptions e;
  e.controller = "0,0,5,6,7,1,2,2,5,0,5,1,7,5,6,1";
  const auto perfect = nlohmann::json::parse(evaluate_command(e));
  EXPECT_TRUE(perfect["perception"].is_null());
  e.perception.confusion_path = file;
  const auto j = nlohmann::json::parse(evaluate_command(e));
  EXPECT_EQ(j["perception"]["analyser"], "test");
  EXPECT_EQ(j["perception"]["source"], file);
  EXPECT_FALSE(j["perception"]["identity"].get<bool>());
  EXPECT_LE(j["max_relative_bound"].get<double>(), 1e-10);
  EXPECT_NE(j["risk"].get<double>(), perfect["risk"].get<double>());
  e.method = Method::uniformisation;
  const auto u = nlohmann::json::parse(evaluate_command(e));
  for (const char* k : {"nuisance", "progress", "risk"})
    EXPECT_NEAR(u[k].get<double>(), j[k].get<double>(), 1e-11 * j[k].get<double>()) << k;
  // Contradictory options; a bad file names the file.
  e.perception.perfect = true;
  EXPECT_THROW(evaluate_command(e), std::invalid_argument);
  e.perception.perfect = false;
  e.perception.confusion_path = (dir / "missing.json").string();
  EXPECT_THROW(evaluate_command(e), SpecError);

  // search synthesises for the analyser: a front whose tables load, recorded with the model.
  SearchOptions s;
  s.out_dir = (dir / "out").string();
  s.perception.confusion_path = file;
  s.search.population = 24;
  s.search.generations = 6;
  s.progress = false;
  std::ostringstream log;
  ASSERT_EQ(search_command(s, log), 0) << log.str();
  std::ifstream in(fs::path(s.out_dir) / "front.json");
  const auto f = nlohmann::json::parse(in);
  EXPECT_EQ(f["meta"]["perception"]["analyser"], "test");
  ASSERT_GT(f["members"].size(), 0u);
  // Every member's objectives are the perception-aware values of its options.
  EvaluateOptions check;
  check.perception.confusion_path = file;
  for (size_t i = 0; i < f["members"].size() && i < 20; ++i) {
    const auto& mem = f["members"][i];
    std::string opts;
    for (const auto& x : mem["options"]) opts += (opts.empty() ? "" : ",") + std::to_string(x.get<int>());
    check.controller = opts;
    const auto v = nlohmann::json::parse(evaluate_command(check));
    EXPECT_NEAR(v["risk"].get<double>(), mem["risk"].get<double>(), 1e-9 * v["risk"].get<double>()) << opts;
  }
  EXPECT_TRUE(safescad::load_table_file((fs::path(s.out_dir) / "default.json").string()).ok());
  // export-prism of the perception-aware design space.
  ExportOptions x;
  x.perception.confusion_path = file;
  x.out_dir = (dir / "prism").string();
  export_prism_command(x, log);
  std::ifstream pm(dir / "prism" / "design-space.prism");
  std::ostringstream text;
  text << pm.rdbuf();
  EXPECT_NE(text.str().find("r : [0..2] init 0;"), std::string::npos);
  EXPECT_NE(text.str().find("const double p_nominal_S_I = "), std::string::npos);
  fs::remove_all(dir);
}

TEST(Commands, ValidateCountsFileWithRedrawRate) {
  const fs::path dir = tmp("counts");
  fs::create_directories(dir);
  const std::string file = (dir / "confusion.json").string();
  {
    nlohmann::json j = {{"format", "safescad-confusion"}, {"format_version", 1}, {"analyser", "rules"}, {"speeds", 2}};
    for (int v = 0; v < 2; ++v)
      j["matrices"].push_back({{"speed", v}, {"counts", {{950, 40, 0, 10}, {30, 960, 10, 0}, {0, 20, 970, 10}}}});
    std::ofstream out(file);
    out << j.dump();
  }
  EvaluateOptions e;
  e.controller = "0,0,5,6,7,1,2,2,5,0,5,1,7,5,6,1";
  e.perception.confusion_path = file;
  EXPECT_THROW(evaluate_command(e), SpecError);  // a counts file needs a redraw rate
  e.perception.redraw_rate = 0.05;
  const auto j = nlohmann::json::parse(evaluate_command(e));
  EXPECT_EQ(j["perception"]["analyser"], "rules");
  EXPECT_LE(j["max_relative_bound"].get<double>(), 1e-10);
  // A redraw rate without any perception model, or with --perfect-perception, is refused.
  EvaluateOptions f;
  f.controller = e.controller;
  f.perception.redraw_rate = 0.05;
  EXPECT_THROW(evaluate_command(f), std::invalid_argument);
  f.perception.perfect = true;
  EXPECT_THROW(evaluate_command(f), std::invalid_argument);
  fs::remove_all(dir);
}
