// Populations of drivers (population.hpp, docs/synthesis.md "Populations"): members built
// from factors evaluate as the hand-scaled spec does, the statistics (weighted mean and
// quantiles), the prior's draw, the file format and its errors, the directory form, and the
// search on a population (memo, identical members, the dominated check).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "safescad/synth/commands.hpp"
#include "safescad/synth/population.hpp"
#include "safescad/synth/search.hpp"

using namespace safescad::synth;
namespace fs = std::filesystem;

namespace {
const Options kDefaultV2 = {0, 7, 4, 6, 4, 0, 6, 0, 5, 2, 1, 4, 5, 5, 4, 3};
const Options kLowRiskV2 = {4, 4, 4, 4, 4, 0, 4, 4, 7, 6, 7, 7, 6, 6, 6, 7};

Spec base() { return load_spec_file(default_spec_path()); }

fs::path tmp(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("synth-population-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(p);
  return p;
}

std::string two_members_json() {
  return R"({"format": "safescad-population", "format_version": 1, "description": "two",
             "members": [{"name": "slow", "weight": 3, "factors": {"A->S": 0.5, "I->A": 2}},
                         {"name": "fast", "factors": {"A->I": 4, "S->I": 3}}]})";
}

/// The base spec with one level change's rates scaled by hand (every alert set and speed).
Spec scaled(Spec s, int from, int to, double f) {
  const int n = s.dims.levels, k = s.alert_sets() * s.dims.speeds;
  for (int c = 0; c < k; ++c) {
    Number& r = s.driver[static_cast<size_t>((from * n + to) * k + c)];
    r = number(r.value * f);
  }
  return s;
}

std::array<double, 3> values(const Spec& s, const Options& o) {
  const DesignSpace ds(s);
  Evaluator ev(ds);
  return ev.evaluate(o).value;
}
}  // namespace

TEST(Population, MembersEvaluateAsTheirHandScaledSpecsAndTheMeanIsWeighted) {
  const Spec b = base();
  const Population p = parse_population_json(two_members_json(), "two.json", "", b);
  ASSERT_EQ(p.members.size(), 2u);
  EXPECT_EQ(p.members[0].name, "slow");
  EXPECT_EQ(p.members[0].weight, 3);
  EXPECT_EQ(p.members[1].weight, 1);
  const auto slow = values(scaled(scaled(b, 0, 1, 0.5), 2, 0, 2), kDefaultV2);
  const auto fast = values(scaled(scaled(b, 0, 2, 4), 1, 2, 3), kDefaultV2);
  EXPECT_EQ(values(p.members[0].spec, kDefaultV2), slow);
  EXPECT_EQ(values(p.members[1].spec, kDefaultV2), fast);
  const DesignSpace ds(b);
  const PopulationSpace ps(p, ds);
  PopulationEvaluator pe(ps);
  std::vector<Evaluation> each;
  const Evaluation e = pe.evaluate(kDefaultV2, EvalSettings{}, &each);
  ASSERT_EQ(each.size(), 2u);
  for (int o = 0; o < 3; ++o) {
    EXPECT_NEAR(e.value[o], (3 * slow[o] + fast[o]) / 4, 1e-9 * std::abs(slow[o] + fast[o]));
    EXPECT_GT(e.bound[o], 0);
  }
  // The faster-to-inattention driver has more risk: the members really differ.
  EXPECT_GT(fast[2], 1.5 * slow[2]);
}

TEST(Population, QuantilesTakeTheBadSideOfEachObjective) {
  const std::vector<double> v = {10, 40, 20, 30}, w = {1, 1, 1, 1};
  EXPECT_EQ(population_value(v, w, 2, kMean), 25);
  EXPECT_EQ(population_value(v, w, 2, 0.75), 30);  // risk: at least 3 of 4 at most 30
  EXPECT_EQ(population_value(v, w, 2, 0.76), 40);
  EXPECT_EQ(population_value(v, w, 0, 0.5), 20);
  EXPECT_EQ(population_value(v, w, 1, 0.75), 20);  // progress: at least 3 of 4 make at least 20
  EXPECT_EQ(population_value(v, w, 1, 0.5), 30);
  EXPECT_EQ(population_value(v, {1, 1, 1, 5}, 2, 0.5), 30);  // weights: 30 carries 5 of 8
  Population p;
  set_population_statistic(p, "risk=0.9");
  set_population_statistic(p, "nuisance=q0.8");
  EXPECT_EQ(p.statistic[2], 0.9);
  EXPECT_EQ(p.statistic[0], 0.8);
  EXPECT_EQ(p.statistic_name(2), "q0.9");
  EXPECT_EQ(p.statistic_name(1), "mean");
  set_population_statistic(p, "risk=mean");
  EXPECT_EQ(p.statistic[2], kMean);
  for (const char* bad : {"risk", "risk=1", "risk=0", "danger=0.9", "risk=0.9x", "risk=-0.5"}) {
    try {
      set_population_statistic(p, bad);
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

TEST(Population, AQuantileObjectiveIsThatMembersValue) {
  const Spec b = base();
  Population p = parse_population_json(two_members_json(), "two.json", "", b);
  set_population_statistic(p, "risk=0.9");  // the fast driver's risk: weight 1 of 4 above q 0.75
  const DesignSpace ds(b);
  const PopulationSpace ps(p, ds);
  PopulationEvaluator pe(ps);
  std::vector<Evaluation> each;
  const Evaluation e = pe.evaluate(kLowRiskV2, EvalSettings{}, &each);
  EXPECT_EQ(e.value[2], std::max(each[0].value[2], each[1].value[2]));
  EXPECT_EQ(e.bound[2], std::max(each[0].bound[2], each[1].bound[2]));
  EXPECT_NEAR(e.value[0], (3 * each[0].value[0] + each[1].value[0]) / 4, 1e-9 * e.value[0]);
}

TEST(Population, TheDrawFollowsTheFactorPriorAndIsReproducible) {
  const Spec b = base();
  const Population p = draw_population(b, 3000, 5, 11);
  const Population q = draw_population(b, 3000, 5, 11);
  ASSERT_EQ(p.members.size(), 3000u);
  EXPECT_EQ(p.members[7].factors, q.members[7].factors);
  EXPECT_NE(p.members[7].factors, draw_population(b, 3000, 5, 12).members[7].factors);
  // Gamma(5, 5): mean 1, cv 1/sqrt(5) = 0.447; with 3000 draws the sample mean's sd is 0.008.
  for (int t : {1, 2, 3, 5, 6, 7}) {  // the six level changes of the 3-level spec (from * 3 + to)
    double s = 0, s2 = 0;
    for (const auto& m : p.members) {
      s += m.factors[static_cast<size_t>(t)];
      s2 += m.factors[static_cast<size_t>(t)] * m.factors[static_cast<size_t>(t)];
    }
    const double mean = s / 3000, sd = std::sqrt(s2 / 3000 - mean * mean);
    EXPECT_NEAR(mean, 1.0, 0.035) << t;
    EXPECT_NEAR(sd / mean, 1 / std::sqrt(5.0), 0.04) << t;
  }
  for (int t : {0, 4, 8}) EXPECT_EQ(p.members[0].factors[static_cast<size_t>(t)], 1.0);
  EXPECT_THROW(draw_population(b, 0, 5, 1), std::invalid_argument);
  EXPECT_THROW(draw_population(b, 5, 0, 1), std::invalid_argument);
}

TEST(Population, TheFileRoundTripsToTheSameMembers) {
  const Spec b = base();
  const Population p = draw_population(b, 5, 2, 3);
  const std::string text = population_json(p, b).dump(2);
  const Population r = parse_population_json(text, "r.json", "", b);
  ASSERT_EQ(r.members.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(r.members[i].name, p.members[i].name);
    EXPECT_EQ(r.members[i].factors, p.members[i].factors);
    EXPECT_EQ(values(r.members[i].spec, kDefaultV2), values(p.members[i].spec, kDefaultV2));
  }
}

TEST(Population, BadFilesNameTheKeyAndTheValue) {
  const Spec b = base();
  auto error_of = [&](const std::string& members) {
    try {
      parse_population_json(R"({"format": "safescad-population", "format_version": 1, "members": )" + members + "}",
                            "bad.json", "", b);
    } catch (const SpecError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  auto expect = [&](const std::string& members, const std::string& part) {
    const std::string e = error_of(members);
    EXPECT_NE(e.find(part), std::string::npos) << members << " -> " << e;
    EXPECT_NE(e.find("bad.json"), std::string::npos) << e;
  };
  expect("[]", "'members'");
  expect(R"([{"factors": {"A->A": 2}}])", "'members[0].factors.A->A': is not a level change");
  expect(R"([{"factors": {"A->S": 0}}])", "'members[0].factors.A->S': must be a number in (0, 1e6], got 0");
  expect(R"([{"factors": {"A->S": "fast"}}])", "got \"fast\"");
  expect(R"([{"weight": 0}])", "'members[0].weight': must be a finite number > 0, got 0");
  expect(R"([{"name": "x"}, {"name": "x"}])", "'members[1].name': \"x\" names an earlier member too");
  expect(R"([{"rates": 1}])", "'members[0].rates': unknown key");
  expect(R"([{"perception": 3}])", "'members[0].perception': expected a file name or a perception object");
  expect(R"([{"perception": "/nonexistent/p.json"}])", "/nonexistent/p.json");
  try {
    parse_population_json(R"({"format": "safescad-population", "format_version": 1, "spec_id": "other",
                               "members": [{}]})",
                          "other.json", "", b);
    ADD_FAILURE() << "a population of another spec was accepted";
  } catch (const SpecError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'spec_id': the population was written for spec \"other\""),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(parse_population_json("{", "x.json", "", b), SpecError);
  EXPECT_THROW(parse_population_json(R"({"format": "other", "format_version": 1, "members": [{}]})", "x", "", b),
               SpecError);
  EXPECT_THROW(load_population("/nonexistent/population.json", b), SpecError);
}

TEST(Population, ADirectoryOfPerceptionFilesIsOneMemberEach) {
  const Spec b = base();
  const fs::path dir = tmp("dir");
  fs::create_directories(dir);
  // Perfect reports after a lag (hold model): 2 s for driver-1, 20 s for driver-2.
  Perception p1 = identity_perception(b, 0.5), p2 = identity_perception(b, 0.05);
  p1.hold_on_change = p2.hold_on_change = true;
  std::ofstream(dir / "driver-2.json") << perception_to_json(p2, b);
  std::ofstream(dir / "driver-1.json") << perception_to_json(p1, b);
  std::ofstream(dir / "notes.txt") << "not a member";
  const Population p = load_population(dir.string(), b);
  ASSERT_EQ(p.members.size(), 2u);
  EXPECT_EQ(p.members[0].name, "driver-1");
  Spec s1 = b;
  s1.perception = p1;
  EXPECT_EQ(values(p.members[0].spec, kDefaultV2), values(s1, kDefaultV2));
  // A slower report (lag 20 s against 2 s) costs risk.
  EXPECT_GT(values(p.members[1].spec, kDefaultV2)[2], values(p.members[0].spec, kDefaultV2)[2]);
  const fs::path empty = tmp("empty");
  fs::create_directories(empty);
  EXPECT_THROW(load_population(empty.string(), b), SpecError);
  fs::remove_all(dir);
  fs::remove_all(empty);
}

// Two identical members (factors 1) give exactly the plain search's front: the population
// path changes the memo key and the evaluator, not the search.
TEST(PopulationSearch, IdenticalMembersGiveThePlainSearchsFront) {
  const Spec b = base();
  const DesignSpace ds(b);
  SearchSettings st;
  st.population = 40;
  st.generations = 20;
  st.seed = 5;
  const SearchResult plain = nsga2(ds, st);
  Population p = parse_population_json(
      R"({"format": "safescad-population", "format_version": 1, "members": [{"name": "a"}, {"name": "b"}]})", "same",
      "", b);
  st.drivers = std::make_shared<const PopulationSpace>(p, ds);
  const SearchResult pop = nsga2(ds, st);
  ASSERT_EQ(pop.front.size(), plain.front.size());
  for (size_t i = 0; i < plain.front.size(); ++i) {
    EXPECT_EQ(pop.front[i].options, plain.front[i].options);
    for (int o = 0; o < 3; ++o) EXPECT_NEAR(pop.front[i].value[o], plain.front[i].value[o], 1e-12 * 1e4);
  }
  EXPECT_EQ(pop.stats.unique_evaluations, plain.stats.unique_evaluations);
}

// On a real population every front member's values are the population's statistics (the
// memo gives each controller its own members' values), and no member dominates another.
TEST(PopulationSearch, FrontValuesAreThePopulationsStatistics) {
  const Spec b = base();
  const DesignSpace ds(b);
  Population p = draw_population(b, 6, 5, 21);
  set_population_statistic(p, "risk=0.8");
  SearchSettings st;
  st.population = 40;
  st.generations = 15;
  st.drivers = std::make_shared<const PopulationSpace>(p, ds);
  const SearchResult r = nsga2(ds, st);
  ASSERT_GT(r.front.size(), 5u);
  PopulationEvaluator pe(*st.drivers);
  for (size_t i = 0; i < r.front.size(); i += 3) {
    const Evaluation e = pe.evaluate(r.front[i].options, st.eval);
    for (int o = 0; o < 3; ++o) EXPECT_EQ(r.front[i].value[o], e.value[o]) << i;
  }
  for (const auto& a : r.front)
    for (const auto& c : r.front) EXPECT_FALSE(dominates(a.f(), c.f()));
}

TEST(PopulationCommands, SearchRecordsThePopulationAndDominatedChecksIt) {
  const fs::path dir = tmp("cmd");
  fs::create_directories(dir);
  const fs::path file = dir / "pop.json";
  std::ofstream(file) << two_members_json();
  SearchOptions so;
  so.out_dir = (dir / "front").string();
  so.search.population = 30;
  so.search.generations = 10;
  so.local_search_budget = 0;
  so.progress = false;
  so.population.path = file.string();
  std::ostringstream log;
  ASSERT_EQ(search_command(so, log), 0) << log.str();
  std::ifstream in(dir / "front" / "front.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["meta"]["population_model"]["members"], 2);
  EXPECT_EQ(j["meta"]["population_model"]["statistic"]["risk"], "mean");

  DominatedOptions d;
  d.front_dir = so.out_dir;
  d.controllers = {"4,4,4,4,4,0,4,4,7,6,7,7,6,6,6,7"};
  // Without the population, or with another statistic, the front is refused.
  EXPECT_THROW(dominated_command(d, log), std::invalid_argument);
  d.population.path = file.string();
  d.population.statistics = {"risk=0.9"};
  EXPECT_THROW(dominated_command(d, log), std::invalid_argument);
  d.population.statistics.clear();
  std::ostringstream out;
  const int rc = dominated_command(d, out);
  EXPECT_TRUE(rc == 0 || rc == 4) << out.str();
  EXPECT_NE(out.str().find("controller 4,4,4,4,4,0,4,4,7,6,7,7,6,6,6,7"), std::string::npos) << out.str();

  EvaluateOptions ev;
  ev.controller = "0,7,4,6,4,0,6,0,5,2,1,4,5,5,4,3";
  ev.population.path = file.string();
  const auto e = nlohmann::json::parse(evaluate_command(ev));
  ASSERT_EQ(e["per_member"].size(), 2u);
  EXPECT_NEAR(e["risk"].get<double>(),
              (3 * e["per_member"][0]["risk"].get<double>() + e["per_member"][1]["risk"].get<double>()) / 4, 1e-6);
  so.exhaustive = true;
  EXPECT_THROW(search_command(so, log), std::invalid_argument);
  ev.population.path.clear();
  ev.population.statistics = {"risk=0.9"};
  EXPECT_THROW(evaluate_command(ev), std::invalid_argument);
  fs::remove_all(dir);
}
