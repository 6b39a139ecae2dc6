#include "safescad/config.hpp"

#include <toml++/toml.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "safescad/result.hpp"

namespace safescad {

ConfigReader::ConfigReader(std::shared_ptr<toml::table> root, const toml::table* t, std::string where)
    : root_(std::move(root)), t_(t), where_(std::move(where)) {}
ConfigReader::~ConfigReader() = default;
ConfigReader::ConfigReader(ConfigReader&&) noexcept = default;
ConfigReader& ConfigReader::operator=(ConfigReader&&) noexcept = default;

std::string_view strip_bom(std::string_view text) {
  return text.substr(0, 3) == "\xEF\xBB\xBF" ? text.substr(3) : text;
}

std::string non_ascii_problem(std::string_view text) {
  text = strip_bom(text);
  size_t line = 1, col = 1;
  for (const char ch : text) {
    const auto b = static_cast<unsigned char>(ch);
    if (b >= 0x80) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02X", b);
      return "line " + std::to_string(line) + ", column " + std::to_string(col) + ": non-ASCII byte " + hex +
             " (configuration files must be ASCII)";
    }
    if (ch == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return "";
}

std::string unreadable_reason(const std::string& path, std::uintmax_t max_bytes) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec) return ec.message();
  if (!std::filesystem::exists(st)) return "file not found";
  if (!std::filesystem::is_regular_file(st)) return "not a regular file";
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return ec.message();
  if (size > max_bytes) return "larger than " + std::to_string(max_bytes >> 20) + " MiB";
  return "";
}

std::string parse_toml_text(std::string_view text, const std::string& source, toml::table& out) {
  if (const std::string why = non_ascii_problem(text); !why.empty()) return source + ": " + why;
  text = strip_bom(text);
  try {
    out = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream o;
    o << source << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
    return o.str();
  }
  return "";
}

ConfigReader ConfigReader::from_string(std::string_view text, std::string source) {
  auto root = std::make_shared<toml::table>();
  if (const std::string why = parse_toml_text(text, source, *root); !why.empty())
    throw StartupError("configuration " + why);
  const toml::table* t = root.get();
  return ConfigReader(std::move(root), t, std::move(source));
}

ConfigReader ConfigReader::from_file(const std::string& path) {
  if (path.empty()) return from_string("", "<built-in defaults>");
  // Read here rather than by toml::parse_file, so the text is checked before toml++ sees
  // it and a device, FIFO or huge file is refused instead of hanging the start-up.
  if (const std::string why = unreadable_reason(path); !why.empty())
    throw StartupError("configuration " + path + ": " + why);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw StartupError("configuration " + path + ": cannot open: " + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  return from_string(text.str(), path);
}

void ConfigReader::fail(std::string_view key, const std::string& what) const {
  throw StartupError("configuration " + where_ + ": key '" + std::string(key) + "': " + what);
}

namespace {
// The value as written in the file, for error messages. Arrays and tables are written here,
// not by toml++'s formatter: its line-width estimate casts log10 of a number below 1 to an
// unsigned type (undefined behaviour; `key = [0.03, 0.1]` where a number belongs, found by
// fuzz.analyse_config).
std::string text_of(const toml::node& n, size_t budget) {
  if (const toml::array* a = n.as_array()) {
    std::string s = "[";
    for (size_t i = 0; i < a->size() && s.size() < budget; ++i) s += (i ? ", " : "") + text_of(*a->get(i), budget);
    return s + "]";
  }
  if (n.is_table()) return "a table";
  if (const auto d = n.as_floating_point()) {  // the shortest text that reads back as the value
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, d->get());
    return std::string(b, r.ptr);
  }
  std::ostringstream o;
  n.visit([&](const auto& v) { o << v; });
  return o.str();
}

// Shortened to 60 characters.
std::string shown(const toml::node& n) {
  std::string s = text_of(n, 60);
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return "got " + s;
}
}  // namespace

void ConfigReader::get(std::string_view key, bool& out) {
  used_.emplace(key);
  const toml::node* n = t_ ? t_->get(key) : nullptr;
  if (!n) return;
  if (auto v = n->value<bool>(); v && n->is_boolean())
    out = *v;
  else
    fail(key, std::string("expected true or false, ") + shown(*n));
}

void ConfigReader::get(std::string_view key, int& out, std::optional<int> min, std::optional<int> max) {
  used_.emplace(key);
  const toml::node* n = t_ ? t_->get(key) : nullptr;
  if (!n) return;
  if (!n->is_integer()) fail(key, std::string("expected an integer, ") + shown(*n));
  const int64_t v = *n->value<int64_t>();
  if ((min && v < *min) || (max && v > *max))
    fail(key, std::to_string(v) + " is out of range [" + (min ? std::to_string(*min) : "") + ", " +
                  (max ? std::to_string(*max) : "") + "]");
  out = static_cast<int>(v);
}

void ConfigReader::get(std::string_view key, double& out, std::optional<double> min, std::optional<double> max) {
  used_.emplace(key);
  const toml::node* n = t_ ? t_->get(key) : nullptr;
  if (!n) return;
  if (!n->is_number()) fail(key, std::string("expected a number, ") + shown(*n));
  const double v = *n->value<double>();
  if (!std::isfinite(v)) fail(key, "must be finite");
  if ((min && v < *min) || (max && v > *max)) {
    std::ostringstream o;
    o << v << " is out of range [" << (min ? std::to_string(*min) : "") << ", " << (max ? std::to_string(*max) : "")
      << "]";
    fail(key, o.str());
  }
  out = v;
}

void ConfigReader::get(std::string_view key, std::string& out) {
  used_.emplace(key);
  const toml::node* n = t_ ? t_->get(key) : nullptr;
  if (!n) return;
  if (!n->is_string()) fail(key, std::string("expected a string, ") + shown(*n));
  out = *n->value<std::string>();
}

namespace {
template <class T, class Check>
void get_array(const toml::table* t, std::string_view key, std::vector<T>& out, Check&& ok,
               const std::function<void(const std::string&)>& fail) {
  const toml::node* n = t ? t->get(key) : nullptr;
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a) fail("expected an array");
  std::vector<T> v;
  for (size_t i = 0; i < a->size(); ++i) {
    const toml::node& e = *a->get(i);
    if (!ok(e)) fail("element " + std::to_string(i) + " has the wrong type");
    v.push_back(*e.value<T>());
  }
  out = std::move(v);
}
}  // namespace

void ConfigReader::get(std::string_view key, std::vector<std::string>& out) {
  used_.emplace(key);
  get_array<std::string>(
      t_, key, out, [](const toml::node& e) { return e.is_string(); }, [&](const std::string& w) { fail(key, w); });
}
void ConfigReader::get(std::string_view key, std::vector<double>& out) {
  used_.emplace(key);
  get_array<double>(
      t_, key, out, [](const toml::node& e) { return e.is_number(); }, [&](const std::string& w) { fail(key, w); });
}
void ConfigReader::get(std::string_view key, std::vector<int>& out) {
  used_.emplace(key);
  get_array<int>(
      t_, key, out, [](const toml::node& e) { return e.is_integer(); }, [&](const std::string& w) { fail(key, w); });
}

ConfigReader ConfigReader::section(std::string_view key) {
  used_.emplace(key);
  const toml::node* n = t_ ? t_->get(key) : nullptr;
  if (n && !n->is_table()) fail(key, "expected a table ([" + std::string(key) + "])");
  return ConfigReader(root_, n ? n->as_table() : nullptr, where_ + " [" + std::string(key) + "]");
}

void ConfigReader::finish() const {
  if (!t_) return;
  std::string unknown;
  for (const auto& [k, v] : *t_)
    if (!used_.count(k.str())) unknown += (unknown.empty() ? "'" : ", '") + std::string(k.str()) + "'";
  if (!unknown.empty()) throw StartupError("configuration " + where_ + ": unknown key(s) " + unknown);
}

}  // namespace safescad
