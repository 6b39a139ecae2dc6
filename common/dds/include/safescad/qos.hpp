// Named QoS profiles, defined once. Every topic uses exactly one profile (topics.hpp);
// settings that come from configuration are validated here before they reach DDS.
#pragma once
#include <dds/dds.h>

#include <cstdint>
#include <memory>
#include <string>

#include "safescad/result.hpp"

namespace safescad::dds {

enum class QosProfile {
  SensorStream,     // best-effort, keep-last: fresh data beats complete data
  Reliable,         // classifications, plans: reliable, keep-last (deep)
  Command,          // actuator commands: reliable, keep-last (deep), transient-local, so a late
                    // or restarted reader (simulator, restarted planner) learns the effectors' state
  ControllerTable,  // reliable, transient-local, keep-last 1: a late joiner gets the active table
  Estimate,         // rate estimates (safescad-adapt): reliable, transient-local, keep-last 1, so a
                    // late reader (dashboard, log) gets the newest estimate at once
};

const char* profile_name(QosProfile p) noexcept;

/// Tunables of a profile; all durations in wall-clock ns.
struct QosSettings {
  int64_t deadline_ns = 0;                // 0: none. Reader: period after which the writer counts as silent
  int64_t lease_ns = 1'000'000'000;       // liveliness lease; a dead writer is noticed after this
  bool manual_liveliness = false;         // manual-by-topic: a hung writer thread counts as dead
  int32_t depth = 0;                      // 0: the profile's default depth
  int64_t max_blocking_ns = 100'000'000;  // longest a reliable write may block on a full history
  bool keep_all = false;                  // reliable profiles: keep every unacknowledged sample (no
                                          // overwrite under loss); writes then block when the history
                                          // is full, for at most max_blocking_ns (counted: topic_health.hpp)
};

/// Rejects zero/negative leases, negative deadlines, absurd depths; names the field.
Result<void> validate(const QosSettings& s);

/// What a profile means, as plain data (for logs and tests).
struct QosDescription {
  bool reliable;
  bool transient_local;
  bool keep_all;
  int32_t depth;
  int64_t deadline_ns;  // 0: infinite
  bool manual_liveliness;
  int64_t lease_ns;
  int64_t max_blocking_ns;
};
QosDescription describe(QosProfile p, const QosSettings& s) noexcept;
std::string to_string(const QosDescription& d);

class Qos {
 public:
  Qos(QosProfile p, const QosSettings& s);
  const dds_qos_t* get() const noexcept { return q_.get(); }

 private:
  struct Deleter {
    void operator()(dds_qos_t* q) const noexcept { dds_delete_qos(q); }
  };
  std::unique_ptr<dds_qos_t, Deleter> q_;
};

}  // namespace safescad::dds
