#include "safescad/qos.hpp"

#include <sstream>

namespace safescad::dds {

const char* profile_name(QosProfile p) noexcept {
  switch (p) {
    case QosProfile::SensorStream:
      return "sensor-stream";
    case QosProfile::Reliable:
      return "reliable";
    case QosProfile::Command:
      return "command";
    case QosProfile::ControllerTable:
      return "controller-table";
    case QosProfile::Estimate:
      return "estimate";
  }
  return "?";
}

Result<void> validate(const QosSettings& s) {
  if (s.deadline_ns < 0)
    return make_error("qos.deadline must be >= 0 (0 = none), got " + std::to_string(s.deadline_ns) + " ns");
  if (s.lease_ns <= 0) return make_error("qos.lease must be > 0, got " + std::to_string(s.lease_ns) + " ns");
  if (s.deadline_ns > 0 && s.deadline_ns < 100'000)
    return make_error("qos.deadline of " + std::to_string(s.deadline_ns) +
                      " ns is below 100 us; the middleware cannot honour it");
  if (s.depth < 0 || s.depth > 100000)
    return make_error("qos.depth must be in 0..100000, got " + std::to_string(s.depth));
  if (s.max_blocking_ns <= 0)
    return make_error("qos.max_blocking must be > 0, got " + std::to_string(s.max_blocking_ns) + " ns");
  return {};
}

QosDescription describe(QosProfile p, const QosSettings& s) noexcept {
  QosDescription d{};
  d.deadline_ns = s.deadline_ns;
  d.manual_liveliness = s.manual_liveliness;
  d.lease_ns = s.lease_ns;
  d.max_blocking_ns = s.max_blocking_ns;
  switch (p) {
    case QosProfile::SensorStream:
      d.reliable = false;
      d.transient_local = false;
      d.depth = s.depth > 0 ? s.depth : 8;
      break;
    case QosProfile::Reliable:
      d.reliable = true;
      d.transient_local = false;
      d.depth = s.depth > 0 ? s.depth : 256;
      break;
    case QosProfile::Command:
      d.reliable = true;
      d.transient_local = true;
      d.depth = s.depth > 0 ? s.depth : 256;
      break;
    case QosProfile::ControllerTable:
      d.reliable = true;
      d.transient_local = true;
      d.depth = 1;  // only the active table matters to a late joiner
      break;
    case QosProfile::Estimate:
      d.reliable = true;
      d.transient_local = true;
      d.depth = 1;  // only the newest estimate matters
      break;
  }
  // Keep-all only where delivery is reliable: a best-effort stream has nothing to wait for.
  d.keep_all = s.keep_all && d.reliable;
  return d;
}

std::string to_string(const QosDescription& d) {
  std::ostringstream o;
  o << (d.reliable ? "reliable" : "best-effort") << ", " << (d.transient_local ? "transient-local" : "volatile") << ", "
    << (d.keep_all ? std::string("keep-all") : "keep-last " + std::to_string(d.depth)) << ", deadline "
    << (d.deadline_ns ? std::to_string(d.deadline_ns / 1000) + " us" : std::string("none")) << ", liveliness "
    << (d.manual_liveliness ? "manual-by-topic" : "automatic") << " lease " << d.lease_ns / 1000000 << " ms"
    << (d.reliable ? ", max blocking " + std::to_string(d.max_blocking_ns / 1000000) + " ms" : std::string());
  return o.str();
}

Qos::Qos(QosProfile p, const QosSettings& s) : q_(dds_create_qos()) {
  validate(s).value_or_throw();
  const QosDescription d = describe(p, s);
  dds_qos_t* q = q_.get();
  dds_qset_reliability(q, d.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       static_cast<dds_duration_t>(d.max_blocking_ns));
  dds_qset_durability(q, d.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, d.keep_all ? DDS_HISTORY_KEEP_ALL : DDS_HISTORY_KEEP_LAST, d.depth);
  dds_qset_deadline(q, d.deadline_ns > 0 ? static_cast<dds_duration_t>(d.deadline_ns) : DDS_INFINITY);
  dds_qset_liveliness(q, d.manual_liveliness ? DDS_LIVELINESS_MANUAL_BY_TOPIC : DDS_LIVELINESS_AUTOMATIC,
                      static_cast<dds_duration_t>(d.lease_ns));
  // Transport priority above Cyclone's SynchronousDeliveryPriorityThreshold (0): received
  // samples are delivered to readers straight from the receive thread instead of through
  // the delivery-queue thread, which saves one thread hand-off per hop.
  dds_qset_transport_priority(q, 1);
  if (d.transient_local)
    dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, d.depth, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED);
}

}  // namespace safescad::dds
