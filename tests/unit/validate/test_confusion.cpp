#include <gtest/gtest.h>

#include <cmath>

#include "safescad/validate/confusion.hpp"

using namespace safescad::validation;

TEST(Confusion, CountsProbabilitiesAndRoundTrip) {
  Confusion c(2);
  c.add(0, 0, 0, 90);
  c.add(0, 0, 1, 10);
  c.add(1, 2, 3, 4);
  c.add(1, 2, 2, 4);
  c.add(2, 0, 0);  // no speed 2: ignored
  c.add(0, 3, 0);  // no true level 3: ignored
  EXPECT_EQ(c.ignored(), 2u);
  EXPECT_EQ(c.total(), 108u);
  EXPECT_DOUBLE_EQ(c.probability(0, 0, 1), 0.1);
  EXPECT_DOUBLE_EQ(c.probability(1, 2, 3), 0.5);
  EXPECT_TRUE(std::isnan(c.probability(0, 1, 0)));
  EXPECT_NEAR(c.accuracy(), 94.0 / 108.0, 1e-15);
  const nlohmann::json j = c.to_json({{"analyser", "rules"}});
  EXPECT_EQ(j["format"], "safescad-confusion");
  EXPECT_EQ(j["analyser"], "rules");
  EXPECT_EQ(j["matrices"][0]["counts"][0][1], 10);
  EXPECT_TRUE(j["matrices"][0]["probabilities"][1][0].is_null());
  auto back = Confusion::from_json(j, "t.json");
  ASSERT_TRUE(back) << back.error().message;
  for (int v = 0; v < 2; ++v)
    for (int t = 0; t < 3; ++t)
      for (int r = 0; r < 4; ++r) EXPECT_EQ(back->count(v, t, r), c.count(v, t, r));
  Confusion m = c;
  m.merge(*back);
  EXPECT_EQ(m.total(), 216u);
  EXPECT_THROW(m.merge(Confusion(3)), std::invalid_argument);
}

TEST(Confusion, BadFilesNameTheMember) {
  nlohmann::json j = Confusion(2).to_json();
  j["matrices"][1]["counts"][2][3] = -1;
  auto r = Confusion::from_json(j, "c.json");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("c.json: matrices[1].counts[2][3] = -1"), std::string::npos) << r.error().message;
  j = Confusion(2).to_json();
  j["format"] = "other";
  EXPECT_FALSE(Confusion::from_json(j, "c.json"));
  j = Confusion(2).to_json();
  j["matrices"].erase(1);
  r = Confusion::from_json(j, "c.json");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("'matrices'"), std::string::npos);
}
