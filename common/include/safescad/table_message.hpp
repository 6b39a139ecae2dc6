// Conversion between the ControllerTable artefact and its DDS message. The message's
// options sequence points into storage owned by TableMessage, so the C API never sees a
// length without a buffer.
#pragma once
#include <string_view>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/topics.hpp"

namespace safescad {

struct TableMessage {
  msg::ControllerTable m{};
  std::vector<uint16_t> storage;
  TableMessage() = default;
  TableMessage(const TableMessage&) = delete;
  TableMessage& operator=(const TableMessage&) = delete;
};

/// Fills out (which must not move afterwards: m points into storage).
void to_message(const ControllerTable& t, std::string_view vehicle, const msg::Stamp& stamp, TableMessage& out);
/// Copies a received message into an artefact; validate() it before use.
Result<ControllerTable> from_message(const msg::ControllerTable& m);

}  // namespace safescad
