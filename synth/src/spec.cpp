#include "safescad/synth/spec.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include "safescad/config.hpp"

#ifndef SAFESCAD_SOURCE_DIR
#define SAFESCAD_SOURCE_DIR "."
#endif

namespace safescad::synth {

namespace {

constexpr const char* kFormat = "safescad-synth-spec";
constexpr int kFormatVersion = 1;

std::string shortest(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

/// Bit string a1..am of an alert set ("-" when m = 0).
std::string alert_key(int bits, int m) {
  if (m == 0) return "-";
  std::string s;
  for (int i = m - 1; i >= 0; --i) s += ((bits >> i) & 1) ? '1' : '0';
  return s;
}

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
std::string toml_quoted(const std::string& t) {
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

// Every speed's step fraction written the same (then written as one number).
bool step_fraction_uniform(const Perception& p) {
  for (const Number& x : p.step_fraction)
    if (x.value != p.step_fraction[0].value || x.text != p.step_fraction[0].text) return false;
  return true;
}

std::string join_names(const std::vector<std::string>& v) {
  std::string r = "[";
  for (size_t i = 0; i < v.size(); ++i) r += (i ? ", \"" : "\"") + v[i] + "\"";
  return r + "]";
}

// The [perception] table of a spec. Confusion: one n x n array of arrays per speed name
// (rows = true level, columns = reported level, in level order). redraw_rate: one number,
// one per true level, or a table per speed name of either.
Perception perception_from_toml(const toml::table& t, const Reader& r, const Spec& s) {
  const int n = s.dims.levels, q = s.dims.speeds;
  r.check_keys(t, {"analyser", "description", "redraw_rate", "confusion", "on_change", "step_fraction"}, "perception");
  Perception p;
  p.analyser = r.string(t, "analyser", "perception.analyser", false);
  p.description = r.string(t, "description", "perception.description", false);
  const std::string on_change = r.string(t, "on_change", "perception.on_change", false);
  if (!on_change.empty() && on_change != "redraw" && on_change != "hold" && on_change != "step")
    r.fail("perception.on_change", "\"" + on_change + "\" is none of \"redraw\", \"hold\", \"step\"");
  p.hold_on_change = on_change == "hold" || on_change == "step";
  p.step_on_change = on_change == "step";
  const toml::table& c = r.table(t, "confusion", "perception.confusion");
  r.check_keys(c, std::set<std::string>(s.speed_names.begin(), s.speed_names.end()), "perception.confusion");
  p.confusion.resize(static_cast<size_t>(n * n * q));
  for (int v = 0; v < q; ++v) {
    const std::string key = "perception.confusion." + s.speed_names[static_cast<size_t>(v)];
    const toml::node& m = r.need(c, s.speed_names[static_cast<size_t>(v)], key);
    const toml::array* rows = m.as_array();
    if (!rows || static_cast<int>(rows->size()) != n)
      r.fail(key, "expected an array of " + std::to_string(n) + " rows (one per true level " +
                      join_names(s.level_names) + "), got " +
                      (rows ? std::to_string(rows->size()) + " rows" : Reader::describe(m)));
    for (int l = 0; l < n; ++l) {
      const std::string rk = key + "[" + std::to_string(l) + "]";
      const toml::array* row = rows->get(static_cast<size_t>(l))->as_array();
      if (!row || static_cast<int>(row->size()) != n)
        r.fail(rk, "row of true level " + s.level_names[static_cast<size_t>(l)] + ": expected " + std::to_string(n) +
                       " probabilities (one per reported level), got " +
                       (row ? std::to_string(row->size()) : Reader::describe(*rows->get(static_cast<size_t>(l)))));
      for (int j = 0; j < n; ++j)
        p.confusion[static_cast<size_t>((v * n + l) * n + j)] =
            r.number(*row->get(static_cast<size_t>(j)), rk + "[" + std::to_string(j) + "]", false);
    }
  }
  p.redraw.resize(static_cast<size_t>(n * q));
  auto per_level = [&](const toml::node& node, const std::string& key, int v) {
    if (const toml::array* a = node.as_array()) {
      if (static_cast<int>(a->size()) != n)
        r.fail(key, "has " + std::to_string(a->size()) +
                        " entries, expected one per true level (n = " + std::to_string(n) + ")");
      for (int l = 0; l < n; ++l)
        p.redraw[static_cast<size_t>(v * n + l)] =
            r.number(*a->get(static_cast<size_t>(l)), key + "[" + std::to_string(l) + "]", false);
    } else {
      const Number x = r.number(node, key, false);
      for (int l = 0; l < n; ++l) p.redraw[static_cast<size_t>(v * n + l)] = x;
    }
  };
  const toml::node& rd = r.need(t, "redraw_rate", "perception.redraw_rate");
  if (const toml::table* per_speed = rd.as_table()) {
    r.check_keys(*per_speed, std::set<std::string>(s.speed_names.begin(), s.speed_names.end()),
                 "perception.redraw_rate");
    for (int v = 0; v < q; ++v) {
      const std::string key = "perception.redraw_rate." + s.speed_names[static_cast<size_t>(v)];
      per_level(r.need(*per_speed, s.speed_names[static_cast<size_t>(v)], key), key, v);
    }
  } else {
    for (int v = 0; v < q; ++v) per_level(rd, "perception.redraw_rate", v);
  }
  // step_fraction: one number or a table per speed name (validate_perception checks the
  // rest: only with on_change = "step").
  if (const toml::node* sf = t.get("step_fraction")) {
    auto fraction = [&](const toml::node& node, const std::string& key) {
      const Number x = r.number(node, key, false);
      if (x.value > 1)
        r.fail(
            key,
            x.text + " is not a probability in [0, 1] (the share of multi-level catch-ups made one level at a time)");
      return x;
    };
    p.step_fraction.resize(static_cast<size_t>(q));
    if (const toml::table* per_speed = sf->as_table()) {
      r.check_keys(*per_speed, std::set<std::string>(s.speed_names.begin(), s.speed_names.end()),
                   "perception.step_fraction");
      for (int v = 0; v < q; ++v) {
        const std::string key = "perception.step_fraction." + s.speed_names[static_cast<size_t>(v)];
        p.step_fraction[static_cast<size_t>(v)] =
            fraction(r.need(*per_speed, s.speed_names[static_cast<size_t>(v)], key), key);
      }
    } else {
      const Number x = fraction(*sf, "perception.step_fraction");
      p.step_fraction.assign(static_cast<size_t>(q), x);
    }
  }
  return p;
}

}  // namespace

bool Perception::identity(int n) const noexcept {
  for (size_t i = 0; i < confusion.size(); ++i) {
    const int l = static_cast<int>(i / static_cast<size_t>(n)) % n, r = static_cast<int>(i % static_cast<size_t>(n));
    if (confusion[i].value != (l == r ? 1.0 : 0.0)) return false;
  }
  return true;
}

void validate_perception(const Perception& p, const Spec& s, const std::string& source) {
  auto fail = [&](const std::string& key, const std::string& what) {
    throw SpecError("spec " + (source.empty() ? std::string("<in code>") : source) + ": key '" + key + "': " + what);
  };
  const int n = s.dims.levels, q = s.dims.speeds;
  if (p.confusion.size() != static_cast<size_t>(n * n * q))
    fail("perception.confusion", "has " + std::to_string(p.confusion.size()) + " entries, expected n*n*q = " +
                                     std::to_string(n * n * q) + " (an n x n matrix per speed)");
  if (p.redraw.size() != static_cast<size_t>(n * q))
    fail("perception.redraw_rate",
         "has " + std::to_string(p.redraw.size()) + " entries, expected n*q = " + std::to_string(n * q));
  if (!p.step_fraction.empty()) {
    if (!p.step_on_change)
      fail("perception.step_fraction", std::string("is only valid with on_change = \"step\" (on_change is \"") +
                                           (p.hold_on_change ? "hold" : "redraw") + "\")");
    if (p.step_fraction.size() != static_cast<size_t>(q))
      fail("perception.step_fraction", "has " + std::to_string(p.step_fraction.size()) +
                                           " entries, expected one per speed (q = " + std::to_string(q) + ")");
    for (int v = 0; v < q; ++v) {
      const Number& x = p.step_fraction[static_cast<size_t>(v)];
      if (!std::isfinite(x.value) || x.value < 0 || x.value > 1)
        fail("perception.step_fraction." + (s.speed_names.size() == static_cast<size_t>(q)
                                                ? s.speed_names[static_cast<size_t>(v)]
                                                : std::to_string(v)),
             (x.text.empty() ? shortest(x.value) : x.text) + " is not a probability in [0, 1]");
    }
  }
  for (int v = 0; v < q; ++v) {
    const std::string speed =
        s.speed_names.size() == static_cast<size_t>(q) ? s.speed_names[static_cast<size_t>(v)] : std::to_string(v);
    for (int l = 0; l < n; ++l) {
      const std::string rk = "perception.confusion." + speed + "[" + std::to_string(l) + "]";
      double sum = 0;
      for (int j = 0; j < n; ++j) {
        const Number& x = p.confusion[static_cast<size_t>((v * n + l) * n + j)];
        if (!std::isfinite(x.value) || x.value < 0 || x.value > 1)
          fail(rk + "[" + std::to_string(j) + "]", x.text + " is not a probability in [0, 1]");
        sum += x.value;
      }
      if (!(std::abs(sum - 1.0) <= kConfusionRowTolerance)) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.12g", sum);
        fail(rk, "row of true level " +
                     (static_cast<size_t>(l) < s.level_names.size() ? s.level_names[static_cast<size_t>(l)]
                                                                    : std::to_string(l)) +
                     " sums to " + buf + ", must be 1 within 1e-9 (P(reported | true) over all reported levels)");
      }
      const Number& k = p.redraw[static_cast<size_t>(v * n + l)];
      if (p.hold_on_change && std::isfinite(k.value) && !(k.value > 0))
        fail("perception.redraw_rate." + speed + "[" + std::to_string(l) + "]",
             k.text + ": with on_change = \"" + (p.step_on_change ? "step" : "hold") +
                 "\" every redraw rate must be > 0 (it is the rate at which the report catches up)");
      if (!std::isfinite(k.value) || k.value < 0)
        fail("perception.redraw_rate." + speed + "[" + std::to_string(l) + "]",
             k.text + " (true level " +
                 (static_cast<size_t>(l) < s.level_names.size() ? s.level_names[static_cast<size_t>(l)]
                                                                : std::to_string(l)) +
                 ") must be a finite rate >= 0");
    }
  }
}

Perception identity_perception(const Spec& s, double redraw_rate) {
  const int n = s.dims.levels, q = s.dims.speeds;
  Perception p;
  p.analyser = "identity";
  p.description = "perfect perception written as a perception model";
  for (int v = 0; v < q; ++v)
    for (int l = 0; l < n; ++l)
      for (int r = 0; r < n; ++r) p.confusion.push_back(l == r ? Number{1, "1"} : Number{0, "0"});
  p.redraw.assign(static_cast<size_t>(n * q), Number{redraw_rate, shortest(redraw_rate)});
  return p;
}

Perception perception_from_counts(const std::vector<std::vector<std::vector<uint64_t>>>& counts, const Spec& s,
                                  double redraw_rate, const std::string& analyser) {
  const int n = s.dims.levels, q = s.dims.speeds;
  auto fail = [](const std::string& key, const std::string& what) {
    throw SpecError("perception counts: key '" + key + "': " + what);
  };
  if (static_cast<int>(counts.size()) != q)
    fail("counts",
         "has " + std::to_string(counts.size()) + " matrices, expected one per speed (q = " + std::to_string(q) + ")");
  if (!std::isfinite(redraw_rate) || redraw_rate < 0)
    fail("redraw_rate", shortest(redraw_rate) + " must be a finite rate >= 0");
  Perception p;
  p.analyser = analyser;
  std::string empty;
  for (int v = 0; v < q; ++v) {
    const auto& m = counts[static_cast<size_t>(v)];
    const std::string key = "counts[" + std::to_string(v) + "]";
    if (static_cast<int>(m.size()) != n)
      fail(key,
           "has " + std::to_string(m.size()) + " rows, expected one per true level (n = " + std::to_string(n) + ")");
    for (int l = 0; l < n; ++l) {
      const auto& row = m[static_cast<size_t>(l)];
      const std::string rk = key + "[" + std::to_string(l) + "]";
      if (static_cast<int>(row.size()) != n && static_cast<int>(row.size()) != n + 1)
        fail(rk, "has " + std::to_string(row.size()) + " columns, expected n = " + std::to_string(n) +
                     " reported levels or n + 1 (with UNKNOWN)");
      std::vector<uint64_t> c(row.begin(), row.begin() + n);
      if (static_cast<int>(row.size()) == n + 1) c[static_cast<size_t>(n - 1)] += row[static_cast<size_t>(n)];
      uint64_t total = 0;
      for (uint64_t x : c) total += x;
      if (total == 0) {
        empty += (empty.empty() ? "" : ", ") + s.level_names[static_cast<size_t>(l)] + " at " +
                 s.speed_names[static_cast<size_t>(v)];
        for (int x = 0; x < n; ++x) p.confusion.push_back(x == l ? Number{1, "1"} : Number{0, "0"});
        continue;
      }
      for (uint64_t x : c)
        p.confusion.push_back(Number{static_cast<double>(x) / static_cast<double>(total),
                                     x == 0 ? std::string("0") : std::to_string(x) + "/" + std::to_string(total)});
    }
  }
  p.redraw.assign(static_cast<size_t>(n * q), Number{redraw_rate, shortest(redraw_rate)});
  p.description = "from counts (UNKNOWN read as " + s.level_names.back() + ")" +
                  (empty.empty() ? std::string() : "; rows without observations taken as perfect: " + empty);
  validate_perception(p, s, "counts");
  return p;
}

namespace {
// safescad-validate's counts file (validate/src/confusion.cpp, docs/validation.md).
Perception perception_from_validate_json(const nlohmann::json& j, const Reader& r, const Spec& s,
                                         std::optional<double> redraw) {
  const int n = s.dims.levels, q = s.dims.speeds;
  if (j["format_version"] != 1) r.fail("format_version", "must be 1, got " + j["format_version"].dump());
  if (j.contains("true_levels") && j["true_levels"] != nlohmann::json(s.level_names))
    r.fail("true_levels",
           j["true_levels"].dump() + " differ from the spec's " + join_names(s.level_names) + " (spec '" + s.id + "')");
  if (!j.contains("speeds") || j["speeds"] != q)
    r.fail("speeds", (j.contains("speeds") ? j["speeds"].dump() : std::string("missing")) +
                         ": the spec has q = " + std::to_string(q) + " speeds");
  if (!j.contains("matrices") || !j["matrices"].is_array() || static_cast<int>(j["matrices"].size()) != q)
    r.fail("matrices", "expected an array of " + std::to_string(q) + " entries (one per speed)");
  if (!redraw) {
    if (!j.contains("redraw_rate"))
      r.fail("redraw_rate", "missing: a counts file carries no redraw rate; give one (--redraw-rate)");
    redraw = r.number(j["redraw_rate"], "redraw_rate").value;
  }
  std::vector<std::vector<std::vector<uint64_t>>> counts(static_cast<size_t>(q));
  for (int v = 0; v < q; ++v) {
    const std::string key = "matrices[" + std::to_string(v) + "].counts";
    const nlohmann::json& m = j["matrices"][static_cast<size_t>(v)];
    if (!m.is_object() || !m.contains("counts") || !m["counts"].is_array() || static_cast<int>(m["counts"].size()) != n)
      r.fail(key, "expected " + std::to_string(n) + " rows (one per true level " + join_names(s.level_names) + ")");
    for (int l = 0; l < n; ++l) {
      const nlohmann::json& row = m["counts"][static_cast<size_t>(l)];
      const std::string rk = key + "[" + std::to_string(l) + "]";
      if (!row.is_array() || (static_cast<int>(row.size()) != n && static_cast<int>(row.size()) != n + 1))
        r.fail(rk, "expected " + std::to_string(n) + " or " + std::to_string(n + 1) +
                       " counts (reported levels, then UNKNOWN), got " + row.dump());
      std::vector<uint64_t> c;
      for (size_t x = 0; x < row.size(); ++x) {
        if (!row[x].is_number_unsigned()) r.fail(rk + "[" + std::to_string(x) + "]", row[x].dump() + " is not a count");
        c.push_back(row[x].get<uint64_t>());
      }
      counts[static_cast<size_t>(v)].push_back(std::move(c));
    }
  }
  std::string analyser;
  if (j.contains("analyser") && j["analyser"].is_string()) analyser = j["analyser"].get<std::string>();
  try {
    Perception p = perception_from_counts(counts, s, *redraw, analyser);
    p.description = "safescad-validate counts " + r.source() + ", " + p.description;
    return p;
  } catch (const SpecError& e) {
    r.fail_top(e.what());
  }
}
}  // namespace

Perception parse_perception_json(std::string_view text, const std::string& source, const Spec& s,
                                 std::optional<double> redraw) {
  const Reader r(source, "perception");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    r.fail_top(std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) r.fail_top("expected a JSON object, got " + std::string(j.type_name()));
  if (j.contains("format") && j["format"] == "safescad-confusion")
    return perception_from_validate_json(j, r, s, redraw);
  const std::set<std::string> known = {"format",    "format_version", "analyser",   "description",
                                       "levels",    "speeds",         "confusion",  "redraw_rate",
                                       "on_change", "step_fraction",  "measurement"};
  for (const auto& [k, v] : j.items())
    if (!known.count(k)) {
      std::string list;
      for (const auto& x : known) list += (list.empty() ? "" : ", ") + x;
      r.fail(k, "unknown key (expected one of: " + list + ")");
    }
  auto need = [&](const char* k) -> const nlohmann::json& {
    if (!j.contains(k)) r.fail(k, "missing");
    return j.at(k);
  };
  if (need("format") != "safescad-perception")
    r.fail("format", "must be \"safescad-perception\", got " + j["format"].dump());
  if (need("format_version") != 1) r.fail("format_version", "must be 1, got " + j["format_version"].dump());
  auto text_of = [&](const char* k) -> std::string {
    if (!j.contains(k)) return {};
    if (!j[k].is_string()) r.fail(k, "expected a string, got " + j[k].dump());
    return j[k].get<std::string>();
  };
  Perception p;
  p.analyser = text_of("analyser");
  p.description = text_of("description");
  const std::string on_change = text_of("on_change");
  if (!on_change.empty() && on_change != "redraw" && on_change != "hold" && on_change != "step")
    r.fail("on_change", "\"" + on_change + "\" is none of \"redraw\", \"hold\", \"step\"");
  p.hold_on_change = on_change == "hold" || on_change == "step";
  p.step_on_change = on_change == "step";
  if (j.contains("measurement") && !j["measurement"].is_object())
    r.fail("measurement", "expected an object (provenance, not interpreted), got " + j["measurement"].dump());
  auto names = [&](const char* k, const std::vector<std::string>& want) {
    const nlohmann::json& a = need(k);
    std::vector<std::string> got;
    if (a.is_array())
      for (const auto& x : a) got.push_back(x.is_string() ? x.get<std::string>() : x.dump());
    if (!a.is_array() || got != want)
      r.fail(k, a.dump() + " differ from the spec's " + join_names(want) + " (spec '" + s.id + "')");
  };
  names("levels", s.level_names);
  names("speeds", s.speed_names);
  const int n = s.dims.levels, q = s.dims.speeds;
  const nlohmann::json& c = need("confusion");
  if (!c.is_object())
    r.fail("confusion", "expected an object keyed by speed name " + join_names(s.speed_names) + ", got " + c.dump());
  for (const auto& [k, v] : c.items())
    if (std::find(s.speed_names.begin(), s.speed_names.end(), k) == s.speed_names.end())
      r.fail("confusion." + k, "unknown speed (expected one of " + join_names(s.speed_names) + ")");
  p.confusion.resize(static_cast<size_t>(n * n * q));
  for (int v = 0; v < q; ++v) {
    const std::string& sp = s.speed_names[static_cast<size_t>(v)];
    const std::string key = "confusion." + sp;
    if (!c.contains(sp)) r.fail(key, "missing");
    const nlohmann::json& m = c.at(sp);
    if (!m.is_array() || static_cast<int>(m.size()) != n)
      r.fail(key, "expected an array of " + std::to_string(n) + " rows (one per true level " +
                      join_names(s.level_names) + ")");
    for (int l = 0; l < n; ++l) {
      const std::string rk = key + "[" + std::to_string(l) + "]";
      const nlohmann::json& row = m[static_cast<size_t>(l)];
      if (!row.is_array() || static_cast<int>(row.size()) != n)
        r.fail(rk, "row of true level " + s.level_names[static_cast<size_t>(l)] + ": expected " + std::to_string(n) +
                       " probabilities (one per reported level), got " + row.dump());
      for (int x = 0; x < n; ++x)
        p.confusion[static_cast<size_t>((v * n + l) * n + x)] =
            r.number(row[static_cast<size_t>(x)], rk + "[" + std::to_string(x) + "]");
    }
  }
  p.redraw.resize(static_cast<size_t>(n * q));
  auto per_level = [&](const nlohmann::json& node, const std::string& key, int v) {
    if (node.is_array()) {
      if (static_cast<int>(node.size()) != n)
        r.fail(key, "has " + std::to_string(node.size()) +
                        " entries, expected one per true level (n = " + std::to_string(n) + ")");
      for (int l = 0; l < n; ++l)
        p.redraw[static_cast<size_t>(v * n + l)] =
            r.number(node[static_cast<size_t>(l)], key + "[" + std::to_string(l) + "]");
    } else {
      const Number x = r.number(node, key);
      for (int l = 0; l < n; ++l) p.redraw[static_cast<size_t>(v * n + l)] = x;
    }
  };
  const nlohmann::json& rd = redraw && !j.contains("redraw_rate") ? nlohmann::json(0) : need("redraw_rate");
  if (rd.is_object()) {
    for (const auto& [k, v] : rd.items())
      if (std::find(s.speed_names.begin(), s.speed_names.end(), k) == s.speed_names.end())
        r.fail("redraw_rate." + k, "unknown speed (expected one of " + join_names(s.speed_names) + ")");
    for (int v = 0; v < q; ++v) {
      const std::string& sp = s.speed_names[static_cast<size_t>(v)];
      if (!rd.contains(sp)) r.fail("redraw_rate." + sp, "missing");
      per_level(rd.at(sp), "redraw_rate." + sp, v);
    }
  } else {
    for (int v = 0; v < q; ++v) per_level(rd, "redraw_rate", v);
  }
  if (redraw) p.redraw.assign(static_cast<size_t>(n * q), Number{*redraw, shortest(*redraw)});
  if (j.contains("step_fraction")) {
    auto fraction = [&](const nlohmann::json& node, const std::string& key) {
      const Number x = r.number(node, key);
      if (x.value > 1)
        r.fail(
            key,
            x.text + " is not a probability in [0, 1] (the share of multi-level catch-ups made one level at a time)");
      return x;
    };
    const nlohmann::json& sf = j["step_fraction"];
    p.step_fraction.resize(static_cast<size_t>(q));
    if (sf.is_object()) {
      for (const auto& [k, v] : sf.items())
        if (std::find(s.speed_names.begin(), s.speed_names.end(), k) == s.speed_names.end())
          r.fail("step_fraction." + k, "unknown speed (expected one of " + join_names(s.speed_names) + ")");
      for (int v = 0; v < q; ++v) {
        const std::string& sp = s.speed_names[static_cast<size_t>(v)];
        if (!sf.contains(sp)) r.fail("step_fraction." + sp, "missing");
        p.step_fraction[static_cast<size_t>(v)] = fraction(sf.at(sp), "step_fraction." + sp);
      }
    } else {
      p.step_fraction.assign(static_cast<size_t>(q), fraction(sf, "step_fraction"));
    }
  }
  try {
    validate_perception(p, s, source);
  } catch (const SpecError& e) {
    // Same message, but named as the perception file it came from.
    std::string m = e.what();
    if (m.rfind("spec ", 0) == 0) m = "perception " + m.substr(5);
    const auto at = m.find("key 'perception.");
    if (at != std::string::npos) m.erase(at + 5, 11);
    throw SpecError(m);
  }
  return p;
}

Perception load_perception_file(const std::string& path, const Spec& spec, std::optional<double> redraw_rate) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SpecError("perception " + path + ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_perception_json(ss.str(), path, spec, redraw_rate);
}

std::string perception_to_json(const Perception& p, const Spec& s) {
  const int n = s.dims.levels, q = s.dims.speeds;
  auto num = [](const Number& x) {
    return x.text.find('/') != std::string::npos ? nlohmann::json(x.text) : nlohmann::json(x.value);
  };
  nlohmann::ordered_json j;
  j["format"] = "safescad-perception";
  j["format_version"] = 1;
  if (!p.analyser.empty()) j["analyser"] = p.analyser;
  if (!p.description.empty()) j["description"] = p.description;
  if (p.hold_on_change) j["on_change"] = p.step_on_change ? "step" : "hold";
  if (!p.step_fraction.empty()) {
    if (step_fraction_uniform(p)) {
      j["step_fraction"] = num(p.step_fraction[0]);
    } else {
      for (int v = 0; v < q && static_cast<size_t>(v) < p.step_fraction.size(); ++v)
        j["step_fraction"][s.speed_names[static_cast<size_t>(v)]] = num(p.step_fraction[static_cast<size_t>(v)]);
    }
  }
  j["levels"] = s.level_names;
  j["speeds"] = s.speed_names;
  for (int v = 0; v < q; ++v) {
    nlohmann::json rows = nlohmann::json::array();
    for (int l = 0; l < n; ++l) {
      nlohmann::json row = nlohmann::json::array();
      for (int x = 0; x < n; ++x) row.push_back(num(p.confusion[static_cast<size_t>((v * n + l) * n + x)]));
      rows.push_back(row);
    }
    j["confusion"][s.speed_names[static_cast<size_t>(v)]] = rows;
  }
  for (int v = 0; v < q; ++v) {
    nlohmann::json rates = nlohmann::json::array();
    for (int l = 0; l < n; ++l) rates.push_back(num(p.redraw[static_cast<size_t>(v * n + l)]));
    j["redraw_rate"][s.speed_names[static_cast<size_t>(v)]] = rates;
  }
  return j.dump(2) + "\n";
}

std::string Spec::combination_name(int combination) const {
  const int a = combination / dims.speeds, v = combination % dims.speeds;
  return alert_key(a, dims.alerts) + "/" + speed_names[static_cast<size_t>(v)];
}

Number number(double value) { return Number{value, shortest(value)}; }

Spec parse_spec(std::string_view text, const std::string& source) {
  // ASCII only: Debian 12's toml++ 3.3 has undefined behaviour on some non-ASCII input.
  if (const std::string why = safescad::non_ascii_problem(text); !why.empty())
    throw SpecError("spec " + source + ": " + why);
  text = safescad::strip_bom(text);
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream o;
    o << "spec " << source << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
    throw SpecError(o.str());
  }
  Reader r(source);
  r.check_keys(root,
               {"format", "format_version", "id", "description", "journey_length", "planning_rate", "timer_rate",
                "dimensions", "driver", "rewards", "perception", "mrm"},
               "");
  Spec s;
  s.source = source;
  if (r.string(root, "format", "format", true) != kFormat)
    r.fail("format",
           "must be \"" + std::string(kFormat) + "\", got \"" + r.string(root, "format", "format", true) + "\"");
  {
    const toml::node& n = r.need(root, "format_version", "format_version");
    if (!n.is_integer() || *n.value<int64_t>() != kFormatVersion)
      r.fail("format_version", "must be " + std::to_string(kFormatVersion) + ", got " + Reader::describe(n));
  }
  s.id = r.string(root, "id", "id", true);
  if (s.id.empty() || s.id.size() > 64) r.fail("id", "must be 1..64 characters, got \"" + s.id + "\"");
  s.description = r.string(root, "description", "description", false);
  s.journey_length = r.number(r.need(root, "journey_length", "journey_length"), "journey_length", true);
  s.planning_rate = r.number(r.need(root, "planning_rate", "planning_rate"), "planning_rate", true);
  s.timer_rate = r.number(r.need(root, "timer_rate", "timer_rate"), "timer_rate", true);

  const toml::table& dims = r.table(root, "dimensions", "dimensions");
  r.check_keys(dims, {"levels", "alerts", "speeds"}, "dimensions");
  s.level_names = r.names(dims, "levels", "dimensions.levels", 2, 8);
  s.alert_names = r.names(dims, "alerts", "dimensions.alerts", 0, 6);
  s.speed_names = r.names(dims, "speeds", "dimensions.speeds", 1, 8);
  s.dims = Dimensions{static_cast<int>(s.level_names.size()), static_cast<int>(s.alert_names.size()),
                      static_cast<int>(s.speed_names.size())};
  if (auto v = validate_dimensions(s.dims); !v) r.fail("dimensions", v.error().message);
  const int n = s.dims.levels, m = s.dims.alerts, q = s.dims.speeds, A = 1 << m;

  // [driver."<alert bits>"] "FROM->TO" = rate or [rate per speed]
  const toml::table& drv = r.table(root, "driver", "driver");
  std::set<std::string> alert_keys;
  for (int a = 0; a < A; ++a) alert_keys.insert(alert_key(a, m));
  r.check_keys(drv, alert_keys, "driver");
  s.driver.assign(static_cast<size_t>(n * n * A * q), Number{0, "0"});
  std::set<std::string> pair_keys;
  for (int f = 0; f < n; ++f)
    for (int t = 0; t < n; ++t)
      if (f != t) pair_keys.insert(s.level_names[f] + "->" + s.level_names[t]);
  for (int a = 0; a < A; ++a) {
    const std::string ak = alert_key(a, m);
    const std::string where = "driver.\"" + ak + "\"";
    const toml::table& t = r.table(drv, ak, where);
    r.check_keys(t, pair_keys, where);
    for (int f = 0; f < n; ++f)
      for (int to = 0; to < n; ++to) {
        if (f == to) continue;
        const std::string pk = s.level_names[f] + "->" + s.level_names[to];
        const std::string key = where + ".\"" + pk + "\"";
        const auto vals = r.per_speed(r.need(t, pk, key), key, q, true);
        for (int v = 0; v < q; ++v) s.driver[static_cast<size_t>(((f * n + to) * A + a) * q + v)] = vals[v];
      }
  }

  const toml::table& rw = r.table(root, "rewards", "rewards");
  r.check_keys(rw, {"nuisance", "progress", "risk", "risk_mrm"}, "rewards");
  {
    const toml::table& nu = r.table(rw, "nuisance", "rewards.nuisance");
    r.check_keys(nu, alert_keys, "rewards.nuisance");
    for (int a = 0; a < A; ++a) {
      const std::string ak = alert_key(a, m);
      s.nuisance.push_back(
          r.number(r.need(nu, ak, "rewards.nuisance.\"" + ak + "\""), "rewards.nuisance.\"" + ak + "\"", false));
    }
  }
  s.progress = r.per_speed(r.need(rw, "progress", "rewards.progress"), "rewards.progress", q, false);
  {
    const toml::table& rk = r.table(rw, "risk", "rewards.risk");
    r.check_keys(rk, std::set<std::string>(s.level_names.begin(), s.level_names.end()), "rewards.risk");
    for (int l = 0; l < n; ++l) {
      const std::string key = "rewards.risk." + s.level_names[l];
      const auto vals = r.per_speed(r.need(rk, s.level_names[l], key), key, q, true);
      s.risk.insert(s.risk.end(), vals.begin(), vals.end());
    }
  }
  if (const toml::node* mrm = rw.get("risk_mrm")) s.risk_mrm = r.number(*mrm, "rewards.risk_mrm", false);
  if (const toml::node* pn = root.get("perception")) {
    if (!pn->is_table()) r.fail("perception", "expected a table, got " + Reader::describe(*pn));
    s.perception = perception_from_toml(*pn->as_table(), r, s);
  }
  if (const toml::node* mn = root.get("mrm")) {
    if (!mn->is_table()) r.fail("mrm", "expected a table, got " + Reader::describe(*mn));
    const toml::table& t = *mn->as_table();
    r.check_keys(t, {"takeover_window", "phases"}, "mrm");
    Mrm m;
    m.window = r.number(r.need(t, "takeover_window", "mrm.takeover_window"), "mrm.takeover_window", true);
    m.phases = kDefaultMrmPhases;
    if (const toml::node* k = t.get("phases")) {
      if (!k->is_integer())
        r.fail("mrm.phases",
               "expected an integer 1.." + std::to_string(kMaxMrmPhases) + ", got " + Reader::describe(*k));
      const int64_t v = *k->value<int64_t>();
      if (v < 1 || v > kMaxMrmPhases)
        r.fail("mrm.phases", std::to_string(v) + " is not in 1.." + std::to_string(kMaxMrmPhases));
      m.phases = static_cast<int>(v);
    }
    s.mrm = m;
  }
  validate_spec(s);
  return s;
}

Spec load_spec_file(const std::string& path) {
  if (const std::string why = safescad::unreadable_reason(path); !why.empty())
    throw SpecError("spec " + path + ": " + why);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SpecError("spec " + path + ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_spec(ss.str(), path);
}

void validate_spec(const Spec& s) {
  auto fail = [&](const std::string& key, const std::string& what) {
    throw SpecError("spec " + (s.source.empty() ? std::string("<in code>") : s.source) + ": key '" + key +
                    "': " + what);
  };
  if (auto v = validate_dimensions(s.dims); !v) fail("dimensions", v.error().message);
  const int n = s.dims.levels, q = s.dims.speeds, A = 1 << s.dims.alerts;
  if (static_cast<int>(s.level_names.size()) != n) fail("dimensions.levels", "name count differs from n");
  if (static_cast<int>(s.alert_names.size()) != s.dims.alerts) fail("dimensions.alerts", "name count differs from m");
  if (static_cast<int>(s.speed_names.size()) != q) fail("dimensions.speeds", "name count differs from q");
  if (s.driver.size() != static_cast<size_t>(n * n * A * q))
    fail("driver",
         "has " + std::to_string(s.driver.size()) + " rates, expected n*n*2^m*q = " + std::to_string(n * n * A * q));
  if (s.nuisance.size() != static_cast<size_t>(A)) fail("rewards.nuisance", "expected one value per alert set (2^m)");
  if (s.progress.size() != static_cast<size_t>(q)) fail("rewards.progress", "expected one value per speed (q)");
  if (s.risk.size() != static_cast<size_t>(n * q)) fail("rewards.risk", "expected one array per level of q values");
  auto finite_nonneg = [&](const Number& x, const std::string& key) {
    if (!std::isfinite(x.value) || x.value < 0) fail(key, x.text + " must be finite and >= 0");
  };
  for (const auto* p : {&s.journey_length, &s.planning_rate, &s.timer_rate}) {
    const char* key = p == &s.journey_length  ? "journey_length"
                      : p == &s.planning_rate ? "planning_rate"
                                              : "timer_rate";
    if (!std::isfinite(p->value) || p->value <= 0) fail(key, p->text + " must be finite and > 0");
  }
  for (size_t i = 0; i < s.driver.size(); ++i) finite_nonneg(s.driver[i], "driver[" + std::to_string(i) + "]");
  for (const auto& x : s.nuisance) finite_nonneg(x, "rewards.nuisance");
  for (const auto& x : s.progress) finite_nonneg(x, "rewards.progress");
  for (const auto& x : s.risk) finite_nonneg(x, "rewards.risk");
  // Every non-attentive level must be able to return to attentive under some alert set,
  // otherwise no chain of this design space is irreducible.
  for (int l = 1; l < n; ++l) {
    bool any = false;
    for (int t = 0; t < n && !any; ++t)
      for (int c = 0; c < A * q && !any; ++c)
        if (t != l && s.driver_rate(l, t, c) > 0) any = true;
    if (!any) fail("driver", "level " + s.level_names[l] + " has no outgoing driver rate at all (absorbing level)");
  }
  if (s.perception) validate_perception(*s.perception, s, s.source);
  finite_nonneg(s.risk_mrm, "rewards.risk_mrm");
  if (s.mrm) validate_mrm(*s.mrm, "spec " + (s.source.empty() ? std::string("<in code>") : s.source));
}

void validate_mrm(const Mrm& m, const std::string& source) {
  if (!std::isfinite(m.window.value) || m.window.value <= 0)
    throw SpecError(
        source + ": key 'mrm.takeover_window': " + (m.window.text.empty() ? shortest(m.window.value) : m.window.text) +
        " must be finite and > 0 (seconds)");
  if (m.phases < 1 || m.phases > kMaxMrmPhases)
    throw SpecError(source + ": key 'mrm.phases': " + std::to_string(m.phases) + " is not in 1.." +
                    std::to_string(kMaxMrmPhases));
}

std::string spec_to_toml(const Spec& s) {
  const int n = s.dims.levels, m = s.dims.alerts, q = s.dims.speeds, A = 1 << m;
  std::ostringstream o;
  auto num = [](const Number& x) {
    // Plain numbers are written bare; fractions as strings.
    if (x.text.find('/') != std::string::npos) return "\"" + x.text + "\"";
    return x.text.empty() ? shortest(x.value) : x.text;
  };
  auto names = [](const std::vector<std::string>& v) {
    std::string r = "[";
    for (size_t i = 0; i < v.size(); ++i) {
      if (i) r += ", ";
      r += '"';
      r += v[i];
      r += '"';
    }
    return r + "]";
  };
  auto speeds = [&](auto get) {
    std::string r = "[";
    for (int v = 0; v < q; ++v) {
      if (v) r += ", ";
      r += num(get(v));
    }
    return r + "]";
  };
  o << "format = \"" << kFormat << "\"\nformat_version = " << kFormatVersion << "\n";
  o << "id = \"" << s.id << "\"\n";
  if (!s.description.empty()) o << "description = " << toml_quoted(s.description) << "\n";
  o << "journey_length = " << num(s.journey_length) << "\nplanning_rate = " << num(s.planning_rate)
    << "\ntimer_rate = " << num(s.timer_rate) << "\n\n[dimensions]\nlevels = " << names(s.level_names)
    << "\nalerts = " << names(s.alert_names) << "\nspeeds = " << names(s.speed_names) << "\n";
  for (int a = 0; a < A; ++a) {
    o << "\n[driver.\"" << alert_key(a, m) << "\"]\n";
    for (int f = 0; f < n; ++f)
      for (int t = 0; t < n; ++t) {
        if (f == t) continue;
        o << "\"" << s.level_names[f] << "->" << s.level_names[t]
          << "\" = " << speeds([&](int v) { return s.driver[static_cast<size_t>(((f * n + t) * A + a) * q + v)]; })
          << "\n";
      }
  }
  o << "\n[rewards]\nprogress = " << speeds([&](int v) { return s.progress[static_cast<size_t>(v)]; })
    << "\nrisk_mrm = " << num(s.risk_mrm) << "\n\n[rewards.nuisance]\n";
  for (int a = 0; a < A; ++a)
    o << "\"" << alert_key(a, m) << "\" = " << num(s.nuisance[static_cast<size_t>(a)]) << "\n";
  o << "\n[rewards.risk]\n";
  for (int l = 0; l < n; ++l)
    o << s.level_names[l] << " = " << speeds([&](int v) { return s.risk[static_cast<size_t>(l * q + v)]; }) << "\n";
  if (const auto& mm = s.mrm)
    o << "\n[mrm]\ntakeover_window = " << num(mm->window) << "\nphases = " << mm->phases << "\n";
  if (const auto& p = s.perception) {
    const auto quoted = toml_quoted;
    o << "\n[perception]\n";
    if (!p->analyser.empty()) o << "analyser = " << quoted(p->analyser) << "\n";
    if (!p->description.empty()) o << "description = " << quoted(p->description) << "\n";
    if (p->hold_on_change) o << "on_change = \"" << (p->step_on_change ? "step" : "hold") << "\"\n";
    if (!p->step_fraction.empty()) {
      o << "step_fraction = ";
      if (step_fraction_uniform(*p)) {
        o << num(p->step_fraction[0]) << "\n";
      } else {
        o << "{";
        for (int v = 0; v < q && static_cast<size_t>(v) < p->step_fraction.size(); ++v)
          o << (v ? ", " : "") << s.speed_names[static_cast<size_t>(v)] << " = "
            << num(p->step_fraction[static_cast<size_t>(v)]);
        o << "}\n";
      }
    }
    o << "\n[perception.redraw_rate]\n";
    for (int v = 0; v < q; ++v) {
      o << s.speed_names[static_cast<size_t>(v)] << " = [";
      for (int l = 0; l < n; ++l) o << (l ? ", " : "") << num(p->redraw[static_cast<size_t>(v * n + l)]);
      o << "]\n";
    }
    o << "\n[perception.confusion]   # rows: true level, columns: reported level\n";
    for (int v = 0; v < q; ++v) {
      o << s.speed_names[static_cast<size_t>(v)] << " = [";
      for (int l = 0; l < n; ++l) {
        o << (l ? ", [" : "[");
        for (int x = 0; x < n; ++x) o << (x ? ", " : "") << num(p->confusion[static_cast<size_t>((v * n + l) * n + x)]);
        o << "]";
      }
      o << "]\n";
    }
  }
  return o.str();
}

std::string default_spec_path() { return std::string(SAFESCAD_SOURCE_DIR) + "/deploy/spec/default-instance.toml"; }

Spec make_scaled_spec(int n, int m, int q) {
  Spec s;
  s.id = "scaled-n" + std::to_string(n) + "-m" + std::to_string(m) + "-q" + std::to_string(q);
  s.description = "synthetic instance extending the default pattern (docs/synthesis.md)";
  s.source = "<make_scaled_spec>";
  s.dims = Dimensions{n, m, q};
  for (int l = 0; l < n; ++l) s.level_names.push_back(l == 0 ? "A" : "L" + std::to_string(l));
  for (int i = 0; i < m; ++i) s.alert_names.push_back("alert" + std::to_string(i + 1));
  for (int v = 0; v < q; ++v) s.speed_names.push_back("speed" + std::to_string(v));
  auto num = [](double v) { return Number{v, shortest(v)}; };
  s.journey_length = num(14400);
  s.planning_rate = num(2);
  s.timer_rate = num(0.2);
  const int A = 1 << m;
  s.driver.assign(static_cast<size_t>(n * n * A * q), num(0));
  for (int a = 0; a < A; ++a) {
    // Alert strength: each alert i contributes weight (i + 1), like haptic > acoustic.
    double strength = 0;
    for (int i = 0; i < m; ++i)
      if ((a >> (m - 1 - i)) & 1) strength += 1.0 + 0.5 * i;
    const double boost = 1 + 3 * strength;  // faster recovery with alerts
    for (int v = 0; v < q; ++v)
      for (int f = 0; f < n; ++f)
        for (int t = 0; t < n; ++t) {
          if (f == t) continue;
          double rate;
          if (t > f)
            rate = 1.0 / (900.0 * (t - f) * (t - f) * (f + 1)) / (1 + strength);  // worsening
          else
            rate = (1.0 / (180.0 * (f - t) * f)) * boost;  // improving
          s.driver[static_cast<size_t>(((f * n + t) * A + a) * q + v)] = num(rate);
        }
    s.nuisance.push_back(num(strength * strength));
  }
  for (int v = 0; v < q; ++v) s.progress.push_back(num((60.0 - 30.0 * v / std::max(1, q - 1)) / 3600.0));
  for (int l = 0; l < n; ++l)
    for (int v = 0; v < q; ++v) {
      const double base = l == 0 ? 0.0 : std::pow(8.0, static_cast<double>(l) / (n - 1));
      s.risk.push_back(num(base * (1.0 - 0.7 * v / std::max(1, q - 1))));
    }
  s.risk_mrm = num(500);
  validate_spec(s);
  return s;
}

}  // namespace safescad::synth
