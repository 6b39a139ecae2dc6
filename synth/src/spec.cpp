#include "safescad/synth/spec.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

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
  explicit Reader(std::string source) : source_(std::move(source)) {}
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw SpecError("spec " + source_ + ": key '" + key + "': " + what);
  }
  [[noreturn]] void fail_top(const std::string& what) const { throw SpecError("spec " + source_ + ": " + what); }

  static std::string describe(const toml::node& n) {
    std::ostringstream o;
    if (n.is_string()) o << '"' << *n.value<std::string>() << '"';
    else if (n.is_array()) o << "an array";
    else if (n.is_table()) o << "a table";
    else n.visit([&](auto&& x) { o << x; });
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
      const std::string s = *n.value<std::string>();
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
    } else {
      fail(key, "expected a number or a fraction string like \"1/900\", got " + describe(n));
    }
    if (!std::isfinite(out.value)) fail(key, out.text + " is not finite");
    if (out.value < 0) fail(key, out.text + " is negative (must be >= 0)");
    if (positive && out.value <= 0) fail(key, out.text + " must be > 0");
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
      fail(full, "has " + std::to_string(a->size()) + " names, must have " + std::to_string(min) + ".." + std::to_string(max));
    std::vector<std::string> out;
    std::set<std::string> seen;
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::node& e = *a->get(i);
      const std::string k = full + "[" + std::to_string(i) + "]";
      if (!e.is_string()) fail(k, "expected a name string, got " + describe(e));
      std::string s = *e.value<std::string>();
      if (s.empty() || s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_") != std::string::npos ||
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
        fail(key, "has " + std::to_string(a->size()) + " entries, expected one per speed (q = " + std::to_string(q) + ")");
      for (size_t i = 0; i < a->size(); ++i) out.push_back(number(*a->get(i), key + "[" + std::to_string(i) + "]", false));
    } else {
      if (!scalar_ok) fail(key, "expected an array of " + std::to_string(q) + " numbers (one per speed), got " + describe(n));
      const Number v = number(n, key, false);
      out.assign(static_cast<size_t>(q), v);
    }
    return out;
  }

 private:
  std::string source_;
};

}  // namespace

std::string Spec::combination_name(int combination) const {
  const int a = combination / dims.speeds, v = combination % dims.speeds;
  return alert_key(a, dims.alerts) + "/" + speed_names[static_cast<size_t>(v)];
}

Spec parse_spec(std::string_view text, const std::string& source) {
  // ASCII only: Debian 12's toml++ 3.3 has undefined behaviour on some non-ASCII input.
  if (const std::string why = safescad::non_ascii_problem(text); !why.empty()) throw SpecError("spec " + source + ": " + why);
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
  r.check_keys(root, {"format", "format_version", "id", "description", "journey_length", "planning_rate", "timer_rate",
                      "dimensions", "driver", "rewards"},
               "");
  Spec s;
  s.source = source;
  if (r.string(root, "format", "format", true) != kFormat)
    r.fail("format", "must be \"" + std::string(kFormat) + "\", got \"" + r.string(root, "format", "format", true) + "\"");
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
      s.nuisance.push_back(r.number(r.need(nu, ak, "rewards.nuisance.\"" + ak + "\""), "rewards.nuisance.\"" + ak + "\"", false));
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
  validate_spec(s);
  return s;
}

Spec load_spec_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SpecError("spec " + path + ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_spec(ss.str(), path);
}

void validate_spec(const Spec& s) {
  auto fail = [&](const std::string& key, const std::string& what) {
    throw SpecError("spec " + (s.source.empty() ? std::string("<in code>") : s.source) + ": key '" + key + "': " + what);
  };
  if (auto v = validate_dimensions(s.dims); !v) fail("dimensions", v.error().message);
  const int n = s.dims.levels, q = s.dims.speeds, A = 1 << s.dims.alerts;
  if (static_cast<int>(s.level_names.size()) != n) fail("dimensions.levels", "name count differs from n");
  if (static_cast<int>(s.alert_names.size()) != s.dims.alerts) fail("dimensions.alerts", "name count differs from m");
  if (static_cast<int>(s.speed_names.size()) != q) fail("dimensions.speeds", "name count differs from q");
  if (s.driver.size() != static_cast<size_t>(n * n * A * q))
    fail("driver", "has " + std::to_string(s.driver.size()) + " rates, expected n*n*2^m*q = " + std::to_string(n * n * A * q));
  if (s.nuisance.size() != static_cast<size_t>(A)) fail("rewards.nuisance", "expected one value per alert set (2^m)");
  if (s.progress.size() != static_cast<size_t>(q)) fail("rewards.progress", "expected one value per speed (q)");
  if (s.risk.size() != static_cast<size_t>(n * q)) fail("rewards.risk", "expected one array per level of q values");
  auto finite_nonneg = [&](const Number& x, const std::string& key) {
    if (!std::isfinite(x.value) || x.value < 0) fail(key, x.text + " must be finite and >= 0");
  };
  for (const auto* p : {&s.journey_length, &s.planning_rate, &s.timer_rate}) {
    const char* key = p == &s.journey_length ? "journey_length" : p == &s.planning_rate ? "planning_rate" : "timer_rate";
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
  if (!s.description.empty()) o << "description = \"" << s.description << "\"\n";
  o << "journey_length = " << num(s.journey_length) << "\nplanning_rate = " << num(s.planning_rate)
    << "\ntimer_rate = " << num(s.timer_rate) << "\n\n[dimensions]\nlevels = " << names(s.level_names)
    << "\nalerts = " << names(s.alert_names) << "\nspeeds = " << names(s.speed_names) << "\n";
  for (int a = 0; a < A; ++a) {
    o << "\n[driver.\"" << alert_key(a, m) << "\"]\n";
    for (int f = 0; f < n; ++f)
      for (int t = 0; t < n; ++t) {
        if (f == t) continue;
        o << "\"" << s.level_names[f] << "->" << s.level_names[t] << "\" = "
          << speeds([&](int v) { return s.driver[static_cast<size_t>(((f * n + t) * A + a) * q + v)]; }) << "\n";
      }
  }
  o << "\n[rewards]\nprogress = " << speeds([&](int v) { return s.progress[static_cast<size_t>(v)]; })
    << "\nrisk_mrm = " << num(s.risk_mrm) << "\n\n[rewards.nuisance]\n";
  for (int a = 0; a < A; ++a) o << "\"" << alert_key(a, m) << "\" = " << num(s.nuisance[static_cast<size_t>(a)]) << "\n";
  o << "\n[rewards.risk]\n";
  for (int l = 0; l < n; ++l)
    o << s.level_names[l] << " = " << speeds([&](int v) { return s.risk[static_cast<size_t>(l * q + v)]; }) << "\n";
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
          if (t > f) rate = 1.0 / (900.0 * (t - f) * (t - f) * (f + 1)) / (1 + strength);  // worsening
          else rate = (1.0 / (180.0 * (f - t) * f)) * boost;                                 // improving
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
