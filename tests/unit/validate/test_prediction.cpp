// The prediction is the synthesiser's own evaluation at the requested journey length, and
// the instance check catches a simulator that drives another driver than the spec.
#include <gtest/gtest.h>

#include "safescad/synth/design_space.hpp"
#include "safescad/validate/prediction.hpp"

using namespace safescad;
using namespace safescad::validation;

TEST(Prediction, UsesTheRequestedJourneyLength) {
  const synth::Spec spec = synth::load_spec_file(synth::default_spec_path());
  const ControllerTable t = default_table();
  const Prediction full = predict(spec, t, 14400);
  // The shipped table records the synthesiser's values for T = 4 h.
  ASSERT_TRUE(t.objectives);
  EXPECT_NEAR(full.value[0], t.objectives->nuisance, 1e-6 * t.objectives->nuisance);
  EXPECT_NEAR(full.value[1], t.objectives->progress, 1e-6 * t.objectives->progress);
  EXPECT_NEAR(full.value[2], t.objectives->risk, 1e-6 * t.objectives->risk);
  const Prediction quarter = predict(spec, t, 3600);
  EXPECT_EQ(quarter.journey_s, 3600);
  // Progress is nearly linear in T (the chain is at nominal speed most of the time).
  EXPECT_NEAR(quarter.value[1], full.value[1] / 4, 0.02 * full.value[1] / 4);
  EXPECT_LT(quarter.value[1], full.value[1] / 4 + 1e-9 + 0.02 * full.value[1] / 4);
  EXPECT_THROW(with_journey_length(spec, -1), synth::SpecError);
}

TEST(Prediction, InstanceCheck) {
  const synth::Spec spec = synth::load_spec_file(synth::default_spec_path());
  LoopSetup s = load_loop_setup("", "oracle", default_table(), 600, 1);
  EXPECT_TRUE(instance_mismatches(spec, s).empty());
  s.sim.rates.set(0b10, 1, 2, 0, 1.0 / 30);
  s.execute.speeds_kmh[1] = 25;
  const auto m = instance_mismatches(spec, s);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_NE(m[0].find("driver rate I->A at alerts 2, speed 1"), std::string::npos) << m[0];
  EXPECT_NE(m[1].find("progress at speed 1"), std::string::npos) << m[1];
}
