#include <gtest/gtest.h>

#include <fstream>

#include "safescad/plan/config.hpp"

using namespace safescad;

namespace {
std::string write(const std::string& name, const std::string& text) {
  const std::string p = ::testing::TempDir() + name;
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(PlanConfig, DefaultsAndShippedFile) {
  const auto c = plan::load_plan_config("");
  EXPECT_DOUBLE_EQ(c.controller.timer_period_s, 5.0);
  EXPECT_EQ(c.controller.dims, (Dimensions{3, 2, 2}));
  const auto shipped = plan::load_plan_config(SAFESCAD_SOURCE_DIR "/deploy/config/plan.toml");
  EXPECT_DOUBLE_EQ(shipped.controller.timer_period_s, 5.0);
  EXPECT_DOUBLE_EQ(c.controller.startup_grace_s, 3.0);
  EXPECT_DOUBLE_EQ(shipped.controller.startup_grace_s, c.controller.startup_grace_s);
  const auto off = plan::load_plan_config(write("p0.toml", "[controller]\nstartup_grace_s = 0.0\n"));
  EXPECT_DOUBLE_EQ(off.controller.startup_grace_s, 0.0);
}

TEST(PlanConfig, RejectsBadValues) {
  EXPECT_THROW(plan::load_plan_config(write("p1.toml", "[controller]\ntimer_period_s = 0.0\n")), StartupError);
  EXPECT_THROW(plan::load_plan_config(write("p2.toml", "[controller]\nperiod = 5.0\n")), StartupError);
  EXPECT_THROW(plan::load_plan_config(write("p3.toml", "[dimensions]\nlevels = 1\n")), StartupError);
  EXPECT_THROW(plan::load_plan_config(write("p4.toml", "[controller]\nstartup_grace_s = -1.0\n")), StartupError);
}
