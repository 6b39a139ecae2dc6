// Spec parsing and validation: the default file, round trip, and bad specs with clear errors.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "safescad/synth/spec.hpp"

using namespace safescad::synth;

namespace {
std::string default_text() {
  std::ifstream in(default_spec_path());
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
// Replaces the first occurrence of `from` (which must exist) in the default text.
std::string edited(const std::string& from, const std::string& to) {
  std::string t = default_text();
  const auto p = t.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  return t.replace(p, from.size(), to);
}
std::string error_of(const std::string& text) {
  try {
    parse_spec(text, "test.toml");
  } catch (const SpecError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Spec, DefaultInstanceMatchesReference) {
  const Spec s = load_spec_file(default_spec_path());
  EXPECT_EQ(s.id, "default-instance");
  EXPECT_EQ(s.dims, (safescad::Dimensions{3, 2, 2}));
  EXPECT_DOUBLE_EQ(s.journey_length.value, 14400);
  EXPECT_DOUBLE_EQ(s.planning_rate.value, 2);
  EXPECT_DOUBLE_EQ(s.timer_rate.value, 0.2);
  // Combination index = (a1 a2) * q + v: acoustic alone is a = 10 -> index 4 at v = 0.
  EXPECT_DOUBLE_EQ(s.driver_rate(1, 0, 4), 1.0 / 20);    // S->A with acoustic
  EXPECT_DOUBLE_EQ(s.driver_rate(1, 0, 2), 1.0 / 15);    // S->A with haptic (a = 01)
  EXPECT_DOUBLE_EQ(s.driver_rate(2, 1, 7), 1.0 / 20);    // I->S with both, reduced speed
  EXPECT_DOUBLE_EQ(s.driver_rate(0, 2, 0), 1.0 / 7200);  // A->I without alerts
  EXPECT_DOUBLE_EQ(s.reward(Objective::nuisance, 0, 4), 1);
  EXPECT_DOUBLE_EQ(s.reward(Objective::nuisance, 0, 2), 2);
  EXPECT_DOUBLE_EQ(s.reward(Objective::nuisance, 0, 6), 4);
  EXPECT_DOUBLE_EQ(s.reward(Objective::progress, 1, 1), 30.0 / 3600);
  EXPECT_DOUBLE_EQ(s.reward(Objective::risk, 2, 0), 8.0);
  EXPECT_DOUBLE_EQ(s.reward(Objective::risk, 1, 3), 0.3);
  EXPECT_DOUBLE_EQ(s.reward(Objective::risk, 0, 0), 0.0);
  EXPECT_DOUBLE_EQ(s.risk_mrm.value, 500);
  EXPECT_EQ(s.driver[0].text, "0");
}

TEST(Spec, RoundTripsThroughToml) {
  const Spec a = load_spec_file(default_spec_path());
  const Spec b = parse_spec(spec_to_toml(a), "roundtrip.toml");
  EXPECT_EQ(a.dims, b.dims);
  for (size_t i = 0; i < a.driver.size(); ++i) EXPECT_EQ(a.driver[i].value, b.driver[i].value) << i;
  for (size_t i = 0; i < a.risk.size(); ++i) EXPECT_EQ(a.risk[i].value, b.risk[i].value);
  const Spec c = make_scaled_spec(4, 3, 3);
  const Spec d = parse_spec(spec_to_toml(c), "scaled.toml");
  EXPECT_EQ(d.dims, c.dims);
  for (size_t i = 0; i < c.driver.size(); ++i) EXPECT_EQ(c.driver[i].value, d.driver[i].value) << i;
}

TEST(Spec, PerSpeedRates) {
  const Spec s = parse_spec(edited("\"S->A\" = \"1/180\"", "\"S->A\" = [\"1/180\", 0.01]"), "t.toml");
  EXPECT_DOUBLE_EQ(s.driver_rate(1, 0, 0), 1.0 / 180);
  EXPECT_DOUBLE_EQ(s.driver_rate(1, 0, 1), 0.01);
}

TEST(Spec, NegativeRateNamesKeyAndValue) {
  const std::string e = error_of(edited("\"S->I\" = \"1/600\"", "\"S->I\" = -0.5"));
  EXPECT_NE(e.find("test.toml"), std::string::npos) << e;
  EXPECT_NE(e.find("driver.\"00\".\"S->I\""), std::string::npos) << e;
  EXPECT_NE(e.find("-0.5"), std::string::npos) << e;
  EXPECT_NE(e.find("negative"), std::string::npos) << e;
  EXPECT_NE(error_of(edited("planning_rate = 2 ", "planning_rate = 0 ")).find("planning_rate"), std::string::npos);
  EXPECT_NE(error_of(edited("timer_rate = 0.2", "timer_rate = \"-1/5\"")).find("timer_rate"), std::string::npos);
}

TEST(Spec, WrongTableSizes) {
  std::string e = error_of(edited("progress = [\"60/3600\", \"30/3600\"]", "progress = [\"60/3600\"]"));
  EXPECT_NE(e.find("rewards.progress"), std::string::npos) << e;
  EXPECT_NE(e.find("q = 2"), std::string::npos) << e;
  e = error_of(edited("S = [1.0, 0.3]", "S = [1.0, 0.3, 0.1]"));
  EXPECT_NE(e.find("rewards.risk.S"), std::string::npos) << e;
  e = error_of(edited("\"I->S\" = \"1/20\"", "\"I->S\" = [1, 2, 3]"));
  EXPECT_NE(e.find("driver.\"11\".\"I->S\""), std::string::npos) << e;
  // A missing alert set table.
  e = error_of(edited("[driver.\"11\"]", "[driver.\"111\"]"));
  EXPECT_NE(e.find("111"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  e = error_of(edited("\"A->S\" = \"1/900\"\n", ""));
  EXPECT_NE(e.find("driver.\"00\".\"A->S\"': missing"), std::string::npos) << e;
}

TEST(Spec, UnknownKeysAndTypes) {
  std::string e = error_of(edited("timer_rate = 0.2", "timer_rate = 0.2\ntimer_rte = 1"));
  EXPECT_NE(e.find("timer_rte"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  e = error_of(edited("\"A->S\" = \"1/900\"", "\"A->X\" = \"1/900\""));
  EXPECT_NE(e.find("A->X"), std::string::npos) << e;
  e = error_of(edited("\"A->S\" = \"1/900\"", "\"A->S\" = \"fast\""));
  EXPECT_NE(e.find("\"fast\""), std::string::npos) << e;
  e = error_of(edited("\"A->S\" = \"1/900\"", "\"A->S\" = \"1/0\""));
  EXPECT_NE(e.find("divides by zero"), std::string::npos) << e;
  e = error_of(edited("format_version = 1", "format_version = 2"));
  EXPECT_NE(e.find("format_version"), std::string::npos) << e;
  e = error_of(edited("levels = [\"A\", \"S\", \"I\"]", "levels = [\"A\", \"S\", \"S\"]"));
  EXPECT_NE(e.find("appears twice"), std::string::npos) << e;
  e = error_of("this is = = not toml");
  EXPECT_NE(e.find("test.toml:1"), std::string::npos) << e;
  EXPECT_THROW(load_spec_file("/nonexistent/spec.toml"), SpecError);
}

TEST(Spec, AbsorbingLevelRejected) {
  std::string t = default_text();
  for (const char* from :
       {"\"I->A\" = \"1/600\"", "\"I->S\" = \"1/300\"", "\"I->A\" = \"1/60\"", "\"I->S\" = \"1/30\"",
        "\"I->A\" = \"1/40\"", "\"I->S\" = \"1/25\"", "\"I->A\" = \"1/20\"", "\"I->S\" = \"1/20\""}) {
    const auto p = t.find(from);
    ASSERT_NE(p, std::string::npos) << from;
    t.replace(p, std::string(from).size(), std::string(from).substr(0, 7) + " = 0");
  }
  const std::string e = error_of(t);
  EXPECT_NE(e.find("absorbing"), std::string::npos) << e;
}

TEST(Spec, AnyDimensions) {
  for (auto [n, m, q] : {std::tuple{2, 0, 1}, {3, 3, 2}, {4, 3, 3}, {5, 1, 4}}) {
    const Spec s = make_scaled_spec(n, m, q);
    EXPECT_EQ(s.dims.option_count(), (n - 1) * (1 << m) * q);
    EXPECT_NO_THROW(parse_spec(spec_to_toml(s), "x.toml"));
  }
}
