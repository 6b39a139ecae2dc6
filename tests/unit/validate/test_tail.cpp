// The per-driver tail metrics (validate/tail.hpp): the share of classifications two levels
// off per journey (unknown read as I), quantiles, the nuisance tail ratio and the goals.
#include <gtest/gtest.h>

#include <cmath>

#include "safescad/validate/tail.hpp"

using namespace safescad::validation;

namespace {
JourneyResult journey(double nuisance, uint64_t right, uint64_t a_as_i, uint64_t a_as_unknown, uint64_t i_as_a,
                      uint64_t one_off) {
  JourneyResult j;
  j.nuisance = nuisance;
  j.confusion = Confusion(2);
  j.confusion.add(0, 0, 0, right);
  j.confusion.add(1, 0, 2, a_as_i);
  j.confusion.add(0, 0, 3, a_as_unknown);
  j.confusion.add(1, 2, 0, i_as_a);
  j.confusion.add(0, 1, 2, one_off);  // S read I: one level
  return j;
}
}  // namespace

TEST(Tail, TwoLevelsOffCountsAAsIOrUnknownAndIAsA) {
  EXPECT_DOUBLE_EQ(two_levels_off_share(journey(0, 90, 4, 3, 2, 1).confusion), 9.0 / 100.0);
  EXPECT_DOUBLE_EQ(two_levels_off_share(journey(0, 99, 0, 0, 0, 1).confusion), 0.0);
  EXPECT_DOUBLE_EQ(two_levels_off_share(Confusion(2)), 0.0);
}

TEST(Tail, QuantileInterpolatesBetweenOrderStatistics) {
  EXPECT_DOUBLE_EQ(quantile({3, 1, 2, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile({3, 1, 2, 4}, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(quantile({3, 1, 2, 4}, 1.0), 4.0);
  EXPECT_DOUBLE_EQ(quantile({5}, 0.95), 5.0);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
}

TEST(Tail, GoalsMetAndMissed) {
  // 20 journeys: nuisance 100 each, one at 250 (p95 between the two largest); all right.
  std::vector<JourneyResult> js;
  for (int i = 0; i < 19; ++i) js.push_back(journey(100, 100, 0, 0, 0, 0));
  js.push_back(journey(250, 100, 0, 0, 0, 0));
  TailMetrics m = tail_metrics(js);
  EXPECT_EQ(m.journeys, 20u);
  EXPECT_DOUBLE_EQ(m.nuisance_median, 100);
  EXPECT_NEAR(m.nuisance_p95, 100 + 0.05 * 150, 1e-9);
  EXPECT_DOUBLE_EQ(m.nuisance_max, 250);
  EXPECT_NEAR(m.tail_ratio, 1.075, 1e-12);
  EXPECT_TRUE(m.all_ok());
  EXPECT_NE(m.line().find("met"), std::string::npos);
  // Two journeys far out: the p95 is one of them; one journey 11 % two levels off.
  js[18].nuisance = 1000, js[19].nuisance = 1000;
  js[3] = journey(100, 89, 11, 0, 0, 0);
  m = tail_metrics(js);
  EXPECT_GT(m.tail_ratio, 3.0);
  EXPECT_FALSE(m.tail_ok());
  EXPECT_EQ(m.journeys_over_two_off, 1u);
  EXPECT_FALSE(m.two_off_ok());
  EXPECT_DOUBLE_EQ(m.two_off_max, 0.11);
  EXPECT_NEAR(m.accuracy, 1989.0 / 2000.0, 1e-12);
  EXPECT_TRUE(m.accuracy_ok());
  // Accuracy below 95 %: every journey 6 % one level off.
  std::vector<JourneyResult> low;
  for (int i = 0; i < 4; ++i) low.push_back(journey(100, 94, 0, 0, 0, 6));
  EXPECT_FALSE(tail_metrics(low).accuracy_ok());
  EXPECT_TRUE(tail_metrics(low).two_off_ok());
  const auto j = m.to_json();
  EXPECT_EQ(j["journeys_over_two_off"], 1);
  EXPECT_EQ(j["met"]["tail"], false);
  EXPECT_EQ(j["two_levels_off_share_per_journey"].size(), 20u);
  EXPECT_THROW(tail_metrics({}), std::invalid_argument);
}
