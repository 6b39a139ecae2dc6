// Chain construction: state count, generator rows, the parameter order, reachability and
// the equivalence of controllers that differ only in unreachable options.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "safescad/synth/design_space.hpp"
#include "safescad/synth/rng.hpp"

using namespace safescad::synth;

namespace {
const DesignSpace& ds() {
  static const DesignSpace d(load_spec_file(default_spec_path()));
  return d;
}
double rate(const ReachableChain& ch, int from_global, int to_global) {
  for (int i = 0; i < ch.states(); ++i)
    if (ch.global[static_cast<size_t>(i)] == from_global)
      for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t)
        if (ch.global[static_cast<size_t>(ch.col[static_cast<size_t>(t)])] == to_global)
          return ch.rate[static_cast<size_t>(t)];
  return 0;
}
}  // namespace

TEST(DesignSpace, DefaultCounts) {
  EXPECT_EQ(ds().state_count(), 48);
  EXPECT_EQ(ds().option_count(), 16);
  EXPECT_EQ(ds().combinations(), 8);
}

TEST(DesignSpace, GeneratorRowsSumToZero) {
  Rng rng(7);
  for (int rep = 0; rep < 50; ++rep) {
    Options o(16);
    for (auto& x : o) x = static_cast<uint16_t>(rng.below(8));
    const auto q = ds().full_generator(o);
    for (int i = 0; i < 48; ++i) {
      double sum = 0, off = 0;
      for (int j = 0; j < 48; ++j) {
        sum += q[static_cast<size_t>(i * 48 + j)];
        if (j != i) {
          EXPECT_GE(q[static_cast<size_t>(i * 48 + j)], 0);
          off += q[static_cast<size_t>(i * 48 + j)];
        }
      }
      EXPECT_NEAR(sum, 0, 1e-15);
      EXPECT_GT(off, 0) << ds().state_name(i);  // no absorbing state
    }
    const auto ch = ds().build(o);
    for (int i = 0; i < ch.states(); ++i) {
      double out = 0;
      for (int t = ch.row_begin[static_cast<size_t>(i)]; t < ch.row_begin[static_cast<size_t>(i) + 1]; ++t)
        out += ch.rate[static_cast<size_t>(t)];
      EXPECT_DOUBLE_EQ(out, ch.exit[static_cast<size_t>(i)]);
    }
  }
}

TEST(DesignSpace, TransitionsFollowTheInstanceDocument) {
  const auto& d = ds();
  // Parameter order S0..S7 then I0..I7: option (l - 1) * 8 + k acts in (l, k, active).
  Options o(16, 0);
  o[3] = 5;      // S, k = 3 (a = 01, v = 1) -> 5 (a = 10, v = 1)
  o[8 + 0] = 7;  // I, k = 0 -> 7 (both alerts, reduced)
  o[8 + 7] = 6;  // I, k = 7 -> 6
  o[0] = 3;      // S, k = 0 -> 3
  const auto ch = d.build(o);
  const double mu = 2, theta = 0.2;
  const int A = 0, S = 1, I = 2;
  // Initial state first.
  EXPECT_EQ(ch.global[0], d.state_id(A, 0, false));
  // Driver change wakes the controller.
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(A, 0, false), d.state_id(S, 0, true)), 1.0 / 900);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(A, 0, false), d.state_id(I, 0, true)), 1.0 / 7200);
  // Controller options.
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(S, 0, true), d.state_id(S, 3, false)), mu);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(S, 3, true), d.state_id(S, 5, false)), mu);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(I, 0, true), d.state_id(I, 7, false)), mu);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(I, 7, true), d.state_id(I, 6, false)), mu);
  // Timer while not attentive; none in A.
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(S, 3, false), d.state_id(S, 3, true)), theta);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(I, 7, false), d.state_id(I, 7, true)), theta);
  // Driver rates depend on the alerts of the state: S with a = 01 (haptic) -> A at 1/15.
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(S, 3, false), d.state_id(A, 3, true)), 1.0 / 15);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(I, 7, false), d.state_id(A, 7, true)), 1.0 / 20);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(I, 6, false), d.state_id(S, 6, true)), 1.0 / 20);
  // Attentive reset.
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(A, 7, true), d.state_id(A, 0, false)), mu);
  EXPECT_DOUBLE_EQ(rate(ch, d.state_id(A, 5, true), d.state_id(A, 0, false)), mu);
  // No driver change while active, and the active state has one exit.
  for (int i = 0; i < ch.states(); ++i) {
    if (d.active(ch.global[static_cast<size_t>(i)])) {
      EXPECT_EQ(ch.row_begin[static_cast<size_t>(i) + 1] - ch.row_begin[static_cast<size_t>(i)], 1);
    }
  }
  // Rewards.
  for (int i = 0; i < ch.states(); ++i) {
    const int g = ch.global[static_cast<size_t>(i)];
    const int k = d.combination_of(g);
    EXPECT_DOUBLE_EQ(ch.reward[1][static_cast<size_t>(i)], (k % 2 == 0 ? 60.0 : 30.0) / 3600);
  }
}

TEST(DesignSpace, ReachablePartOfTheDoNothingController) {
  const auto ch = ds().build(Options(16, 0));
  // (A,00,0,idle), (S|I,00,0,active), (S|I,00,0,idle), (A,00,0,active).
  EXPECT_EQ(ch.states(), 6);
  EXPECT_EQ(ch.idle_count, 3);
  std::set<int> all;
  Rng rng(3);
  int max_states = 0;
  for (int rep = 0; rep < 2000; ++rep) {
    Options o(16);
    for (auto& x : o) x = static_cast<uint16_t>(rng.below(8));
    const auto c = ds().build(o);
    max_states = std::max(max_states, c.states());
    EXPECT_LE(c.states(), 48);
  }
  EXPECT_GT(max_states, 30);
}

TEST(DesignSpace, EquivalentControllersShareAKey) {
  const auto& d = ds();
  Options a(16, 0);
  // With all-zero options only S0 and I0 are reachable: other entries do not matter.
  Options b = a;
  b[5] = 7;
  b[12] = 3;
  EXPECT_EQ(d.equivalence_key(a), d.equivalence_key(b));
  Options c = a;
  c[8] = 4;  // I0 is reachable
  EXPECT_NE(d.equivalence_key(a), d.equivalence_key(c));
  const auto used = d.reachable_options(a);
  EXPECT_TRUE(used[0]);
  EXPECT_TRUE(used[8]);
  EXPECT_FALSE(used[1]);
}

TEST(DesignSpace, ParseOptions) {
  EXPECT_EQ(parse_options("0,1,2,3,4,5,6,7,7,6,5,4,3,2,1,0", ds())[9], 6);
  EXPECT_THROW(parse_options("0,1,2", ds()), std::invalid_argument);
  try {
    parse_options("0,1,2,3,4,5,6,7,8,6,5,4,3,2,1,0", ds());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("option 9 is \"8\""), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_options("0,1,x,3,4,5,6,7,7,6,5,4,3,2,1,0", ds()), std::invalid_argument);
}

TEST(DesignSpace, OtherDimensions) {
  const DesignSpace d(make_scaled_spec(4, 3, 3));
  EXPECT_EQ(d.state_count(), 4 * 8 * 3 * 2);
  EXPECT_EQ(d.option_count(), 3 * 24);
  Options o(static_cast<size_t>(d.option_count()), 0);
  const auto q = d.full_generator(o);
  const int N = d.state_count();
  for (int i = 0; i < N; ++i) {
    double s = 0;
    for (int j = 0; j < N; ++j) s += q[static_cast<size_t>(i * N + j)];
    EXPECT_NEAR(s, 0, 1e-15);
  }
}
