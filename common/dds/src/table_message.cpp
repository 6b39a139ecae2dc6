#include "safescad/table_message.hpp"

#include <stdexcept>

namespace safescad {

namespace {
constexpr size_t kMaxSignatureBytes = 128;  // sequence<octet, 128> in idl/safescad.idl
}

void to_message(const ControllerTable& t, std::string_view vehicle, const msg::Stamp& stamp, TableMessage& out,
                std::span<const unsigned char> signature, std::string_view key_id) {
  if (signature.size() > kMaxSignatureBytes)
    throw std::length_error("table signature of " + std::to_string(signature.size()) + " bytes exceeds the " +
                            std::to_string(kMaxSignatureBytes) + "-byte IDL bound");
  out.storage = t.options;
  out.signature_storage.assign(signature.begin(), signature.end());
  out.m = msg::ControllerTable{};
  copy_bounded(out.m.vehicle_id, vehicle);
  out.m.stamp = stamp;
  copy_bounded(out.m.table_id, t.id);
  out.m.version = t.version;
  out.m.levels = static_cast<uint8_t>(t.dims.levels);
  out.m.alerts = static_cast<uint8_t>(t.dims.alerts);
  out.m.speeds = static_cast<uint8_t>(t.dims.speeds);
  out.m.options._length = static_cast<uint32_t>(out.storage.size());
  out.m.options._maximum = static_cast<uint32_t>(out.storage.size());
  out.m.options._buffer = out.storage.empty() ? nullptr : out.storage.data();
  out.m.options._release = false;
  out.m.nuisance = t.objectives ? t.objectives->nuisance : -1.0;
  out.m.progress = t.objectives ? t.objectives->progress : -1.0;
  out.m.risk = t.objectives ? t.objectives->risk : -1.0;
  copy_bounded(out.m.spec_id, t.spec_id);
  copy_bounded(out.m.sha256, t.sha256);
  out.m.signature._length = static_cast<uint32_t>(out.signature_storage.size());
  out.m.signature._maximum = static_cast<uint32_t>(out.signature_storage.size());
  out.m.signature._buffer = out.signature_storage.empty() ? nullptr : out.signature_storage.data();
  out.m.signature._release = false;
  copy_bounded(out.m.key_id, key_id);
}

Result<ControllerTable> from_message(const msg::ControllerTable& m) {
  if (m.options._length > 0 && m.options._buffer == nullptr)
    return make_error("ControllerTable message: options length " + std::to_string(m.options._length) +
                      " with no buffer");
  ControllerTable t;
  t.id = from_bounded(m.table_id);
  t.version = m.version;
  t.dims = Dimensions{m.levels, m.alerts, m.speeds};
  t.options.assign(m.options._buffer, m.options._buffer + m.options._length);
  if (m.nuisance >= 0 || m.progress >= 0 || m.risk >= 0) t.objectives = Objectives{m.nuisance, m.progress, m.risk};
  t.spec_id = from_bounded(m.spec_id);
  t.sha256 = from_bounded(m.sha256);
  return t;
}

Result<MessageSignature> signature_of(const msg::ControllerTable& m) {
  if (m.signature._length > 0 && m.signature._buffer == nullptr)
    return make_error("ControllerTable message: signature length " + std::to_string(m.signature._length) +
                      " with no buffer");
  MessageSignature s;
  s.bytes.assign(m.signature._buffer, m.signature._buffer + m.signature._length);
  s.key_id = from_bounded(m.key_id);
  return s;
}

}  // namespace safescad
