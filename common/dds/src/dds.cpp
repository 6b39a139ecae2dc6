#include "safescad/dds.hpp"

#include <string>

#include <spdlog/spdlog.h>

#include "safescad/dds_config.hpp"

namespace safescad::dds {

std::string describe_failure(dds_return_t rc, const char* call, const SourceLocation& where) {
  std::string file = where.file_name();
  if (const auto slash = file.find_last_of('/'); slash != std::string::npos) file = file.substr(slash + 1);
  return std::string(call) + " failed: " + dds_strretcode(rc) + " (" + std::to_string(rc) + ") at " + file + ":" +
         std::to_string(where.line());
}

namespace {
// Every participant checks the effective Cyclone configuration first: a malformed one
// fails here with the file, line and problem (Cyclone's own errors are hard to read),
// and the configuration in force is logged once per process.
uint32_t checked_domain(uint32_t domain_id) {
  auto c = ddsconfig::check_environment(ddsconfig::CheckOptions{.domain = domain_id});
  if (!c) throw StartupError("DDS configuration: " + c.error().message);
  static bool logged = false;
  if (!logged) spdlog::info("{}", c->describe());
  logged = true;
  return domain_id;
}
}  // namespace

Participant::Participant(uint32_t domain_id)
    : Entity(check(dds_create_participant(checked_domain(domain_id), nullptr, nullptr), "dds_create_participant")),
      domain_(domain_id) {}

GuardCondition::GuardCondition(const Participant& pp)
    : Entity(check(dds_create_guardcondition(pp.handle()), "dds_create_guardcondition")) {}

namespace {
void on_data_available(dds_entity_t, void* arg) { (*static_cast<std::function<void()>*>(arg))(); }
}  // namespace

DataListener::DataListener(const Entity& reader, std::function<void()> fn)
    : reader_(reader.handle()), fn_(std::make_unique<std::function<void()>>(std::move(fn))) {
  dds_listener_t* l = dds_create_listener(fn_.get());
  if (!l) throw Error(DDS_RETCODE_OUT_OF_RESOURCES, "dds_create_listener", SourceLocation::current());
  dds_lset_data_available(l, &on_data_available);
  const dds_return_t rc = dds_set_listener(reader_, l);
  dds_delete_listener(l);  // dds_set_listener copies it
  check(rc, "dds_set_listener");
}

void DataListener::reset() noexcept {
  // Waits for a callback in progress (Cyclone's set_listener does), so fn_ outlives it.
  if (reader_ > 0) (void)dds_set_listener(reader_, nullptr);
  reader_ = 0;
  fn_.reset();
}

WaitSet::WaitSet(const Participant& pp) : Entity(check(dds_create_waitset(pp.handle()), "dds_create_waitset")) {}

void WaitSet::attach(const Entity& e, intptr_t tag) {
  check(dds_waitset_attach(h_, e.handle(), static_cast<dds_attach_t>(tag)), "dds_waitset_attach");
}

std::vector<intptr_t> WaitSet::wait(int64_t timeout_ns) {
  dds_attach_t xs[16];
  const dds_duration_t t = timeout_ns < 0 ? DDS_INFINITY : static_cast<dds_duration_t>(timeout_ns);
  const dds_return_t n = check(dds_waitset_wait(h_, xs, 16, t), "dds_waitset_wait");
  std::vector<intptr_t> out;
  for (int i = 0; i < n && i < 16; ++i) out.push_back(static_cast<intptr_t>(xs[i]));
  return out;
}

}  // namespace safescad::dds
