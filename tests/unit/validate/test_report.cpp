// The report compares measured intervals with the prediction; the DDS runner reads a
// journey back from the stages' stats files and refuses an incomplete one.
#include <gtest/gtest.h>

#include "safescad/validate/dds_runner.hpp"
#include "safescad/validate/report.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
JourneyResult journey(double n, double p, double r) {
  JourneyResult j;
  j.nuisance = n;
  j.progress_km = p;
  j.risk = r;
  j.confusion = Confusion(2);
  j.confusion.add(0, 0, 0, 9);
  j.confusion.add(0, 0, 1, 1);
  return j;
}
}  // namespace

TEST(Report, InsideOutsideTableJsonSvg) {
  Prediction p;
  p.value = {10, 100, 50};
  p.journey_s = 600;
  p.spec_id = "x";
  p.planning_rate = 2;
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "oracle";
  info.controller = "t v1";
  // nuisance around 10 (inside), progress around 90 (outside), risk around 50 (inside).
  std::vector<JourneyResult> js = {journey(9, 90, 49), journey(11, 90.5, 51), journey(10, 89.5, 50)};
  const Report r = make_report(info, p, js, 0.99);
  EXPECT_TRUE(r.objectives[0].inside);
  EXPECT_FALSE(r.objectives[1].inside);
  EXPECT_TRUE(r.objectives[2].inside);
  EXPECT_FALSE(r.all_inside());
  EXPECT_NEAR(r.objectives[1].relative_difference, -0.1, 1e-12);
  EXPECT_EQ(r.confusion.total(), 30u);
  const std::string table = format_table(r);
  EXPECT_NE(table.find("NO"), std::string::npos) << table;
  EXPECT_NE(table.find("confusion matrix"), std::string::npos);
  const nlohmann::json j = to_json(r);
  EXPECT_EQ(j["format"], "safescad-validation");
  EXPECT_EQ(j["objectives"]["progress"]["inside"], false);
  EXPECT_EQ(j["per_journey"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["objectives"]["risk"]["measured"]["mean"].get<double>(), 50.0);
  const std::string svg = to_svg(r);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("OUTSIDE"), std::string::npos);
  EXPECT_THROW(make_report(info, p, {}, 0.99), std::invalid_argument);
}

TEST(DdsRunner, JourneyFromStatsFiles) {
  const nlohmann::json mon = {{"end", "journey end"},
                              {"sim", {{"samples", 6000}}},
                              {"journey",
                               {{"sim_seconds", 600.0},
                                {"nuisance", 3.5},
                                {"progress_km", 9.9},
                                {"risk", 12.0},
                                {"level_changes", 4},
                                {"time_in_level_s", {{"A", 500.0}, {"S", 90.0}, {"I", 10.0}}}}}};
  const nlohmann::json plan = {{"plans", {{"level_change", 4}, {"timer", 20}, {"stale", 0}}}, {"table_swaps", 0}};
  const nlohmann::json exec = {{"mrms", 1}, {"alerts_raised", 3}, {"transition_demands", 1}};
  const JourneyResult r = journey_from_stats(7, mon, plan, exec, 2);
  EXPECT_EQ(r.seed, 7u);
  EXPECT_DOUBLE_EQ(r.risk, 12.0);
  EXPECT_DOUBLE_EQ(r.time_in_level_s[1], 90.0);
  EXPECT_EQ(r.timer_wakes, 20u);
  EXPECT_EQ(r.plans, 24u);
  EXPECT_EQ(r.mrms, 1u);
  EXPECT_EQ(r.samples, 6000u);
  EXPECT_EQ(r.host_stalls, 0u);
  // The analyser's input stale mid-journey is a host stall; the episode after the end (the
  // monitor stopped) is not. A planner's stale fail-safe is one too.
  const nlohmann::json an = {{"stale_episodes", 3}, {"stale_episode_starts_s", {0.0, 312.5, 602.0}}};
  EXPECT_EQ(journey_from_stats(7, mon, plan, exec, 2, an).host_stalls, 2u);
  nlohmann::json stale_plan = plan;
  stale_plan["plans"]["stale"] = 1;
  EXPECT_EQ(journey_from_stats(7, mon, stale_plan, exec, 2, an).host_stalls, 3u);
  EXPECT_EQ(journey_from_stats(7, mon, plan, exec, 2, {{"stale_episode_starts_s", {602.0}}}).host_stalls, 0u);
  nlohmann::json cut = mon;
  cut["end"] = "stopped";
  EXPECT_THROW(journey_from_stats(7, cut, plan, exec, 2), std::runtime_error);
  EXPECT_THROW(journey_from_stats(7, nlohmann::json::object(), plan, exec, 2), std::runtime_error);
}

TEST(DdsRunner, BadOptionsNameTheField) {
  DdsOptions o;
  o.bin_dir = "/nonexistent";
  try {
    o.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/safescad-monitor"), std::string::npos) << e.what();
  }
  o.time_scale = 0;
  EXPECT_THROW(o.validate(), std::invalid_argument);
}

TEST(Report, PairedComparisonByHand) {
  // Three journeys with their own predictions: the differences measured - predicted are
  // nuisance {1, -1, 0} (mean 0: inside), progress {-10, -11, -9} (mean -10, sd 1: outside),
  // and the prediction column becomes the mean of the per-journey predictions.
  ReportInfo info;
  info.mode = "in-process";
  info.analyser = "dnn";
  info.controller = "t v1";
  Prediction base;
  base.value = {0, 0, 0};
  base.journey_s = 600;
  std::vector<JourneyResult> js = {journey(11, 90, 49), journey(19, 99, 51), journey(30, 91, 50)};
  Report r = make_report(info, base, js, 0.99);
  std::vector<Prediction> per(3, base);
  per[0].value = {10, 100, 50};
  per[1].value = {20, 110, 50};
  per[2].value = {30, 100, 50};
  per[1].bound = {1e-9, 1e-9, 2e-9};
  set_paired(r, per, "test models", nlohmann::json::array({1, 2, 3}));
  ASSERT_TRUE(r.paired);
  EXPECT_DOUBLE_EQ(r.paired->difference[0].mean, 0.0);
  EXPECT_DOUBLE_EQ(r.paired->difference[1].mean, -10.0);
  EXPECT_DOUBLE_EQ(r.paired->difference[1].stddev, 1.0);
  EXPECT_DOUBLE_EQ(r.paired->max_bound[2], 2e-9);
  EXPECT_DOUBLE_EQ(r.objectives[0].predicted, 20.0);
  EXPECT_NEAR(r.objectives[1].predicted, 310.0 / 3, 1e-12);
  EXPECT_TRUE(r.objectives[0].inside);
  EXPECT_FALSE(r.objectives[1].inside);
  EXPECT_TRUE(r.objectives[2].inside);
  EXPECT_FALSE(r.all_inside());
  const std::string table = format_table(r);
  EXPECT_NE(table.find("paired comparison (test models)"), std::string::npos) << table;
  EXPECT_NE(table.find("0 OUTSIDE"), std::string::npos) << table;
  const nlohmann::json j = to_json(r);
  EXPECT_DOUBLE_EQ(j["paired"]["difference_measured_minus_predicted"]["progress"]["mean"].get<double>(), -10.0);
  EXPECT_EQ(j["paired"]["predicted_per_journey"].size(), 3u);
  EXPECT_EQ(j["paired"]["models_per_journey"].size(), 3u);
  EXPECT_THROW(set_paired(r, std::vector<Prediction>(2, base), "x"), std::invalid_argument);
}
