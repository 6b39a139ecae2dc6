// Controller-table signatures: the synthesiser (or operator) signs a table's canonical
// content (safescad::canonical_content: dimensions, id, version, options) with its
// private key, and the planner verifies the signature with the matching public key
// before it loads or hot-swaps the table, so a table cannot be injected even where DDS
// Security is off. OpenSSL EVP; keys are PEM files; Ed25519 (preferred) and ECDSA
// P-256 (SHA-256) are accepted.
//
// Detached signature file `<table>.sig` (text, one "key: value" per line, in this order):
//   safescad-table-signature: 1
//   algorithm: ed25519 | ecdsa-p256-sha256
//   table-id: <id>
//   table-version: <version>
//   sha256: <hex digest of the canonical content, as in the table>
//   key-id: <first 16 hex digits of the SHA-256 of the public key (DER SubjectPublicKeyInfo)>
//   signature: <base64 of the raw signature over the canonical content>
#pragma once
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/result.hpp"

namespace safescad::signing {

struct TableSignature {
  std::string algorithm;  // "ed25519" or "ecdsa-p256-sha256"
  std::string table_id;
  uint32_t table_version = 0;
  std::string sha256;  // of canonical_content(table)
  std::string key_id;  // identifies the public key that verifies it
  std::vector<unsigned char> signature;
};

/// `<table_path>.sig`
std::string signature_path(const std::string& table_path);

/// Signs canonical_content(t) with the PEM private key in key_path.
Result<TableSignature> sign(const ControllerTable& t, const std::string& key_path);
/// Checks that sig belongs to t (id, version, digest), that it was made by the key in
/// public_key_path (key id) and that the signature verifies. Every failure says which.
Result<void> verify(const ControllerTable& t, const TableSignature& sig, const std::string& public_key_path);
/// Raw form for transports that carry only the signature bytes (e.g. a DDS field).
Result<void> verify_bytes(const ControllerTable& t, const std::vector<unsigned char>& signature,
                          const std::string& public_key_path);

std::string to_text(const TableSignature& s);
/// Parses the detached file format; `source` names the file in errors.
Result<TableSignature> parse(std::string_view text, std::string_view source);
Result<TableSignature> load(const std::string& sig_path);
/// Writes atomically (temporary file + rename).
Result<void> save(const TableSignature& s, const std::string& sig_path);
/// Loads `table_path` and `<table_path>.sig` and verifies them: the planner's start-up check.
Result<ControllerTable> load_verified_table(const std::string& table_path, const std::string& public_key_path);

/// A signature received with a table (the ControllerTable message's signature and key_id
/// fields): refuses an unsigned table, one that names another key, and one whose
/// signature does not verify with public_key_path; on success returns the full detached
/// signature, so the receiver can persist it beside the table.
Result<TableSignature> verify_received(const ControllerTable& t, const std::vector<unsigned char>& signature,
                                       const std::string& claimed_key_id, const std::string& public_key_path);

/// Key id of a PEM public key file (what `key-id` must equal).
Result<std::string> key_id_of(const std::string& public_key_path);

}  // namespace safescad::signing
