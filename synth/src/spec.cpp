#include "safescad/synth/spec.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "safescad/config.hpp"
#include "spec_reader.hpp"

#ifndef SAFESCAD_SOURCE_DIR
#define SAFESCAD_SOURCE_DIR "."
#endif

namespace safescad::synth {

using namespace detail;

namespace {
constexpr const char* kFormat = "safescad-synth-spec";
constexpr int kFormatVersion = 1;
}  // namespace

std::string Spec::combination_name(int combination) const {
  const int a = combination / dims.speeds, v = combination % dims.speeds;
  return alert_key(a, dims.alerts) + "/" + speed_names[static_cast<size_t>(v)];
}

Number number(double value) { return Number{value, shortest(value)}; }

Spec parse_spec(std::string_view text, const std::string& source) {
  // ASCII only: Debian 12's toml++ 3.3 has undefined behaviour on some non-ASCII input.
  toml::table root;
  if (const std::string why = safescad::parse_toml_text(text, source, root); !why.empty())
    throw SpecError("spec " + why);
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
  const auto num = toml_number;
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
  if (s.perception) detail::write_perception_toml(o, *s.perception, s);
  return o.str();
}

std::string default_spec_path() { return std::string(SAFESCAD_SOURCE_DIR) + "/deploy/spec/default-instance.toml"; }

}  // namespace safescad::synth
