#include "safescad/table_trust.hpp"

#include <filesystem>

#include "safescad/table_message.hpp"

namespace safescad {

TableTrust::TableTrust(std::string public_key) : key_(std::move(public_key)) {
  key_description_ = "none (table signatures not checked)";
  if (key_.empty()) return;
  auto id = signing::key_id_of(key_);
  if (!id) throw StartupError("table_public_key: " + id.error().message);
  key_description_ = *id;
}

Result<ControllerTable> TableTrust::load(const std::string& path) const {
  return key_.empty() ? load_table_file(path) : signing::load_verified_table(path, key_);
}

Result<TableTrust::Trusted> TableTrust::receive(const msg::ControllerTable& m) const {
  auto t = from_message(m);
  if (!t) return t.error();
  auto sig = verify(*t, m);
  if (!sig) return sig.error();
  return Trusted{std::move(*t), std::move(*sig)};
}

Result<std::optional<signing::TableSignature>> TableTrust::verify(const ControllerTable& t,
                                                                  const msg::ControllerTable& m) const {
  if (key_.empty()) return std::optional<signing::TableSignature>{};
  auto carried = signature_of(m);
  if (!carried) return carried.error();
  auto v = signing::verify_received(t, carried->bytes, carried->key_id, key_);
  if (!v) return v.error();
  return std::optional<signing::TableSignature>(std::move(*v));
}

std::string TableTrust::persisted_path(const std::string& state_dir) { return state_dir + "/active-table.json"; }

Result<void> TableTrust::persist(const std::string& state_dir, const Trusted& t) const {
  const std::string p = persisted_path(state_dir);
  Result<void> saved = t.signature ? signing::save(*t.signature, signing::signature_path(p)) : Result<void>{};
  if (saved) saved = save_table_file(t.table, p);
  return saved;
}

std::optional<Result<ControllerTable>> TableTrust::resume(const std::string& state_dir) const {
  const std::string p = persisted_path(state_dir);
  if (!std::filesystem::exists(p)) return std::nullopt;
  return load(p);
}

}  // namespace safescad
