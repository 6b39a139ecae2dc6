// Which controller tables a process believes: the one policy of the planner and of the
// adaptation process. With a public key configured, every table loaded from a file or
// received on the ControllerTable topic must carry a signature of that key (the built-in
// default is part of the binary and needs none); without one, tables are taken unsigned.
// A table swapped in at run time is persisted with its signature in a state directory
// and resumed from there after a restart, when it still verifies and is newer.
#pragma once
#include <optional>
#include <string>

#include "safescad/controller_table.hpp"
#include "safescad/result.hpp"
#include "safescad/table_signature.hpp"
#include "safescad/topics.hpp"

namespace safescad {

class TableTrust {
 public:
  /// public_key: a PEM public key file, or empty (signatures not checked). A key whose id
  /// cannot be read throws StartupError naming table_public_key.
  explicit TableTrust(std::string public_key);
  bool checks_signatures() const noexcept { return !key_.empty(); }
  const std::string& public_key() const noexcept { return key_; }
  /// The key id, or a sentence saying that signatures are not checked (for the logs).
  const std::string& key_description() const noexcept { return key_description_; }

  /// A table file (and `<file>.sig`, verified, when signatures are checked).
  Result<ControllerTable> load(const std::string& path) const;
  /// A table with the signature it came with (when signatures are checked).
  struct Trusted {
    ControllerTable table;
    std::optional<signing::TableSignature> signature;
  };
  /// A received message: converted, and its carried signature verified when signatures are
  /// checked; the signature is checked before anything else about the table is believed.
  /// The table is not validated against dimensions here (the receiver knows them).
  Result<Trusted> receive(const msg::ControllerTable& m) const;
  /// The signature check of receive() alone, for a table already converted from m: the
  /// verified signature, nullopt when signatures are not checked.
  Result<std::optional<signing::TableSignature>> verify(const ControllerTable& t, const msg::ControllerTable& m) const;

  /// `<state_dir>/active-table.json`
  static std::string persisted_path(const std::string& state_dir);
  /// Persists a swapped-in table (and its signature, first: a crash between the two leaves
  /// a pair that does not verify, which resume() refuses, never a table trusted without
  /// its signature).
  Result<void> persist(const std::string& state_dir, const Trusted& t) const;
  /// The persisted table, if there is one: an error when it does not load or verify (the
  /// caller logs it and keeps its configured table), nullopt when there is none.
  std::optional<Result<ControllerTable>> resume(const std::string& state_dir) const;

 private:
  std::string key_;
  std::string key_description_;
};

}  // namespace safescad
