// The per-sample path without DDS: one Attentiveness per sample, stamping, staleness ->
// UNKNOWN, rejected fields, other vehicles, and the rules on synthetic drivers.
#include <gtest/gtest.h>

#include <limits>

#include "safescad/analyse/oracle.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/learn/synthetic.hpp"
#include "safescad/clock.hpp"

using namespace safescad;
using namespace safescad::analyse;

namespace {
constexpr int64_t kMs = 1'000'000;
Level level_of(const msg::Attentiveness& m) { return static_cast<Level>(static_cast<int>(m.level)); }

msg::SensorSample truth_sample(uint64_t seq, int64_t t, Level l) {
  msg::SensorSample s{};
  copy_bounded(s.vehicle_id, "vehicle-1");
  s.stamp.seq = seq;
  s.stamp.sim_ns = t;
  s.stamp.wall_ns = 123456789 + static_cast<int64_t>(seq);
  s.speed_kmh = 60.0f;
  s.valid_mask = field_bit(Field::Speed);
  s.truth_valid = true;
  s.true_level = static_cast<safescad_msg_Level>(static_cast<int>(l));
  return s;
}

Pipeline oracle_pipeline(StageSettings s = {}) {
  return Pipeline(s, std::make_unique<OracleAnalyser>(), "vehicle-1", 0);
}
}  // namespace

TEST(AnalysePipeline, OneClassificationPerSampleStampedFromTheSample) {
  Pipeline p = oracle_pipeline();
  for (uint64_t i = 1; i <= 5; ++i) {
    auto m = p.on_sample(truth_sample(i * 10, static_cast<int64_t>(i) * 10 * kMs, Level::Semi),
                         static_cast<int64_t>(i) * 10 * kMs);
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(level_of(*m), Level::Semi);
    EXPECT_EQ(m->source_seq, i * 10);
    EXPECT_EQ(m->stamp.seq, i);  // our own numbering
    EXPECT_EQ(m->stamp.origin_wall_ns, 123456789 + static_cast<int64_t>(i) * 10);
    EXPECT_EQ(m->stamp.sim_ns, static_cast<int64_t>(i) * 10 * kMs);
    EXPECT_STREQ(m->analyser, "oracle");
    EXPECT_STREQ(m->model_version, "ground-truth");
    EXPECT_STREQ(m->vehicle_id, "vehicle-1");
    EXPECT_TRUE(m->from_ground_truth);
    EXPECT_EQ(m->intention, -1.0f);
    EXPECT_GE(m->processing_ns, 0);
  }
  EXPECT_EQ(p.stats().published[1], 5u);
  EXPECT_EQ(p.stats().processing.count(), 5u);
}

TEST(AnalysePipeline, OtherVehiclesAreIgnored) {
  Pipeline p = oracle_pipeline();
  msg::SensorSample s = truth_sample(1, 0, Level::Attentive);
  copy_bounded(s.vehicle_id, "vehicle-2");
  EXPECT_FALSE(p.on_sample(s, 0).has_value());
  EXPECT_EQ(p.stats().other_vehicle, 1u);
  EXPECT_EQ(p.stats().samples, 0u);
}

TEST(AnalysePipeline, StaleStreamPublishesUnknownRepeatedlyAndRecovers) {
  StageSettings st;
  st.staleness_s = 0.5;
  st.unknown_period_s = 0.25;
  Pipeline p = oracle_pipeline(st);
  ASSERT_EQ(level_of(*p.on_sample(truth_sample(1, 0, Level::Attentive), 0)), Level::Attentive);
  EXPECT_FALSE(p.on_tick(100 * kMs).has_value());
  EXPECT_EQ(p.time_to_next_tick_ns(100 * kMs), 400 * kMs + 1);
  EXPECT_FALSE(p.on_tick(500 * kMs).has_value());  // exactly the staleness: still fresh
  auto u = p.on_tick(501 * kMs);
  ASSERT_TRUE(u.has_value());
  EXPECT_EQ(level_of(*u), Level::Unknown);
  EXPECT_EQ(u->source_seq, 1u);
  EXPECT_FALSE(p.on_tick(600 * kMs).has_value());  // within the repeat period
  EXPECT_EQ(p.time_to_next_tick_ns(600 * kMs), 151 * kMs);
  auto u2 = p.on_tick(751 * kMs);
  ASSERT_TRUE(u2.has_value());
  EXPECT_EQ(level_of(*u2), Level::Unknown);
  EXPECT_EQ(p.stats().stale_unknowns, 2u);
  EXPECT_EQ(p.stats().stale_episodes, 1u);
  EXPECT_EQ(p.stats().stale_episode_starts_s, std::vector<double>{0.501});  // when it was noticed
  // Data again: the level comes back.
  EXPECT_EQ(level_of(*p.on_sample(truth_sample(2, 800 * kMs, Level::Inattentive), 800 * kMs)), Level::Inattentive);
  EXPECT_FALSE(p.on_tick(900 * kMs).has_value());
  EXPECT_EQ(p.stats().level_changes, 2u);  // A -> unknown -> I
}

TEST(AnalysePipeline, NoSampleAtAllBecomesUnknownAfterTheStaleness) {
  StageSettings st;
  st.staleness_s = 0.5;
  Pipeline p(st, std::make_unique<OracleAnalyser>(), "vehicle-1", 1000 * kMs);
  EXPECT_FALSE(p.on_tick(1400 * kMs).has_value());
  EXPECT_TRUE(p.on_tick(1501 * kMs).has_value());
}

TEST(AnalysePipeline, StalenessCountsFromTheJourneyStart) {
  StageSettings st;
  st.staleness_s = 0.5;
  Pipeline p(st, std::make_unique<OracleAnalyser>(), "vehicle-1", -2000 * kMs);  // started 2 s early
  EXPECT_FALSE(p.on_tick(-1000 * kMs).has_value());
  EXPECT_FALSE(p.on_tick(400 * kMs).has_value());
  EXPECT_TRUE(p.on_tick(501 * kMs).has_value());
}

TEST(AnalysePipeline, ShortGapKeepsTheWindowLongGapStartsAfresh) {
  StageSettings st;
  st.staleness_s = 0.5;
  Pipeline p(st, std::make_unique<RulesAnalyser>(), "vehicle-1", 0);
  SyntheticDriver drv(9);
  int64_t t = 0;
  for (; t < seconds_to_ns(6.0); t += drv.period_ns()) (void)p.on_sample(drv.next(Level::Semi, t), t);
  ASSERT_EQ(level_of(*p.on_sample(drv.next(Level::Semi, t), t)), Level::Semi);
  // A 0.8 s hiccup: UNKNOWN while it lasts, the level right after it.
  ASSERT_EQ(level_of(*p.on_tick(t + 600 * kMs)), Level::Unknown);
  t += 800 * kMs;
  EXPECT_EQ(level_of(*p.on_sample(drv.next(Level::Semi, t), t)), Level::Semi);
  // A 5 s silence (longer than the 3 s window): the level must be re-established from new data.
  ASSERT_EQ(level_of(*p.on_tick(t + 600 * kMs)), Level::Unknown);
  t += 5000 * kMs;
  EXPECT_EQ(level_of(*p.on_sample(drv.next(Level::Semi, t), t)), Level::Unknown);
  EXPECT_EQ(p.window().size(), 1u);
  EXPECT_EQ(p.stats().stale_episodes, 2u);
  ASSERT_EQ(p.stats().stale_episode_starts_s.size(), 2u);
  // Each begins at the tick that noticed it, 0.6 s after its last sample; the samples were 0.8 s apart.
  EXPECT_NEAR(p.stats().stale_episode_starts_s[1] - p.stats().stale_episode_starts_s[0], 0.8, 1e-9);
}

TEST(AnalysePipeline, SamplesWithoutValidDataDoNotKeepTheLevelAlive) {
  StageSettings st;
  st.staleness_s = 0.5;
  Pipeline p = oracle_pipeline(st);
  (void)p.on_sample(truth_sample(1, 0, Level::Attentive), 0);
  // The stream keeps coming, but nothing in it is valid (no truth either).
  Level last = Level::Attentive;
  for (int i = 1; i <= 100; ++i) {
    msg::SensorSample s = truth_sample(static_cast<uint64_t>(i) + 1, i * 10 * kMs, Level::Attentive);
    s.truth_valid = false;
    s.valid_mask = 0;
    last = level_of(*p.on_sample(s, i * 10 * kMs));
  }
  EXPECT_EQ(last, Level::Unknown);
  EXPECT_EQ(p.stats().samples_without_valid, 100u);
}

TEST(AnalysePipeline, OutOfRangeValuesAreCountedAndNeverCrash) {
  StageSettings st;
  st.reject_log_interval_s = 1000.0;
  Pipeline p(st, std::make_unique<RulesAnalyser>(), "vehicle-1", 0);
  SyntheticDriver d(7);
  for (int i = 0; i < 600; ++i) {
    msg::SensorSample s = d.next(Level::Attentive, i * 10 * kMs);
    s.heart_rate_bpm = i % 3 == 0 ? -70.0f : std::numeric_limits<float>::quiet_NaN();
    s.speed_kmh = 1e9f;
    s.eye_closure = std::numeric_limits<float>::infinity();
    s.valid_mask = 0xffffffffu;
    ASSERT_TRUE(p.on_sample(s, i * 10 * kMs).has_value());
  }
  EXPECT_EQ(p.stats().samples_with_rejects, 600u);
  EXPECT_EQ(p.stats().rejected_fields[static_cast<size_t>(Field::HeartRate)], 600u);
  EXPECT_EQ(p.stats().rejected_fields[static_cast<size_t>(Field::Speed)], 600u);
  EXPECT_EQ(p.stats().rejected_fields[static_cast<size_t>(Field::EyeClosure)], 600u);
  EXPECT_EQ(p.stats().rejected_fields[static_cast<size_t>(Field::Pupil)], 0u);
  EXPECT_FALSE(p.last_features().available(Feature::HeartRateMeanBpm));
  EXPECT_FALSE(p.last_features().available(Feature::Perclos));
  // The remaining four driver features still judge the driver.
  EXPECT_GT(p.stats().published[0], 450u);
}

namespace {
// Fraction of published levels equal to the true level after the window settled, over drivers.
double steady_accuracy(const SyntheticSettings& syn, Level level, int drivers, uint64_t* changes = nullptr) {
  uint64_t ok = 0, n = 0;
  for (int d = 0; d < drivers; ++d) {
    Pipeline p(StageSettings{}, std::make_unique<RulesAnalyser>(), "vehicle-1", 0);
    SyntheticDriver drv(1000 + static_cast<uint64_t>(d) * 17 + static_cast<uint64_t>(level), syn);
    for (int64_t t = 0; t < seconds_to_ns(12.0); t += drv.period_ns()) {
      auto m = p.on_sample(drv.next(level, t), t);
      if (t >= seconds_to_ns(4.0)) {
        ++n;
        ok += level_of(*m) == level;
      }
    }
    if (changes) *changes += p.stats().level_changes;
  }
  return static_cast<double>(ok) / static_cast<double>(n);
}
}  // namespace

TEST(AnalyseRulesOnSyntheticDrivers, NoiselessPopulationMeansAreExact) {
  SyntheticSettings syn;
  syn.noise = 0.0;
  syn.driver_spread = 0.0;
  for (Level l : {Level::Attentive, Level::Semi, Level::Inattentive})
    EXPECT_EQ(steady_accuracy(syn, l, 1), 1.0) << level_name(l);
}

TEST(AnalyseRulesOnSyntheticDrivers, NoisyDriversWithOffsetsAreClassified) {
  SyntheticSettings syn;  // default noise and inter-driver spread
  for (Level l : {Level::Attentive, Level::Semi, Level::Inattentive}) {
    uint64_t changes = 0;
    const double acc = steady_accuracy(syn, l, 12, &changes);
    EXPECT_GE(acc, 0.95) << level_name(l);
    // One change per driver from the initial UNKNOWN; debounce keeps noise from adding many.
    EXPECT_LE(changes, 12u * 3u) << level_name(l);
  }
}

TEST(AnalyseRulesOnSyntheticDrivers, DropoutsAreTolerated) {
  SyntheticSettings syn;
  syn.dropout = 0.2;
  for (Level l : {Level::Attentive, Level::Semi, Level::Inattentive})
    EXPECT_GE(steady_accuracy(syn, l, 6), 0.9) << level_name(l);
}

TEST(AnalyseRulesOnSyntheticDrivers, TracksALevelChangeWithinTheWindow) {
  Pipeline p(StageSettings{}, std::make_unique<RulesAnalyser>(), "vehicle-1", 0);
  SyntheticDriver drv(42);
  int64_t t = 0;
  for (; t < seconds_to_ns(10.0); t += drv.period_ns()) (void)p.on_sample(drv.next(Level::Attentive, t), t);
  ASSERT_EQ(p.stats().published[2], 0u);
  int64_t first_i = -1;
  for (; t < seconds_to_ns(20.0); t += drv.period_ns()) {
    auto m = p.on_sample(drv.next(Level::Inattentive, t), t);
    if (first_i < 0 && level_of(*m) == Level::Inattentive) first_i = t;
  }
  ASSERT_GE(first_i, 0);
  // Detected within the window length (3 s) plus the debounce (0.5 s).
  EXPECT_LE(first_i - seconds_to_ns(10.0), seconds_to_ns(3.5));
}

TEST(AnalysePipeline, SourceRestartResetsWindowAndAnalyser) {
  Pipeline p(StageSettings{}, std::make_unique<RulesAnalyser>(), "vehicle-1", 0);
  SyntheticDriver drv(5);
  int64_t now = 0;
  for (int64_t t = seconds_to_ns(100.0); t < seconds_to_ns(106.0); t += drv.period_ns(), now += drv.period_ns())
    (void)p.on_sample(drv.next(Level::Semi, t), now);
  ASSERT_EQ(level_of(*p.on_sample(drv.next(Level::Semi, seconds_to_ns(106.0)), now)), Level::Semi);
  // The replay starts again at journey time 0: a fresh window, the level must be re-established.
  auto m = p.on_sample(drv.next(Level::Semi, 0), now);
  EXPECT_EQ(level_of(*m), Level::Unknown);
  EXPECT_EQ(p.stats().window_restarts, 1u);
  EXPECT_EQ(p.window().size(), 1u);
}

TEST(AnalyseLatencyHistogram, QuantilesAndMerge) {
  LatencyHistogram h;
  for (int i = 0; i < 100; ++i) h.add(i * 100 + 50);  // one per 100 ns bucket: 50, 150, ..., 9950
  EXPECT_EQ(h.count(), 100u);
  EXPECT_EQ(h.quantile(0.5), 5000);  // upper edge of the bucket holding the 50th value (4950)
  EXPECT_EQ(h.quantile(0.99), 9900);
  EXPECT_EQ(h.max(), 9950);
  LatencyHistogram g;
  g.add(5'000'000);  // beyond the last bucket: reported as the max
  h.merge(g);
  EXPECT_EQ(h.count(), 101u);
  EXPECT_EQ(h.quantile(1.0), 5'000'000);
  EXPECT_NEAR(h.mean(), (100 * 5000.0 + 5'000'000.0) / 101.0, 1e-6);
}
