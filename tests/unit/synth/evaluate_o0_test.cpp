// The evaluator's vector kernels compiled at -O0, linked in place of the library's copy of
// synth/src/evaluate.cpp and synth/src/dobrushin_kernels.cpp (tests/unit/synth/CMakeLists.txt). At -O0 GCC calls small
// helpers out of line; the x86-64-v3 clone of the Dobrushin kernels once called the default-ISA load4 with a 32-byte
// vector in a ymm register where it expected memory, and crashed reading address 0x10 (Debug and sanitizer builds;
// docs/sanitizers.md). The optimised build inlines the helpers, so only a build like this one can see the bug on a CI
// machine.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "safescad/synth/evaluate.hpp"
#include "safescad/synth/rng.hpp"

using namespace safescad::synth;

TEST(EvaluateO0, DobrushinTierAgreesWithUniformisationOnTheScaledInstance) {
  // The controller the crash was found with, then random (3,1,2) controllers whose
  // remainder only the Dobrushin tier bounds: every value agrees with uniformisation.
  const DesignSpace ds(make_scaled_spec(3, 1, 2));
  Evaluator ev(ds);
  std::vector<Options> cs{Options{0, 1, 0, 0, 2, 1, 1, 0}};
  Rng rng(312);
  for (int i = 0; i < 4000 && cs.size() < 4; ++i) {
    Options o(8);
    for (auto& x : o) x = static_cast<uint16_t>(rng.below(4));
    if (std::string(ev.evaluate(o).remainder) == "dobrushin") cs.push_back(o);
  }
  ASSERT_GE(cs.size(), 2u);
  EvalSettings unif;
  unif.method = Method::uniformisation;
  unif.epsilon = 1e-16;
  for (const auto& o : cs) {
    const Evaluation e = ev.evaluate(o);
    EXPECT_STREQ(e.remainder, "dobrushin") << format_options(o);
    EXPECT_GE(e.dobrushin_squarings, 1) << format_options(o);
    EXPECT_LE(e.max_relative_bound(), 1e-10) << format_options(o);
    const Evaluation u = ev.evaluate(o, unif);
    // The bounds cover truncation, not rounding (~1e-13 relative here): the same 1e-11 as
    // Evaluate.DobrushinTierCertifiesWhatTheGapCertificateCannot.
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::abs(e.value[k] - u.value[k]), 1e-11 * std::abs(u.value[k]))
          << format_options(o) << " objective " << k << ": " << e.value[k] << " vs " << u.value[k];
    }
  }
}
