// Controller tables: the immutable, versioned artefact that the synthesiser produces and
// the planner runs. A table maps (level, current alert/speed combination) to the next
// combination, for every level except the attentive one (which always resets).
//
// Encoding (reference/default-instance.md): index(a, v) = (a1 2^(m-1) + ... + am) * q + v;
// options are level-major: level 1 (S) combinations 0..C-1, then level 2 (I), ...
// File format: JSON, documented in docs/controller-table.md.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/result.hpp"

namespace safescad {

struct Dimensions {
  int levels = 3;  // n (level 0 is attentive)
  int alerts = 2;  // m
  int speeds = 2;  // q
  int combinations() const noexcept { return (1 << alerts) * speeds; }
  int option_count() const noexcept { return (levels - 1) * combinations(); }
  bool operator==(const Dimensions&) const = default;
};

Result<void> validate_dimensions(const Dimensions& d);

/// index(a, v); alert_bits holds a1 as its most significant of m bits.
constexpr int combination_index(uint32_t alert_bits, int speed, const Dimensions& d) noexcept {
  return static_cast<int>(alert_bits) * d.speeds + speed;
}
constexpr uint32_t combination_alerts(int index, const Dimensions& d) noexcept {
  return static_cast<uint32_t>(index / d.speeds);
}
constexpr int combination_speed(int index, const Dimensions& d) noexcept { return index % d.speeds; }
/// Whether alert i (0-based: 0 is a1) is on in alert_bits.
constexpr bool alert_on(uint32_t alert_bits, int i, const Dimensions& d) noexcept {
  return (alert_bits >> (d.alerts - 1 - i)) & 1u;
}

struct Objectives {
  double nuisance = 0;
  double progress = 0;
  double risk = 0;
};

struct ControllerTable {
  std::string id;
  uint32_t version = 0;
  Dimensions dims;
  std::vector<uint16_t> options;  // option_count() entries
  std::optional<Objectives> objectives;
  std::string spec_id;
  std::string sha256;  // of canonical_content(); filled by seal()

  /// Next combination for a non-attentive level (1..n-1) from the current combination.
  int next(int level, int combination) const noexcept {
    return options[static_cast<size_t>((level - 1) * dims.combinations() + combination)];
  }
};

/// The bytes the digest covers: dimensions, id, version and options (objectives and
/// spec id are descriptive and not covered).
std::string canonical_content(const ControllerTable& t);
std::string sha256_hex(std::string_view bytes);
/// Sets t.sha256 from the content.
void seal(ControllerTable& t);

/// Structural checks: dimensions, option count and range, id length, digest present and
/// matching. Every failure names the field and value.
Result<void> validate(const ControllerTable& t);
/// validate() plus: dimensions equal `expected`.
Result<void> validate_for(const ControllerTable& t, const Dimensions& expected);

/// Parses the JSON file format. `source` names the file in errors. A file without a
/// "sha256" member is sealed on load (hand-written tables); one with it must match.
Result<ControllerTable> parse_table_json(std::string_view text, std::string_view source);
std::string to_json_text(const ControllerTable& t);
Result<ControllerTable> load_table_file(const std::string& path);
/// Writes atomically (temporary file + rename), so a reader never sees half a table.
Result<void> save_table_file(const ControllerTable& t, const std::string& path);

/// The built-in table shipped with the default instance: deploy/controllers/default.json
/// (the synthesiser's knee point, docs/synthesis.md), compiled in.
ControllerTable default_table();

}  // namespace safescad
