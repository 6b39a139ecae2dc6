// Requirement: named QoS profiles are defined once and map to the DDS policies the
// design asks for; configured QoS values are validated before they reach DDS.
#include <gtest/gtest.h>

#include <vector>

#include "safescad/qos.hpp"
#include "safescad/topics.hpp"

using namespace safescad;
using namespace safescad::dds;

TEST(QosProfiles, MapToTheDesignedPolicies) {
  const QosSettings s;
  const auto sensor = describe(QosProfile::SensorStream, s);
  EXPECT_FALSE(sensor.reliable);
  EXPECT_FALSE(sensor.transient_local);
  EXPECT_FALSE(sensor.keep_all);
  const auto rel = describe(QosProfile::Reliable, s);
  EXPECT_TRUE(rel.reliable);
  EXPECT_FALSE(rel.transient_local);
  const auto cmd = describe(QosProfile::Command, s);
  EXPECT_TRUE(cmd.reliable);
  EXPECT_TRUE(cmd.transient_local);
  EXPECT_GT(cmd.depth, 1);
  const auto tab = describe(QosProfile::ControllerTable, s);
  EXPECT_TRUE(tab.reliable);
  EXPECT_TRUE(tab.transient_local);
  EXPECT_EQ(tab.depth, 1);
  const auto est = describe(QosProfile::Estimate, s);
  EXPECT_TRUE(est.reliable);
  EXPECT_TRUE(est.transient_local);
  EXPECT_EQ(est.depth, 1);
  EXPECT_STREQ(profile_name(QosProfile::Estimate), "estimate");
}

TEST(QosProfiles, RealQosObjectCarriesThePolicies) {
  QosSettings s;
  s.deadline_ns = 5'000'000;
  s.manual_liveliness = true;
  s.lease_ns = 700'000'000;
  const Qos q(QosProfile::ControllerTable, s);
  dds_reliability_kind_t rk;
  dds_duration_t blocking;
  ASSERT_TRUE(dds_qget_reliability(q.get(), &rk, &blocking));
  EXPECT_EQ(rk, DDS_RELIABILITY_RELIABLE);
  dds_durability_kind_t dk;
  ASSERT_TRUE(dds_qget_durability(q.get(), &dk));
  EXPECT_EQ(dk, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_history_kind_t hk;
  int32_t depth;
  ASSERT_TRUE(dds_qget_history(q.get(), &hk, &depth));
  EXPECT_EQ(hk, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(depth, 1);
  dds_duration_t dl;
  ASSERT_TRUE(dds_qget_deadline(q.get(), &dl));
  EXPECT_EQ(dl, 5'000'000);
  dds_liveliness_kind_t lk;
  dds_duration_t lease;
  ASSERT_TRUE(dds_qget_liveliness(q.get(), &lk, &lease));
  EXPECT_EQ(lk, DDS_LIVELINESS_MANUAL_BY_TOPIC);
  EXPECT_EQ(lease, 700'000'000);

  const Qos be(QosProfile::SensorStream, QosSettings{});
  ASSERT_TRUE(dds_qget_reliability(be.get(), &rk, &blocking));
  EXPECT_EQ(rk, DDS_RELIABILITY_BEST_EFFORT);
  ASSERT_TRUE(dds_qget_deadline(be.get(), &dl));
  EXPECT_EQ(dl, DDS_INFINITY);
}

TEST(QosProfiles, RejectsInvalidSettings) {
  QosSettings s;
  s.lease_ns = 0;
  EXPECT_FALSE(validate(s));
  EXPECT_THROW(Qos(QosProfile::Reliable, s), StartupError);
  s = QosSettings{};
  s.deadline_ns = -1;
  EXPECT_FALSE(validate(s));
  s = QosSettings{};
  s.deadline_ns = 10;  // 10 ns: not meaningful
  EXPECT_FALSE(validate(s));
  s = QosSettings{};
  s.depth = -3;
  EXPECT_FALSE(validate(s));
  EXPECT_TRUE(validate(QosSettings{}));
}

TEST(QosProfiles, StreamDeadlineScalesWithJourneyTime) {
  EXPECT_EQ(stream_qos_settings(1.0, 1.0).deadline_ns, 1'000'000'000);
  EXPECT_EQ(stream_qos_settings(10.0, 1.0).deadline_ns, 100'000'000);
  EXPECT_EQ(stream_qos_settings(100.0, 1.0).deadline_ns, 25'000'000);    // 10 ms raised to the floor
  EXPECT_EQ(stream_qos_settings(10000.0, 1.0).deadline_ns, 25'000'000);  // real-time floor
  EXPECT_DOUBLE_EQ(effective_staleness_s(0.5, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(effective_staleness_s(0.5, 100.0), 2.0);
  // the floor keeps staleness below the deadline, so a stage notices first
  for (double scale : {1.0, 10.0, 100.0, 1000.0})
    EXPECT_LT(effective_staleness_s(0.5, scale) * 1e9 / scale,
              static_cast<double>(stream_qos_settings(scale).deadline_ns));
}

TEST(Topics, EveryTopicHasItsProfile) {
  EXPECT_EQ(TopicTraits<msg::SensorSample>::profile, QosProfile::SensorStream);
  EXPECT_EQ(TopicTraits<msg::Attentiveness>::profile, QosProfile::Reliable);
  EXPECT_EQ(TopicTraits<msg::Plan>::profile, QosProfile::Reliable);
  EXPECT_EQ(TopicTraits<msg::ActuatorCommand>::profile, QosProfile::Command);
  EXPECT_EQ(TopicTraits<msg::ControllerTable>::profile, QosProfile::ControllerTable);
  EXPECT_EQ(TopicTraits<msg::RateEstimate>::profile, QosProfile::Estimate);
}

TEST(Topics, RateEstimateBoundsAreCheckedBeforeWriting) {
  msg::RateEstimate e{};
  copy_bounded(e.vehicle_id, "v");
  EXPECT_EQ(TopicTraits<msg::RateEstimate>::check(e), nullptr);
  std::vector<msg::RateCell> cells(257);
  e.cells._buffer = cells.data();
  e.cells._length = 257;
  EXPECT_STREQ(TopicTraits<msg::RateEstimate>::check(e), "RateEstimate.cells longer than its bound 256");
  e.cells._length = 2;
  EXPECT_EQ(TopicTraits<msg::RateEstimate>::check(e), nullptr);
  cells[1].speed = -2;
  EXPECT_NE(TopicTraits<msg::RateEstimate>::check(e), nullptr);
  cells[1].speed = -1;
  e.cells._buffer = nullptr;
  EXPECT_NE(TopicTraits<msg::RateEstimate>::check(e), nullptr);
  e.cells._length = 0;
  e.table_id[sizeof e.table_id - 1] = 'x';
  for (char& c : e.table_id) c = 'x';
  EXPECT_STREQ(TopicTraits<msg::RateEstimate>::check(e), "RateEstimate string not terminated");
}

TEST(Topics, PreWriteChecksCatchMalformedSamples) {
  msg::Plan p{};
  copy_bounded(p.vehicle_id, "v");
  EXPECT_EQ(TopicTraits<msg::Plan>::check(p), nullptr);
  p.level = static_cast<safescad_msg_Level>(9);
  EXPECT_NE(TopicTraits<msg::Plan>::check(p), nullptr);
  msg::ActuatorCommand c{};
  c.speed_setpoint_kmh = -1;
  EXPECT_NE(TopicTraits<msg::ActuatorCommand>::check(c), nullptr);
  char small[4];
  EXPECT_FALSE(copy_bounded(small, "toolong"));
  EXPECT_EQ(from_bounded(small), "too");
}
