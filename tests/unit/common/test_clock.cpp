// Requirement: a clock abstraction (real and scaled) shared by all stages.
#include <gtest/gtest.h>

#include <thread>

#include "safescad/clock.hpp"

using namespace safescad;

TEST(Clock, ScaledClockRunsFasterThanWallTime) {
  const int64_t epoch = wall_now_ns();
  ScaledClock c(epoch, 50.0);
  const int64_t t0 = c.now_ns();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const int64_t t1 = c.now_ns();
  // at least 20 ms real -> at least 1 s journey time
  EXPECT_GE(t1 - t0, 1'000'000'000);
  EXPECT_EQ(c.to_real_ns(5'000'000'000), 100'000'000);
}

TEST(Clock, SameEpochAndScaleAgreeAcrossInstances) {
  const int64_t epoch = wall_now_ns() - 1'000'000'000;
  ScaledClock a(epoch, 10.0), b(epoch, 10.0);
  EXPECT_NEAR(static_cast<double>(a.now_ns()), static_cast<double>(b.now_ns()), 5e7);
  EXPECT_GE(a.now_ns(), 10'000'000'000);
}

TEST(Clock, ManualClockOnlyMovesWhenTold) {
  ManualClock m(5);
  EXPECT_EQ(m.now_ns(), 5);
  m.advance_ns(10);
  EXPECT_EQ(m.now_ns(), 15);
}
