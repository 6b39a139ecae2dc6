// The hot-loop rule for readers (topic_health.hpp, conventions 17): a sample whose handling
// throws is dropped, counted as rejected and logged, and the samples around it are still
// handled; the call itself never throws. Real Cyclone DDS in this process, on loopback, in
// a domain of this test process's own.
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "safescad/dds.hpp"
#include "safescad/qos.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

namespace safescad {
namespace {

TEST(TakeCounted, ThrowingCallbackDropsOnlyThatSampleAndCountsIt) {
  setenv("CYCLONEDDS_URI", dds::kLoopbackConfig, 1);
  dds::Participant pp(static_cast<uint32_t>(1 + getpid() % 200));
  dds::Topic<msg::Plan> topic(pp);
  const dds::Qos qos(dds::QosProfile::Reliable, event_qos_settings());
  dds::Reader<msg::Plan> reader(pp, topic, qos);
  dds::Writer<msg::Plan> writer(pp, topic, qos);
  for (uint64_t seq = 1; seq <= 4; ++seq) {
    msg::Plan p{};
    copy_bounded(p.vehicle_id, "vehicle-1");
    p.stamp.seq = seq;
    ASSERT_TRUE(writer.write(p));
  }
  TopicCounters c;
  ReadAccount account("safescad_Plan", c);
  std::vector<uint64_t> handled;
  size_t taken = 0;
  // Local delivery is asynchronous: take until all four arrived (bounded).
  for (int i = 0; i < 200 && taken < 4; ++i) {
    taken += take_counted(reader, account, [&](const msg::Plan& p, const dds_sample_info_t&) {
      if (p.stamp.seq == 2) throw std::runtime_error("table lookup failed");
      if (p.stamp.seq == 3) throw 42;  // not even a std::exception
      handled.push_back(p.stamp.seq);
    });
    if (taken < 4) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(taken, 4u);
  EXPECT_EQ(handled, (std::vector<uint64_t>{1, 4}));
  EXPECT_EQ(c.rejected, 2u);
}

}  // namespace
}  // namespace safescad
