// Strict configuration reading: one TOML file per process, every key documented and
// known; an unknown key, a wrong type or an out-of-range value is a start-up error that
// names the file, the key and the value.
#pragma once
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace toml {
inline namespace v3 {
class table;
}
}  // namespace toml

namespace safescad {

/// Configuration files are ASCII (a leading UTF-8 byte-order mark is allowed). Debian 12's
/// toml++ 3.3 reaches undefined behaviour on some non-ASCII input (an "unreachable" branch
/// of its Unicode tables, upstream issue 295, found by fuzz/), so such text is refused
/// before it is parsed. Returns "" when `text` is acceptable, else "line L, column C: ...".
std::string non_ascii_problem(std::string_view text);
/// `text` without a leading UTF-8 byte-order mark.
std::string_view strip_bom(std::string_view text);

/// Parses TOML text the one way configuration-like files are parsed (a process's
/// configuration, a synthesis spec): ASCII only (non_ascii_problem), a leading byte-order
/// mark skipped, a toml++ parse error as "SOURCE:LINE:COLUMN: description". Returns "" and
/// sets `out`, else the message ("SOURCE: ..." or "SOURCE:L:C: ..."), which the caller
/// prefixes with the file's kind and throws as its own error type.
std::string parse_toml_text(std::string_view text, const std::string& source, toml::table& out);

/// Configuration, security, table, spec and model files are regular files of bounded size.
/// Anything else (a device such as /dev/zero, a FIFO, a directory, a file over max_bytes)
/// would hang or exhaust memory at start-up if read: returns why `path` must not be read
/// ("" when it may be).
std::string unreadable_reason(const std::string& path, std::uintmax_t max_bytes = 4u << 20);

class ConfigReader {
 public:
  /// Loads `path`; an empty path gives an empty configuration (all defaults).
  static ConfigReader from_file(const std::string& path);
  static ConfigReader from_string(std::string_view text, std::string source);
  ~ConfigReader();
  ConfigReader(ConfigReader&&) noexcept;
  ConfigReader& operator=(ConfigReader&&) noexcept;

  // Each get() leaves `out` untouched when the key is absent.
  void get(std::string_view key, bool& out);
  void get(std::string_view key, int& out, std::optional<int> min = {}, std::optional<int> max = {});
  void get(std::string_view key, double& out, std::optional<double> min = {}, std::optional<double> max = {});
  void get(std::string_view key, std::string& out);
  void get(std::string_view key, std::vector<std::string>& out);
  void get(std::string_view key, std::vector<double>& out);
  void get(std::string_view key, std::vector<int>& out);

  /// A sub-table; absent gives an empty section. Its keys are checked by its own finish().
  ConfigReader section(std::string_view key);
  /// Throws StartupError listing keys that no get()/section() asked for.
  void finish() const;
  /// "file.toml" or "file.toml [section]" for messages.
  const std::string& where() const noexcept { return where_; }

 private:
  ConfigReader(std::shared_ptr<toml::table> root, const toml::table* t, std::string where);
  [[noreturn]] void fail(std::string_view key, const std::string& what) const;
  std::shared_ptr<toml::table> root_;
  const toml::table* t_ = nullptr;
  std::string where_;
  std::set<std::string, std::less<>> used_;
};

}  // namespace safescad
