// Requirement (issue 2, design.md plan/): the controller wakes on a level change and on
// a timer while the driver is not attentive; attentive -> alerts off, nominal speed;
// otherwise next = table[level][current]; tables swap atomically, bad ones are refused.
#include <gtest/gtest.h>

#include "safescad/clock.hpp"
#include "safescad/plan/controller.hpp"

using namespace safescad;
using namespace safescad::plan;

namespace {
constexpr int64_t s = 1'000'000'000;

ControllerTable make_table(uint32_t version, std::vector<uint16_t> options, std::string id = "t") {
  ControllerTable t;
  t.id = std::move(id);
  t.version = version;
  t.dims = {3, 2, 2};
  t.options = std::move(options);
  seal(t);
  return t;
}
// S: from c go to (c + 1) % 8; I: always 7. Distinct entries make the lookup visible.
ControllerTable chain_table(uint32_t version = 1) {
  return make_table(version, {1, 2, 3, 4, 5, 6, 7, 0, 7, 7, 7, 7, 7, 7, 7, 7});
}
ControllerConfig cfg() { return ControllerConfig{Dimensions{3, 2, 2}, 5.0}; }
}  // namespace

TEST(Controller, FirstClassificationWakesAndAttentiveResets) {
  Controller c(cfg(), chain_table());
  auto d = c.on_level(Level::Attentive, 0, 11);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 0);
  EXPECT_EQ(d->cause_seq, 11u);
  EXPECT_FALSE(c.next_timer_ns());                        // no timer while attentive
  EXPECT_FALSE(c.on_level(Level::Attentive, 1 * s, 12));  // same level: no wake-up
}

TEST(Controller, LooksUpTableFromCurrentCombination) {
  Controller c(cfg(), chain_table());
  c.on_level(Level::Attentive, 0, 1);
  auto d = c.on_level(Level::Semi, 10 * s, 2);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 1);
  EXPECT_EQ(d->combination, 1);  // table[S][0]
  EXPECT_EQ(d->wake, WakeReason::LevelChange);
  ASSERT_TRUE(c.next_timer_ns());
  EXPECT_EQ(*c.next_timer_ns(), 15 * s);
  EXPECT_FALSE(c.on_timer(14 * s));
  d = c.on_timer(15 * s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->wake, WakeReason::Timer);
  EXPECT_EQ(d->combination, 2);  // table[S][1]
  EXPECT_EQ(*c.next_timer_ns(), 20 * s);
  d = c.on_level(Level::Inattentive, 17 * s, 3);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 7);
  EXPECT_EQ(*c.next_timer_ns(), 22 * s);  // the timer restarts at every wake-up
  d = c.on_level(Level::Attentive, 18 * s, 4);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 0);
  EXPECT_FALSE(c.next_timer_ns());
  EXPECT_FALSE(c.on_timer(100 * s));
}

TEST(Controller, TimerFollowsTheTableRepeatedly) {
  Controller c(cfg(), chain_table());
  c.on_level(Level::Semi, 0, 1);  // -> 1
  std::vector<int> seen;
  for (int k = 1; k <= 8; ++k) {
    auto d = c.on_timer(k * 5 * s);
    ASSERT_TRUE(d);
    seen.push_back(d->combination);
  }
  EXPECT_EQ(seen, (std::vector<int>{2, 3, 4, 5, 6, 7, 0, 1}));
}

TEST(Controller, UnknownCountsAsLeastAttentive) {
  ControllerConfig k = cfg();
  k.startup_grace_s = 0;  // no start-up grace: UNKNOWN acts at once
  Controller c(k, chain_table());
  auto d = c.on_level(Level::Unknown, 0, 1);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 2);
  EXPECT_EQ(d->combination, 7);
  EXPECT_EQ(level_index(Level::Unknown, Dimensions{4, 2, 2}), 3);
}

TEST(Controller, SwapsToNewerValidTableAtNextWakeUp) {
  Controller c(cfg(), chain_table(1));
  c.on_level(Level::Semi, 0, 1);  // -> 1 with the old table
  // new table: S always -> 6
  ASSERT_TRUE(c.offer_table(make_table(2, {6, 6, 6, 6, 6, 6, 6, 6, 7, 7, 7, 7, 7, 7, 7, 7}, "new")));
  EXPECT_EQ(c.table().id, "new");
  EXPECT_EQ(c.swaps(), 1u);
  EXPECT_EQ(c.combination(), 1);  // no decision until the next wake-up
  auto d = c.on_timer(5 * s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 6);
}

TEST(Controller, RefusesInvalidOrOlderTablesAndKeepsTheActiveOne) {
  Controller c(cfg(), chain_table(5));
  auto r = c.offer_table(chain_table(4));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("not newer"), std::string::npos);
  r = c.offer_table(chain_table(5));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("already active"), std::string::npos);
  ControllerTable bad = chain_table(6);
  bad.options[0] = 9;  // out of range (digest resealed so only the range is wrong)
  seal(bad);
  r = c.offer_table(bad);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("options[0] = 9"), std::string::npos);
  ControllerTable tampered = chain_table(7);
  tampered.options[1] = 0;  // digest no longer matches
  r = c.offer_table(tampered);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("sha256"), std::string::npos);
  ControllerTable wrong_dims;
  wrong_dims.id = "w";
  wrong_dims.version = 8;
  wrong_dims.dims = {3, 3, 2};
  wrong_dims.options.assign(32, 0);
  seal(wrong_dims);
  r = c.offer_table(wrong_dims);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("do not match"), std::string::npos);
  EXPECT_EQ(c.table().version, 5u);
  EXPECT_EQ(c.swaps(), 0u);
}

TEST(Controller, RejectsBadInitialTable) {
  ControllerTable t = chain_table();
  t.options.resize(3);
  EXPECT_THROW(Controller(cfg(), t), StartupError);
  EXPECT_THROW(Controller(ControllerConfig{Dimensions{3, 2, 2}, 0.0}, chain_table()), StartupError);
}

// Requirement (issue 5): no fresh attentiveness for longer than stale_after -> one level
// worse per period, down to inattentive; never freeze on the last good value.
TEST(Controller, EscalatesWhenClassificationsStop) {
  ControllerConfig c = cfg();
  c.stale_after_s = 2.0;
  Controller ctl(c, chain_table());
  ctl.on_level(Level::Attentive, 0, 1);
  ctl.on_level(Level::Attentive, 1 * s, 2);
  EXPECT_EQ(ctl.next_stale_check_ns(), 3 * s);
  EXPECT_FALSE(ctl.on_stale(2 * s));
  auto d = ctl.on_stale(3 * s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->wake, WakeReason::Stale);
  EXPECT_EQ(d->level, 1);
  EXPECT_EQ(d->combination, 1);  // table[S][0]
  EXPECT_TRUE(ctl.stale());
  EXPECT_FALSE(ctl.on_stale(4 * s));
  d = ctl.on_stale(5 * s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 2);
  EXPECT_EQ(d->combination, 7);
  EXPECT_FALSE(ctl.on_stale(7 * s));  // already least attentive
  EXPECT_EQ(ctl.escalations(), 2u);
  // Fresh data ends it: an attentive classification resets.
  d = ctl.on_level(Level::Attentive, 8 * s, 3);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 0);
  EXPECT_FALSE(ctl.stale());
  EXPECT_EQ(ctl.next_stale_check_ns(), 10 * s);
}

// Requirement (issue 15): an analyser that never speaks gets the fail-safe within the
// start-up grace plus the staleness limit.
TEST(Controller, SilentFromTheStartEndsInattentive) {
  ControllerConfig c = cfg();
  c.stale_after_s = 1.0;
  c.startup_grace_s = 3.0;
  Controller ctl(c, chain_table(), -5 * s);  // started before the journey: counts from 0
  EXPECT_EQ(ctl.next_stale_check_ns(), 4 * s);
  EXPECT_FALSE(ctl.on_stale(0));
  EXPECT_FALSE(ctl.on_stale(4 * s - 1));
  auto d = ctl.on_stale(4 * s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 2);
  EXPECT_EQ(d->wake, WakeReason::Stale);
}

// Requirement (issue 15): no alert at a normal start. UNKNOWN while the analyser fills its
// window is held, and the first known level is the first decision.
TEST(Controller, StartupGraceHoldsUnknownUntilTheFirstKnownLevel) {
  ControllerConfig c = cfg();
  c.startup_grace_s = 3.0;
  Controller ctl(c, chain_table(), 10 * s);  // a planner started at journey 10 s
  EXPECT_FALSE(ctl.on_level(Level::Unknown, 10 * s, 1));
  EXPECT_FALSE(ctl.on_level(Level::Unknown, 11 * s, 2));
  EXPECT_TRUE(ctl.in_startup_grace());
  EXPECT_EQ(ctl.next_timer_ns(), 13 * s);
  EXPECT_FALSE(ctl.on_timer(12 * s));
  auto d = ctl.on_level(Level::Attentive, 12 * s, 3);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 0);
  EXPECT_EQ(d->cause_seq, 3u);
  EXPECT_FALSE(ctl.in_startup_grace());
  EXPECT_FALSE(ctl.next_timer_ns());             // attentive: no timer, the grace's end is gone
  EXPECT_FALSE(ctl.on_timer(13 * s));            // nothing due at the grace's end any more
  EXPECT_EQ(ctl.next_stale_check_ns(), 14 * s);  // staleness from the known level
  // After the first decision UNKNOWN is the least attentive level again, grace or not.
  d = ctl.on_level(Level::Unknown, 12 * s + 1, 4);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 2);
  EXPECT_EQ(d->combination, 7);
}

// Requirement (issue 15): after the grace, UNKNOWN counts as I as before: held UNKNOWN is
// decided at the grace's end (a timer wake-up), and a late UNKNOWN acts at once.
TEST(Controller, StartupGraceEndsWithTheFailSafeReading) {
  ControllerConfig c = cfg();
  c.startup_grace_s = 2.0;
  Controller ctl(c, chain_table());
  EXPECT_FALSE(ctl.on_level(Level::Unknown, 1 * s, 5));
  EXPECT_EQ(ctl.next_timer_ns(), 2 * s);
  EXPECT_FALSE(ctl.on_stale(2 * s));  // alive: not stale
  auto d = ctl.on_timer(2 * s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 2);
  EXPECT_EQ(d->combination, 7);
  EXPECT_EQ(d->cause_seq, 5u);
  EXPECT_EQ(d->wake, WakeReason::LevelChange);
  EXPECT_EQ(ctl.next_timer_ns(), 7 * s);  // then the table's timer as for any I decision

  Controller late(c, chain_table());
  d = late.on_level(Level::Unknown, 2 * s, 9);  // the first word comes after the grace
  ASSERT_TRUE(d);
  EXPECT_EQ(d->level, 2);
}

TEST(Controller, RejectsANegativeStartupGrace) {
  ControllerConfig c = cfg();
  c.startup_grace_s = -1;
  EXPECT_THROW(Controller(c, chain_table()), StartupError);
}

TEST(Controller, ResumesFromTheEffectorsCombination) {
  Controller ctl(cfg(), chain_table());
  ctl.resume_combination(5);
  auto d = ctl.on_level(Level::Semi, 0, 1);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->combination, 6);  // table[S][5]
  ctl.resume_combination(99);    // out of range: ignored
  EXPECT_EQ(ctl.combination(), 6);
}
