// Conversion between the ControllerTable artefact and its DDS message. The message's
// options sequence points into storage owned by TableMessage, so the C API never sees a
// length without a buffer.
#pragma once
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/topics.hpp"

namespace safescad {

struct TableMessage {
  msg::ControllerTable m{};
  std::vector<uint16_t> storage;
  std::vector<unsigned char> signature_storage;
  TableMessage() = default;
  TableMessage(const TableMessage&) = delete;
  TableMessage& operator=(const TableMessage&) = delete;
};

/// The signature a table message carries (empty bytes: unsigned).
struct MessageSignature {
  std::vector<unsigned char> bytes;
  std::string key_id;
};

/// Fills out (which must not move afterwards: m points into its storage). `signature`
/// may be empty (an unsigned table); at most 128 bytes (the IDL bound).
void to_message(const ControllerTable& t, std::string_view vehicle, const msg::Stamp& stamp, TableMessage& out,
                std::span<const unsigned char> signature = {}, std::string_view key_id = {});
/// Copies a received message into an artefact; validate() it before use.
Result<ControllerTable> from_message(const msg::ControllerTable& m);
/// The message's signature field, checked for a consistent length and buffer.
Result<MessageSignature> signature_of(const msg::ControllerTable& m);

}  // namespace safescad
