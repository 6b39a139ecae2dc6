// The one RAII layer over the Cyclone DDS C API. Nothing outside this header (and qos.hpp)
// touches a dds_entity_t. Every failing C call becomes a dds::Error (start-up: thrown) or a
// Result error (hot path: returned), both naming the call, the return code and the place.
#pragma once
#include <dds/dds.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <source_location>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "safescad/qos.hpp"
#include "safescad/result.hpp"

namespace safescad::dds {

/// std::source_location where the library has it; clang 14 with libstdc++ 12 (the fuzz
/// build, fuzz/) lacks the builtin libstdc++ needs, so there the same interface is built
/// from __builtin_FILE/__builtin_LINE, which both compilers evaluate at the call site.
#if defined(__cpp_lib_source_location)
using SourceLocation = std::source_location;
#else
class SourceLocation {
 public:
  static constexpr SourceLocation current(const char* file = __builtin_FILE(),
                                          unsigned line = __builtin_LINE()) noexcept {
    SourceLocation l;
    l.file_ = file;
    l.line_ = line;
    return l;
  }
  constexpr const char* file_name() const noexcept { return file_; }
  constexpr unsigned line() const noexcept { return line_; }

 private:
  const char* file_ = "";
  unsigned line_ = 0;
};
#endif

std::string describe_failure(dds_return_t rc, const char* call, const SourceLocation& where);

/// Cyclone configuration for all stages on one unit: loopback only, no multicast,
/// unicast discovery to 127.0.0.1, loss recovery tuned for the loop. Generated at build
/// time from deploy/cyclonedds/loopback.xml (comments and the XML prolog stripped), so
/// the launcher, the tests and the shipped file cannot drift apart.
extern const char* const kLoopbackConfig;

class Error : public std::runtime_error {
 public:
  Error(dds_return_t rc, const char* call, const SourceLocation& where)
      : std::runtime_error(describe_failure(rc, call, where)), rc_(rc) {}
  dds_return_t code() const noexcept { return rc_; }

 private:
  dds_return_t rc_;
};

/// Throws dds::Error when rc < 0; returns rc otherwise. For start-up paths.
inline dds_return_t check(dds_return_t rc, const char* call, const SourceLocation& where = SourceLocation::current()) {
  if (rc < 0) throw Error(rc, call, where);
  return rc;
}

class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t h) noexcept : h_(h) {}
  ~Entity() { reset(); }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& o) noexcept : h_(std::exchange(o.h_, 0)) {}
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) {
      reset();
      h_ = std::exchange(o.h_, 0);
    }
    return *this;
  }
  bool valid() const noexcept { return h_ > 0; }
  dds_entity_t handle() const noexcept { return h_; }

 protected:
  void reset() noexcept {
    if (h_ > 0) dds_delete(h_);
    h_ = 0;
  }
  dds_entity_t h_ = 0;
};

class Participant : public Entity {
 public:
  /// Uses CYCLONEDDS_URI (if set) for the configuration, as Cyclone does.
  explicit Participant(uint32_t domain_id);
  uint32_t domain_id() const noexcept { return domain_; }

 private:
  uint32_t domain_;
};

/// Specialised per message type in topics.hpp: descriptor, topic name, profile and a
/// pre-write consistency check (the C API crashes on some malformed samples).
template <class T>
struct TopicTraits;

template <class T>
class Topic : public Entity {
 public:
  explicit Topic(const Participant& pp, const char* name = TopicTraits<T>::name)
      : Entity(check(dds_create_topic(pp.handle(), TopicTraits<T>::descriptor(), name, nullptr, nullptr),
                     "dds_create_topic")),
        name_(name) {}
  const std::string& name() const noexcept { return name_; }

 private:
  std::string name_;
};

template <class T>
class Writer : public Entity {
 public:
  Writer(const Participant& pp, const Topic<T>& topic, const Qos& qos)
      : Entity(check(dds_create_writer(pp.handle(), topic.handle(), qos.get(), nullptr), "dds_create_writer")) {
    check(dds_set_status_mask(h_, DDS_PUBLICATION_MATCHED_STATUS), "dds_set_status_mask");
  }

  /// Writes one sample. Rejects samples the C API would crash on; a TIMEOUT (full
  /// reliable history) is returned as an error, never blocks beyond the QoS max-blocking-time.
  Result<void> write(const T& sample) noexcept {
    if (const char* bad = TopicTraits<T>::check(sample)) return make_error(std::string("refusing to write: ") + bad);
    const dds_return_t rc = dds_write(h_, &sample);
    timed_out_ = rc == DDS_RETCODE_TIMEOUT;
    if (rc < 0) return make_error(describe_failure(rc, "dds_write", SourceLocation::current()));
    return {};
  }
  /// Whether the last write() waited the whole max-blocking-time and gave up.
  bool last_write_timed_out() const noexcept { return timed_out_; }

  void assert_liveliness() { check(dds_assert_liveliness(h_), "dds_assert_liveliness"); }

  uint32_t matched_readers() const {
    dds_publication_matched_status_t st{};
    check(dds_get_publication_matched_status(h_, &st), "dds_get_publication_matched_status");
    return st.current_count;
  }

 private:
  bool timed_out_ = false;
};

/// What the middleware reported about a reader since the last call.
struct ReaderEvents {
  uint32_t deadline_missed = 0;     // new deadline misses
  uint32_t liveliness_changes = 0;  // writers that became alive or not alive
  int32_t writers_alive = 0;        // current alive writers
  uint32_t samples_lost = 0;        // middleware-detected loss (not all loss is seen here)
  uint32_t matched = 0;             // current matched writers
};

/// A data-available listener on one reader: `fn` runs on the middleware's receive thread each
/// time samples arrive (it takes them itself). While it is set, Cyclone hands DATA_AVAILABLE to
/// the listener instead of raising the status, so a waitset the reader is attached to wakes
/// only for its other statuses. Removing it (reset, or the destructor) waits for a callback
/// in progress; never remove it from inside its own callback, and never create or delete an
/// entity inside one (deleting a reader there hung the callback for good, seen here). Deleting
/// any reader waits for the callbacks in progress too, so never delete one while holding a lock
/// that a callback takes (StageLoop::retire does it outside its lock).
class DataListener {
 public:
  DataListener() = default;
  /// fn must not throw (it runs inside the C library).
  DataListener(const Entity& reader, std::function<void()> fn);
  ~DataListener() { reset(); }
  DataListener(const DataListener&) = delete;
  DataListener& operator=(const DataListener&) = delete;
  void reset() noexcept;

 private:
  dds_entity_t reader_ = 0;
  std::unique_ptr<std::function<void()>> fn_;
};

template <class T>
class Reader : public Entity {
 public:
  Reader(const Participant& pp, const Topic<T>& topic, const Qos& qos)
      : Entity(check(dds_create_reader(pp.handle(), topic.handle(), qos.get(), nullptr), "dds_create_reader")) {
    check(dds_set_status_mask(h_, DDS_DATA_AVAILABLE_STATUS | DDS_REQUESTED_DEADLINE_MISSED_STATUS |
                                      DDS_LIVELINESS_CHANGED_STATUS | DDS_SAMPLE_LOST_STATUS |
                                      DDS_SUBSCRIPTION_MATCHED_STATUS),
          "dds_set_status_mask");
  }

  /// Takes every available valid sample; fn(const T&, const dds_sample_info_t&) is called
  /// while the sample is on loan (copy what you keep). Returns the number taken.
  template <class Fn>
  Result<size_t> take_each(Fn&& fn) noexcept {
    size_t total = 0;
    for (;;) {
      void* ptrs[kBatch] = {};
      dds_sample_info_t infos[kBatch];
      const dds_return_t n = dds_take(h_, ptrs, infos, kBatch, kBatch);
      if (n < 0) return make_error(describe_failure(n, "dds_take", SourceLocation::current()));
      for (int i = 0; i < n; ++i)
        if (infos[i].valid_data) {
          fn(*static_cast<const T*>(ptrs[i]), infos[i]);
          ++total;
        }
      if (n > 0) dds_return_loan(h_, ptrs, n);
      if (n < static_cast<dds_return_t>(kBatch)) return total;
    }
  }

  /// A stable id of the sample's writer: its GUID, hashed. Unlike the publication handle
  /// it survives the writer being lost and rediscovered (a link cut longer than the
  /// discovery lease), so sequence gaps across such a cut are still counted; a restarted
  /// writer has a new GUID. Falls back to the handle when the match is already gone.
  uint64_t writer_id(const dds_sample_info_t& info) {
    auto it = writer_ids_.find(info.publication_handle);
    if (it != writer_ids_.end()) return it->second;
    uint64_t id = info.publication_handle;
    if (dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(h_, info.publication_handle)) {
      id = 1469598103934665603ull;  // FNV-1a over the 16 GUID bytes
      for (unsigned char b : ep->key.v) id = (id ^ b) * 1099511628211ull;
      dds_builtintopic_free_endpoint(ep);
    }
    writer_ids_.emplace(info.publication_handle, id);
    return id;
  }

  /// Reads and resets the communication statuses.
  ReaderEvents take_events() {
    ReaderEvents ev;
    dds_requested_deadline_missed_status_t dl{};
    check(dds_get_requested_deadline_missed_status(h_, &dl), "dds_get_requested_deadline_missed_status");
    ev.deadline_missed = dl.total_count_change;
    dds_liveliness_changed_status_t lv{};
    check(dds_get_liveliness_changed_status(h_, &lv), "dds_get_liveliness_changed_status");
    ev.liveliness_changes =
        static_cast<uint32_t>(std::abs(lv.alive_count_change) + std::abs(lv.not_alive_count_change));
    ev.writers_alive = static_cast<int32_t>(lv.alive_count);
    dds_sample_lost_status_t sl{};
    check(dds_get_sample_lost_status(h_, &sl), "dds_get_sample_lost_status");
    ev.samples_lost = sl.total_count_change;
    dds_subscription_matched_status_t sm{};
    check(dds_get_subscription_matched_status(h_, &sm), "dds_get_subscription_matched_status");
    ev.matched = sm.current_count;
    return ev;
  }

 private:
  static constexpr size_t kBatch = 32;
  std::unordered_map<dds_instance_handle_t, uint64_t> writer_ids_;
};

class GuardCondition : public Entity {
 public:
  explicit GuardCondition(const Participant& pp);
  void trigger() noexcept { dds_set_guardcondition(h_, true); }
  void clear() noexcept { dds_set_guardcondition(h_, false); }
};

/// Waits on readers and guard conditions; each attached entity carries a tag.
class WaitSet : public Entity {
 public:
  explicit WaitSet(const Participant& pp);
  void attach(const Entity& e, intptr_t tag);
  /// Returns the tags of triggered entities; empty on timeout. timeout_ns < 0: forever.
  std::vector<intptr_t> wait(int64_t timeout_ns);
};

}  // namespace safescad::dds
