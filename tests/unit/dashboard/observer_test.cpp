// The observer's view of the topics, as the pages receive it (JSON), without DDS.
#include <gtest/gtest.h>

#include "safescad/dashboard/observer.hpp"
#include "safescad/table_message.hpp"

using namespace safescad;
using namespace safescad::dashboard;

namespace {
msg::Stamp stamp(uint64_t seq, double t_s) {
  msg::Stamp s{};
  s.seq = seq;
  s.sim_ns = static_cast<int64_t>(t_s * 1e9);
  s.wall_ns = 1'000'000'000'000 + s.sim_ns;
  s.origin_wall_ns = s.wall_ns;
  return s;
}
msg::Attentiveness att(const char* v, uint64_t seq, double t, Level l) {
  msg::Attentiveness a{};
  copy_bounded(a.vehicle_id, v);
  a.stamp = stamp(seq, t);
  a.level = static_cast<safescad_msg_Level>(l);
  copy_bounded(a.analyser, "oracle");
  return a;
}
msg::SensorSample sample(const char* v, uint64_t seq, double t, Level truth, float kmh) {
  msg::SensorSample s{};
  copy_bounded(s.vehicle_id, v);
  s.stamp = stamp(seq, t);
  s.truth_valid = true;
  s.true_level = static_cast<safescad_msg_Level>(truth);
  s.speed_kmh = kmh;
  return s;
}
msg::ActuatorCommand cmd(const char* v, uint64_t seq, double t, uint32_t alerts, int speed_level, bool td = false,
                         bool mrm = false) {
  msg::ActuatorCommand c{};
  copy_bounded(c.vehicle_id, v);
  c.stamp = stamp(seq, t);
  c.alerts = alerts;
  c.acoustic = (alerts & 2) != 0;
  c.haptic = (alerts & 1) != 0;
  c.speed_level = static_cast<uint8_t>(speed_level);
  c.speed_setpoint_kmh = speed_level ? 30.0f : 60.0f;
  c.transition_demand = td;
  c.mrm = mrm;
  return c;
}
msg::Plan plan(const char* v, uint64_t seq, double t, const ControllerTable& tab, int combination) {
  msg::Plan p{};
  copy_bounded(p.vehicle_id, v);
  p.stamp = stamp(seq, t);
  p.level = safescad_msg_LEVEL_SEMI;
  p.wake = safescad_msg_WAKE_LEVEL_CHANGE;
  p.combination = static_cast<uint16_t>(combination);
  p.alerts = static_cast<uint32_t>(combination / 2);
  p.speed_level = static_cast<uint8_t>(combination % 2);
  copy_bounded(p.table_id, tab.id);
  p.table_version = tab.version;
  return p;
}
}  // namespace

TEST(Observer, LevelsAlertsAndCountsPerVehicle) {
  ObserverOptions o;
  o.known_tables.push_back(default_table());
  Observer obs(o);
  obs.on_attentiveness(att("car-a", 1, 1.0, Level::Attentive), 7);
  obs.on_attentiveness(att("car-a", 2, 2.0, Level::Attentive), 7);
  obs.on_attentiveness(att("car-a", 3, 3.0, Level::Semi), 7);
  obs.on_attentiveness(att("car-b", 1, 1.0, Level::Inattentive), 8);
  obs.on_plan(plan("car-a", 1, 3.1, default_table(), 5), 9);
  obs.on_command(cmd("car-a", 1, 3.2, 2, 1), 10);   // acoustic on: one alert raised
  obs.on_command(cmd("car-a", 2, 8.0, 3, 1), 10);   // haptic added: two
  obs.on_command(cmd("car-a", 3, 9.0, 1, 1), 10);   // acoustic off: still two
  obs.on_command(cmd("car-a", 4, 10.0, 3, 1), 10);  // acoustic again: three
  const auto j = obs.snapshot();
  ASSERT_EQ(j["vehicles"].size(), 2u);
  const auto& a = j["vehicles"]["car-a"];
  EXPECT_EQ(a["level"]["value"], "S");
  EXPECT_DOUBLE_EQ(a["level"]["since_t"].get<double>(), 3.0);
  EXPECT_EQ(a["counts"]["alerts_raised"], 3);
  EXPECT_EQ(a["counts"]["plans"], 1);
  EXPECT_EQ(a["counts"]["commands"], 4);
  EXPECT_EQ(a["command"]["acoustic"], true);
  EXPECT_EQ(a["command"]["setpoint_kmh"], 30.0);
  // Only the changes of level are points of the timeline.
  EXPECT_EQ(a["series"]["level"].size(), 2u);
  EXPECT_EQ(a["active_table"]["id"], default_table().id);
  EXPECT_EQ(a["active_table"]["source"], "known file or built-in");
  EXPECT_TRUE(a["active_table"]["key_id"].is_null());
  EXPECT_EQ(j["vehicles"]["car-b"]["level"]["value"], "I");
  // The take-over countdown runs while I.
  EXPECT_DOUBLE_EQ(j["vehicles"]["car-b"]["takeover"]["remaining_s"].get<double>(), 15.0);
  EXPECT_TRUE(a["takeover"]["remaining_s"].is_null());
}

TEST(Observer, SequenceGapsCountAsLostPerWriter) {
  Observer obs;
  obs.on_attentiveness(att("car", 1, 1, Level::Attentive), 1);
  obs.on_attentiveness(att("car", 4, 2, Level::Attentive), 1);  // 2 and 3 lost
  obs.on_attentiveness(att("car", 1, 3, Level::Attentive), 2);  // a restarted writer starts again
  const auto h = obs.snapshot()["vehicles"]["car"]["health"]["safescad_Attentiveness"];
  EXPECT_EQ(h["received"], 3);
  EXPECT_EQ(h["lost"], 2);
  EXPECT_EQ(h["writer"], "analyse");
}

TEST(Observer, TableFromTheTopicCarriesItsSignerAndObjectives) {
  Observer obs;
  ControllerTable t = default_table();
  t.id = "personalised";
  t.version = 7;
  t.objectives = Objectives{100, 200, 300};
  seal(t);
  TableMessage m;
  const std::vector<unsigned char> sig(64, 0xab);
  to_message(t, "car", stamp(1, 5), m, sig, "0123456789abcdef");
  obs.on_table(m.m, 3);
  obs.on_plan(plan("car", 1, 6, t, 2), 4);
  // Objectives accrue from the samples: 10 s at 60 km/h, truth S, no alerts yet; then 10 s
  // with the haptic alert (nuisance 2/s) at the reduced speed (risk of S: 0.3/s).
  obs.on_sample(sample("car", 1, 0, Level::Semi, 60), 5);
  obs.on_sample(sample("car", 2, 10, Level::Semi, 60), 5);
  obs.on_command(cmd("car", 1, 10, 1, 1), 6);
  obs.on_sample(sample("car", 3, 20, Level::Semi, 30), 5);
  const auto v = obs.snapshot()["vehicles"]["car"];
  EXPECT_EQ(v["active_table"]["id"], "personalised");
  EXPECT_EQ(v["active_table"]["version"], 7);
  EXPECT_EQ(v["active_table"]["key_id"], "0123456789abcdef");
  EXPECT_EQ(v["active_table"]["source"], "topic");
  EXPECT_EQ(v["tables"].size(), 1u);
  EXPECT_EQ(v["tables"][0]["active"], true);
  const auto& o = v["objectives"];
  EXPECT_DOUBLE_EQ(o["t"].get<double>(), 20);
  EXPECT_DOUBLE_EQ(o["accrued"]["nuisance"].get<double>(), 20);
  EXPECT_NEAR(o["accrued"]["progress"].get<double>(), 60.0 * 20 / 3600, 1e-12);
  EXPECT_DOUBLE_EQ(o["accrued"]["risk"].get<double>(), 10 * 1.0 + 10 * 0.3);
  EXPECT_DOUBLE_EQ(o["predicted"]["risk"].get<double>(), 300.0 * 20 / 14400);
  EXPECT_EQ(v["truth"], "S");
}

TEST(Observer, DeltasCarryEveryPointOnceAndOnlyChangedVehicles) {
  Observer obs;
  Cursor cur;
  obs.snapshot(&cur);
  EXPECT_TRUE(obs.delta(cur)["vehicles"].empty());
  obs.on_attentiveness(att("a", 1, 1, Level::Attentive), 1);
  obs.on_attentiveness(att("b", 1, 1, Level::Semi), 2);
  auto d1 = obs.delta(cur);
  EXPECT_EQ(d1["vehicles"].size(), 2u);
  EXPECT_EQ(d1["vehicles"]["a"]["append"]["level"].size(), 1u);
  obs.on_attentiveness(att("a", 2, 2, Level::Inattentive), 1);
  nlohmann::json snap;
  auto d2 = obs.delta_and_snapshot(cur, snap);
  ASSERT_EQ(d2["vehicles"].size(), 1u);  // b did not change
  EXPECT_EQ(d2["vehicles"]["a"]["append"]["level"], nlohmann::json::parse("[[2.0, 2]]"));
  EXPECT_EQ(snap["vehicles"]["a"]["series"]["level"].size(), 2u);
  EXPECT_TRUE(obs.delta(cur)["vehicles"].empty());
}

TEST(Observer, BoundedMemory) {
  ObserverOptions o;
  o.max_points = 10;
  o.max_vehicles = 2;
  Observer obs(o);
  for (int i = 0; i < 100; ++i)
    obs.on_attentiveness(att("a", static_cast<uint64_t>(i + 1), i, i % 2 ? Level::Semi : Level::Attentive), 1);
  obs.on_attentiveness(att("b", 1, 1, Level::Attentive), 2);
  obs.on_attentiveness(att("c", 1, 1, Level::Attentive), 3);
  const auto j = obs.snapshot();
  EXPECT_EQ(j["vehicles"]["a"]["series"]["level"].size(), 10u);
  EXPECT_EQ(j["vehicles"].size(), 2u);
  EXPECT_EQ(j["dropped_vehicles"], 1);
}

TEST(Observer, JourneyEndStopsTheCountsLikeExecute) {
  ObserverOptions o;
  o.journey_s = 100;
  Observer obs(o);
  obs.on_command(cmd("car", 1, 50, 2, 0), 1);
  obs.on_command(cmd("car", 2, 60, 0, 0), 1);
  obs.on_command(cmd("car", 3, 101, 3, 0, true), 1);  // the planner stopped: safe default after the journey
  // The analyser's unknown once the monitor has stopped, and the planner's answer to it.
  obs.on_attentiveness(att("car", 1, 99, Level::Attentive), 2);
  obs.on_attentiveness(att("car", 2, 102, Level::Unknown), 2);
  const auto v = obs.snapshot()["vehicles"]["car"];
  const auto c = v["counts"];
  EXPECT_EQ(c["alerts_raised"], 1);
  EXPECT_EQ(c["transition_demands"], 0);
  EXPECT_EQ(c["commands"], 3);
  // The state shown is the journey's at its end, and says the journey ended.
  EXPECT_EQ(v["command"]["alerts"], 0);
  EXPECT_DOUBLE_EQ(v["command"]["t"].get<double>(), 60.0);
  EXPECT_EQ(v["level"]["value"], "A");
  EXPECT_DOUBLE_EQ(v["t"].get<double>(), 100.0);
  EXPECT_EQ(v["ended"], true);
}

TEST(Observer, RateEstimateCellsWithTheirIntervals) {
  Observer obs;
  msg::RateEstimate e{};
  copy_bounded(e.vehicle_id, "car");
  e.stamp = stamp(1, 3600);
  copy_bounded(e.table_id, "personalised");
  e.table_version = 2;
  e.observed_seconds = 3500;
  e.changes = 12;
  e.credible_level = 0.99;
  e.swaps = 1;
  msg::RateCell cells[2]{};
  cells[0].from_level = 1;
  cells[0].to_level = 0;
  cells[0].alerts = 2;
  cells[0].speed = -1;
  cells[0].n = 5;
  cells[0].shipped = 0.05;
  cells[0].mean = 0.02;
  cells[0].lower = 0.01;
  cells[0].upper = 0.03;
  cells[0].deviating = true;
  cells[1].from_level = 2;
  cells[1].to_level = 1;
  e.cells._buffer = cells;
  e.cells._length = 2;
  e.cells._maximum = 2;
  obs.on_estimate(e, 1);
  const auto est = obs.snapshot()["vehicles"]["car"]["estimate"];
  EXPECT_EQ(est["table_id"], "personalised");
  EXPECT_EQ(est["swaps"], 1);
  ASSERT_EQ(est["cells"].size(), 2u);
  EXPECT_EQ(est["cells"][0]["from"], "S");
  EXPECT_EQ(est["cells"][0]["to"], "A");
  EXPECT_EQ(est["cells"][0]["deviating"], true);
  EXPECT_DOUBLE_EQ(est["cells"][0]["upper"].get<double>(), 0.03);
  EXPECT_EQ(est["cells"][1]["from"], "I");
  // A sequence with a length and no buffer (malformed) yields no cells, not a crash.
  e.cells._buffer = nullptr;
  e.stamp = stamp(2, 3700);
  obs.on_estimate(e, 1);
  EXPECT_TRUE(obs.snapshot()["vehicles"]["car"]["estimate"]["cells"].empty());
}
