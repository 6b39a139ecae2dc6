// Internal to the synth library: the strict reader of spec and perception files (TOML and
// JSON values as Numbers, key checks, errors naming the file and key) and the small writing
// helpers that spec.cpp and perception.cpp share. Not installed, not for other components.
#pragma once
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include "safescad/synth/spec.hpp"

namespace safescad::synth::detail {

/// The shortest decimal text that reads back to `v` exactly.
inline std::string shortest(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

/// Bit string a1..am of an alert set ("-" when m = 0).
inline std::string alert_key(int bits, int m) {
  if (m == 0) return "-";
  std::string s;
  for (int i = m - 1; i >= 0; --i) s += ((bits >> i) & 1) ? '1' : '0';
  return s;
}

/// Reads the values of one spec or perception file; every error is a SpecError
/// "<kind> <source>: key '<key>': <what>".
class Reader {
 public:
  explicit Reader(std::string source, std::string kind = "spec") : source_(std::move(source)), kind_(std::move(kind)) {}
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw SpecError(kind_ + " " + source_ + ": key '" + key + "': " + what);
  }
  [[noreturn]] void fail_top(const std::string& what) const { throw SpecError(kind_ + " " + source_ + ": " + what); }
  const std::string& source() const noexcept { return source_; }

  static std::string describe(const toml::node& n) {
    std::ostringstream o;
    if (n.is_string())
      o << '"' << *n.value<std::string>() << '"';
    else if (n.is_array())
      o << "an array";
    else if (n.is_table())
      o << "a table";
    else
      n.visit([&](auto&& x) { o << x; });
    return o.str();
  }

  /// A rate or reward: TOML integer/float, or a string "p/q" or "p" of decimal numbers.
  Number number(const toml::node& n, const std::string& key, bool positive) const {
    Number out;
    if (n.is_integer()) {
      out.value = static_cast<double>(*n.value<int64_t>());
      out.text = std::to_string(*n.value<int64_t>());
    } else if (n.is_floating_point()) {
      out.value = *n.value<double>();
      out.text = shortest(out.value);
    } else if (n.is_string()) {
      out = fraction(*n.value<std::string>(), key);
    } else {
      fail(key, "expected a number or a fraction string like \"1/900\", got " + describe(n));
    }
    check_number(out, key, positive);
    return out;
  }
  /// "p/q" or "p" of plain decimal numbers.
  Number fraction(const std::string& s, const std::string& key) const {
    Number out;
    out.text = s;
    const auto slash = s.find('/');
    auto parse = [&](std::string_view part) {
      double v = 0;
      const bool plain = !part.empty() && part.find_first_not_of("0123456789.eE+-") == std::string_view::npos;
      auto r = std::from_chars(part.data(), part.data() + part.size(), v);
      if (!plain || r.ec != std::errc() || r.ptr != part.data() + part.size())
        fail(key, "\"" + s + "\" is not a number or a fraction \"p/q\"");
      return v;
    };
    if (slash == std::string::npos) {
      out.value = parse(s);
    } else {
      const double p = parse(std::string_view(s).substr(0, slash));
      const double q = parse(std::string_view(s).substr(slash + 1));
      if (q == 0) fail(key, "\"" + s + "\" divides by zero");
      out.value = p / q;
    }
    return out;
  }
  void check_number(const Number& out, const std::string& key, bool positive) const {
    if (!std::isfinite(out.value)) fail(key, out.text + " is not finite");
    if (out.value < 0) fail(key, out.text + " is negative (must be >= 0)");
    if (positive && out.value <= 0) fail(key, out.text + " must be > 0");
  }
  /// The same for a JSON value.
  Number number(const nlohmann::json& n, const std::string& key) const {
    Number out;
    if (n.is_number_integer()) {
      out.value = static_cast<double>(n.get<int64_t>());
      out.text = std::to_string(n.get<int64_t>());
    } else if (n.is_number()) {
      out.value = n.get<double>();
      out.text = shortest(out.value);
    } else if (n.is_string()) {
      out = fraction(n.get<std::string>(), key);
    } else {
      fail(key, "expected a number or a fraction string like \"1/900\", got " + n.dump());
    }
    check_number(out, key, false);
    return out;
  }

  void check_keys(const toml::table& t, const std::set<std::string>& known, const std::string& where) const {
    for (const auto& [k, v] : t) {
      if (!known.count(std::string(k.str()))) {
        std::string list;
        for (const auto& s : known) {
          if (!list.empty()) list += ", ";
          list += s;
        }
        fail((where.empty() ? "" : where + ".") + std::string(k.str()), "unknown key (expected one of: " + list + ")");
      }
    }
  }
  const toml::node& need(const toml::table& t, const std::string& key, const std::string& full) const {
    const toml::node* n = t.get(key);
    if (!n) fail(full, "missing");
    return *n;
  }
  const toml::table& table(const toml::table& t, const std::string& key, const std::string& full) const {
    const toml::node& n = need(t, key, full);
    if (!n.is_table()) fail(full, "expected a table, got " + describe(n));
    return *n.as_table();
  }
  std::string string(const toml::table& t, const std::string& key, const std::string& full, bool required) const {
    const toml::node* n = t.get(key);
    if (!n) {
      if (required) fail(full, "missing");
      return {};
    }
    if (!n->is_string()) fail(full, "expected a string, got " + describe(*n));
    return *n->value<std::string>();
  }
  std::vector<std::string> names(const toml::table& t, const std::string& key, const std::string& full, size_t min,
                                 size_t max) const {
    const toml::node& n = need(t, key, full);
    const toml::array* a = n.as_array();
    if (!a) fail(full, "expected an array of names, got " + describe(n));
    if (a->size() < min || a->size() > max)
      fail(full, "has " + std::to_string(a->size()) + " names, must have " + std::to_string(min) + ".." +
                     std::to_string(max));
    std::vector<std::string> out;
    std::set<std::string> seen;
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::node& e = *a->get(i);
      const std::string k = full + "[" + std::to_string(i) + "]";
      if (!e.is_string()) fail(k, "expected a name string, got " + describe(e));
      std::string s = *e.value<std::string>();
      if (s.empty() ||
          s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_") != std::string::npos ||
          std::isdigit(static_cast<unsigned char>(s[0])))
        fail(k, "\"" + s + "\" is not a name (letters, digits, '_', not starting with a digit)");
      if (!seen.insert(s).second) fail(k, "\"" + s + "\" appears twice");
      out.push_back(std::move(s));
    }
    return out;
  }
  /// A value per speed: either one number (all speeds) or an array of exactly q numbers.
  std::vector<Number> per_speed(const toml::node& n, const std::string& key, int q, bool scalar_ok) const {
    std::vector<Number> out;
    if (const toml::array* a = n.as_array()) {
      if (static_cast<int>(a->size()) != q)
        fail(key,
             "has " + std::to_string(a->size()) + " entries, expected one per speed (q = " + std::to_string(q) + ")");
      for (size_t i = 0; i < a->size(); ++i)
        out.push_back(number(*a->get(i), key + "[" + std::to_string(i) + "]", false));
    } else {
      if (!scalar_ok)
        fail(key, "expected an array of " + std::to_string(q) + " numbers (one per speed), got " + describe(n));
      const Number v = number(n, key, false);
      out.assign(static_cast<size_t>(q), v);
    }
    return out;
  }

 private:
  std::string source_, kind_;
};

// A TOML basic string: quotes, backslashes and control characters escaped.
inline std::string toml_quoted(const std::string& t) {
  std::string r = "\"";
  for (const char ch : t) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      r += '\\';
      r += ch;
    } else if (ch == '\n') {
      r += "\\n";
    } else if (ch == '\t') {
      r += "\\t";
    } else if (u < 0x20 || u == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", u);
      r += buf;
    } else {
      r += ch;
    }
  }
  return r + "\"";
}

/// ["A", "S", "I"] for messages.
inline std::string join_names(const std::vector<std::string>& v) {
  std::string r = "[";
  for (size_t i = 0; i < v.size(); ++i) r += (i ? ", \"" : "\"") + v[i] + "\"";
  return r + "]";
}

/// A Number as a TOML value: plain numbers bare, fractions as strings.
inline std::string toml_number(const Number& x) {
  if (x.text.find('/') != std::string::npos) return "\"" + x.text + "\"";
  return x.text.empty() ? shortest(x.value) : x.text;
}

/// The [perception] table of a spec (perception.cpp).
Perception perception_from_toml(const toml::table& t, const Reader& r, const Spec& s);
/// Writes that table back (perception.cpp; spec_to_toml's [perception] part).
void write_perception_toml(std::ostream& o, const Perception& p, const Spec& s);

}  // namespace safescad::synth::detail
