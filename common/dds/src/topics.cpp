#include "safescad/topics.hpp"

#include <cstring>
#include <type_traits>

#include "safescad/clock.hpp"

namespace safescad {

const char* level_name(Level l) noexcept {
  switch (l) {
    case Level::Attentive:
      return "A";
    case Level::Semi:
      return "S";
    case Level::Inattentive:
      return "I";
    case Level::Unknown:
      return "unknown";
  }
  return "?";
}

Result<Level> parse_level(std::string_view s) {
  if (s == "A" || s == "attentive") return Level::Attentive;
  if (s == "S" || s == "semi" || s == "semi-attentive") return Level::Semi;
  if (s == "I" || s == "inattentive") return Level::Inattentive;
  if (s == "U" || s == "unknown") return Level::Unknown;
  return make_error("unknown attentiveness level '" + std::string(s) + "' (expected A, S, I or U)");
}

msg::Stamp Stamper::next(int64_t sim_ns, int64_t origin_wall_ns) noexcept {
  msg::Stamp s{};
  s.seq = ++seq_;
  s.sim_ns = sim_ns;
  s.wall_ns = wall_now_ns();
  s.origin_wall_ns = origin_wall_ns ? origin_wall_ns : s.wall_ns;
  return s;
}

namespace dds {
namespace {
template <size_t N>
bool terminated(const char (&s)[N]) noexcept {
  return strnlen(s, N) < N;
}
// An enum field of a sample is read as its underlying integer: a malformed sample can hold
// any value, and loading one outside the enumerators' range as the enum type is undefined
// (UBSan: Topics.PreWriteChecksCatchMalformedSamples), so a compiler may fold the range
// check away.
template <class E>
std::underlying_type_t<E> raw(const E& e) noexcept {
  std::underlying_type_t<E> v;
  std::memcpy(&v, &e, sizeof v);
  return v;
}
template <class E>
bool in_range(const E& e, E lo, E hi) noexcept {
  using U = std::underlying_type_t<E>;
  return raw(e) >= static_cast<U>(lo) && raw(e) <= static_cast<U>(hi);
}
bool level_ok(const safescad_msg_Level& l) noexcept {
  return in_range(l, safescad_msg_LEVEL_ATTENTIVE, safescad_msg_LEVEL_UNKNOWN);
}
}  // namespace

const char* TopicTraits<msg::SensorSample>::check(const msg::SensorSample& s) noexcept {
  if (!terminated(s.vehicle_id)) return "SensorSample.vehicle_id not terminated";
  if (s.truth_valid && !level_ok(s.true_level)) return "SensorSample.true_level out of range";
  return nullptr;
}
const char* TopicTraits<msg::Attentiveness>::check(const msg::Attentiveness& s) noexcept {
  if (!terminated(s.vehicle_id) || !terminated(s.analyser) || !terminated(s.model_version))
    return "Attentiveness string not terminated";
  if (!level_ok(s.level)) return "Attentiveness.level out of range";
  return nullptr;
}
const char* TopicTraits<msg::Plan>::check(const msg::Plan& s) noexcept {
  if (!terminated(s.vehicle_id) || !terminated(s.table_id)) return "Plan string not terminated";
  if (!level_ok(s.level)) return "Plan.level out of range";
  if (raw(s.wake) > static_cast<std::underlying_type_t<safescad_msg_Wake>>(safescad_msg_WAKE_STOP))
    return "Plan.wake out of range";
  return nullptr;
}
const char* TopicTraits<msg::ActuatorCommand>::check(const msg::ActuatorCommand& s) noexcept {
  if (!terminated(s.vehicle_id)) return "ActuatorCommand.vehicle_id not terminated";
  if (raw(s.optical) > static_cast<std::underlying_type_t<safescad_msg_Optical>>(safescad_msg_OPTICAL_TAKEOVER))
    return "ActuatorCommand.optical out of range";
  if (!(s.speed_setpoint_kmh >= 0.0f && s.speed_setpoint_kmh <= 300.0f))
    return "ActuatorCommand.speed_setpoint_kmh out of range";
  return nullptr;
}
const char* TopicTraits<msg::ControllerTable>::check(const msg::ControllerTable& s) noexcept {
  if (!terminated(s.vehicle_id) || !terminated(s.table_id) || !terminated(s.spec_id) || !terminated(s.sha256) ||
      !terminated(s.key_id))
    return "ControllerTable string not terminated";
  if (s.signature._length > 0 && s.signature._buffer == nullptr)
    return "ControllerTable.signature has a length but no buffer";
  if (s.signature._length > 128) return "ControllerTable.signature longer than its bound 128";
  if (s.options._length > 0 && s.options._buffer == nullptr)
    return "ControllerTable.options has a length but no buffer";
  if (s.options._length > 4096) return "ControllerTable.options longer than its bound 4096";
  return nullptr;
}
const char* TopicTraits<msg::RateEstimate>::check(const msg::RateEstimate& s) noexcept {
  if (!terminated(s.vehicle_id) || !terminated(s.spec_id) || !terminated(s.reference_id) || !terminated(s.table_id))
    return "RateEstimate string not terminated";
  if (s.cells._length > 0 && s.cells._buffer == nullptr) return "RateEstimate.cells has a length but no buffer";
  if (s.cells._length > 256) return "RateEstimate.cells longer than its bound 256";
  for (uint32_t i = 0; i < s.cells._length; ++i)
    if (s.cells._buffer[i].speed < -1) return "RateEstimate.cells[].speed below -1";
  return nullptr;
}
}  // namespace dds

}  // namespace safescad
