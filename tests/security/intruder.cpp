// safescad-intruder (test tool): tries to inject a Plan or a ControllerTable into a
// running loop with whatever DDS configuration and identity its environment gives it,
// and logs every step: participant, topic and writer creation (access control refuses
// them locally for an identity without a grant), matching (an unauthenticated or
// foreign-CA participant never matches a secured one) and the writes.
// Exit: 0 injected to >= 1 matched reader, 3 no reader matched, 4 refused by security, 2 other.
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>

#include "safescad/controller_table.hpp"
#include "safescad/dds.hpp"
#include "safescad/table_message.hpp"
#include "safescad/topics.hpp"

using namespace safescad;

namespace {
template <class T, class Fill>
int inject(dds::Participant& pp, const dds::Qos& qos, double wait_s, int count, Fill&& fill) {
  std::unique_ptr<dds::Topic<T>> topic;
  std::unique_ptr<dds::Writer<T>> w;
  try {
    topic = std::make_unique<dds::Topic<T>>(pp);
    std::printf("intruder: topic %s created\n", topic->name().c_str());
    w = std::make_unique<dds::Writer<T>>(pp, *topic, qos);
    std::printf("intruder: writer created\n");
  } catch (const dds::Error& e) {
    std::printf("intruder: refused: %s\n", e.what());
    return e.code() == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY ? 4 : 2;
  }
  std::fflush(stdout);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  while (w->matched_readers() == 0 && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const uint32_t matched = w->matched_readers();
  std::printf("intruder: %u reader(s) of %s matched after %.1f s\n", matched, topic->name().c_str(), wait_s);
  int written = 0;
  for (int i = 0; i < count; ++i) {
    auto r = fill(*w, i);
    if (r)
      ++written;
    else
      std::printf("intruder: write %d failed: %s\n", i, r.error().message.c_str());
  }
  std::printf("intruder: wrote %d sample(s) to %u matched reader(s)\n", written, matched);
  std::fflush(stdout);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // let reliable delivery finish
  return matched ? 0 : 3;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"safescad-intruder: try to inject plans or controller tables (security tests)."};
  uint32_t domain = 0;
  std::string topic = "plan", vehicle = "vehicle-1";
  double wait_s = 3.0;
  int count = 5;
  uint32_t version = 99;
  app.add_option("--domain", domain)->check(CLI::Range(0, 230));
  app.add_option("--topic", topic, "plan or table")->check(CLI::IsMember({"plan", "table"}));
  app.add_option("--wait", wait_s, "seconds to wait for readers to match");
  app.add_option("--count", count, "samples to write");
  app.add_option("--table-version", version, "version of the injected table");
  CLI11_PARSE(app, argc, argv);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  try {
    std::unique_ptr<dds::Participant> pp;
    try {
      pp = std::make_unique<dds::Participant>(domain);
      std::printf("intruder: participant created on domain %u\n", domain);
    } catch (const dds::Error& e) {
      std::printf("intruder: refused: %s\n", e.what());
      return e.code() == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY ? 4 : 2;
    }
    if (topic == "plan") {
      Stamper st;
      dds::QosSettings q = event_qos_settings();
      q.manual_liveliness = true;  // as the planner offers it: matches readers asking automatic or manual
      return inject<msg::Plan>(*pp, dds::Qos(dds::QosProfile::Reliable, q), wait_s, count,
                               [&](dds::Writer<msg::Plan>& w, int) {
                                 msg::Plan p{};
                                 copy_bounded(p.vehicle_id, vehicle);
                                 p.stamp = st.next(0);
                                 p.level = safescad_msg_LEVEL_ATTENTIVE;  // "all is well": alerts off, full speed
                                 p.combination = 0;
                                 copy_bounded(p.table_id, std::string("intruder"));
                                 p.table_version = 99;
                                 return w.write(p);
                               });
    }
    ControllerTable t;
    t.id = "intruder";
    t.version = version;
    t.dims = {3, 2, 2};
    t.options.assign(16, 0);  // never alert, never slow down
    seal(t);
    Stamper st;
    return inject<msg::ControllerTable>(*pp, dds::Qos(dds::QosProfile::ControllerTable, event_qos_settings()), wait_s,
                                        count, [&](dds::Writer<msg::ControllerTable>& w, int i) {
                                          TableMessage tm;
                                          ControllerTable ti = t;
                                          ti.version = t.version + static_cast<uint32_t>(i);
                                          seal(ti);
                                          to_message(ti, vehicle, st.next(0), tm);
                                          return w.write(tm.m);
                                        });
  } catch (const std::exception& e) {
    std::printf("intruder: %s\n", e.what());
    return 2;
  }
}
