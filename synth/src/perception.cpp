#include "safescad/synth/perception.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include "safescad/synth/spec.hpp"
#include "spec_reader.hpp"

namespace safescad::synth {

using namespace detail;

namespace {
// Every speed's step fraction written the same (then written as one number).
bool step_fraction_uniform(const Perception& p) {
  for (const Number& x : p.step_fraction)
    if (x.value != p.step_fraction[0].value || x.text != p.step_fraction[0].text) return false;
  return true;
}
}  // namespace

namespace detail {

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

void write_perception_toml(std::ostream& o, const Perception& p_, const Spec& s) {
  const int n = s.dims.levels, q = s.dims.speeds;
  const auto num = toml_number;
  const Perception* p = &p_;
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

}  // namespace detail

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

nlohmann::ordered_json confusion_counts_json(const ConfusionCounts& counts, const std::vector<std::string>& true_levels,
                                             const std::vector<std::string>& reported_levels,
                                             const nlohmann::json& meta) {
  nlohmann::ordered_json j;
  j["format"] = "safescad-confusion";
  j["format_version"] = 1;
  for (auto it = meta.begin(); it != meta.end(); ++it) j[it.key()] = it.value();
  j["true_levels"] = true_levels;
  j["reported_levels"] = reported_levels;
  j["speeds"] = static_cast<int>(counts.size());
  j["unit"] = "sensor samples";
  uint64_t total = 0, agree = 0;
  nlohmann::ordered_json per_speed = nlohmann::ordered_json::array();
  for (size_t v = 0; v < counts.size(); ++v) {
    nlohmann::ordered_json cm = nlohmann::ordered_json::array(), probs = nlohmann::ordered_json::array();
    for (size_t t = 0; t < counts[v].size(); ++t) {
      const std::vector<uint64_t>& row = counts[v][t];
      uint64_t n = 0;
      for (uint64_t x : row) n += x;
      total += n;
      if (t < row.size()) agree += row[t];
      nlohmann::ordered_json cr = nlohmann::ordered_json::array(), pr = nlohmann::ordered_json::array();
      for (uint64_t x : row) {
        cr.push_back(x);
        pr.push_back(n ? nlohmann::ordered_json(static_cast<double>(x) / static_cast<double>(n))
                       : nlohmann::ordered_json(nullptr));
      }
      cm.push_back(cr);
      probs.push_back(pr);
    }
    per_speed.push_back({{"speed", static_cast<int>(v)}, {"counts", cm}, {"probabilities", probs}});
  }
  j["matrices"] = per_speed;
  j["samples"] = total;
  j["accuracy"] = total ? nlohmann::ordered_json(static_cast<double>(agree) / static_cast<double>(total))
                        : nlohmann::ordered_json(nullptr);
  return j;
}

Result<ConfusionCounts> read_confusion_counts(const nlohmann::json& j, int true_levels, int min_columns,
                                              int max_columns) {
  auto err = [](const std::string& what) { return make_error(what); };
  if (!j.is_object() || j.value("format", std::string()) != "safescad-confusion")
    return err("member 'format' must be \"safescad-confusion\"");
  if (!j.contains("format_version") || j["format_version"] != 1) return err("member 'format_version' must be 1");
  if (!j.contains("speeds") || !j["speeds"].is_number_integer() || j["speeds"].get<int>() < 1)
    return err("member 'speeds' must be an integer >= 1");
  const int q = j["speeds"].get<int>();
  if (!j.contains("matrices") || !j["matrices"].is_array() || static_cast<int>(j["matrices"].size()) != q)
    return err("member 'matrices' must be an array of " + std::to_string(q) + " entries (one per speed)");
  const std::string columns = min_columns == max_columns
                                  ? std::to_string(min_columns)
                                  : std::to_string(min_columns) + " or " + std::to_string(max_columns);
  ConfusionCounts c(static_cast<size_t>(q));
  for (int v = 0; v < q; ++v) {
    const auto& m = j["matrices"][static_cast<size_t>(v)];
    const std::string where = "matrices[" + std::to_string(v) + "]";
    if (!m.is_object() || (m.contains("speed") && m["speed"] != v))
      return err(where + ".speed must be " + std::to_string(v));
    if (!m.contains("counts") || !m["counts"].is_array() || static_cast<int>(m["counts"].size()) != true_levels)
      return err(where + ".counts must have " + std::to_string(true_levels) + " rows (one per true level)");
    for (int t = 0; t < true_levels; ++t) {
      const auto& row = m["counts"][static_cast<size_t>(t)];
      const std::string rk = where + ".counts[" + std::to_string(t) + "]";
      if (!row.is_array() || static_cast<int>(row.size()) < min_columns || static_cast<int>(row.size()) > max_columns)
        return err(rk + " must have " + columns + " entries (the reported levels, then unknown), got " + row.dump());
      std::vector<uint64_t> counts_row;
      for (size_t r = 0; r < row.size(); ++r) {
        const auto& x = row[r];
        if (!x.is_number_unsigned() && !(x.is_number_integer() && x.get<int64_t>() >= 0))
          return err(rk + "[" + std::to_string(r) + "] = " + x.dump() + " is not a count");
        counts_row.push_back(x.get<uint64_t>());
      }
      c[static_cast<size_t>(v)].push_back(std::move(counts_row));
    }
  }
  return c;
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
  // The counts through the format's one reader: n rows, n columns or n + 1 with UNKNOWN.
  auto read = read_confusion_counts(j, n, n, n + 1);
  if (!read) r.fail_top(read.error().message);
  const ConfusionCounts& counts = *read;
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
  // An object by speed name must name every speed and nothing else; fn(v, value, key) per speed.
  auto each_speed = [&](const nlohmann::json& node, const std::string& key, auto&& fn) {
    for (const auto& [k, x] : node.items())
      if (std::find(s.speed_names.begin(), s.speed_names.end(), k) == s.speed_names.end())
        r.fail(key + "." + k, "unknown speed (expected one of " + join_names(s.speed_names) + ")");
    for (int v = 0; v < q; ++v) {
      const std::string& sp = s.speed_names[static_cast<size_t>(v)];
      if (!node.contains(sp)) r.fail(key + "." + sp, "missing");
      fn(v, node.at(sp), key + "." + sp);
    }
  };
  if (rd.is_object()) {
    each_speed(rd, "redraw_rate",
               [&](int v, const nlohmann::json& x, const std::string& key) { per_level(x, key, v); });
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
      each_speed(sf, "step_fraction", [&](int v, const nlohmann::json& x, const std::string& key) {
        p.step_fraction[static_cast<size_t>(v)] = fraction(x, key);
      });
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

nlohmann::ordered_json perception_json(const Perception& p, const std::vector<std::string>& level_names,
                                       const std::vector<std::string>& speed_names, bool redraw_scalar_when_uniform) {
  const int n = static_cast<int>(level_names.size()), q = static_cast<int>(speed_names.size());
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
        j["step_fraction"][speed_names[static_cast<size_t>(v)]] = num(p.step_fraction[static_cast<size_t>(v)]);
    }
  }
  j["levels"] = level_names;
  j["speeds"] = speed_names;
  for (int v = 0; v < q; ++v) {
    nlohmann::json rows = nlohmann::json::array();
    for (int l = 0; l < n; ++l) {
      nlohmann::json row = nlohmann::json::array();
      for (int x = 0; x < n; ++x) row.push_back(num(p.confusion[static_cast<size_t>((v * n + l) * n + x)]));
      rows.push_back(row);
    }
    j["confusion"][speed_names[static_cast<size_t>(v)]] = rows;
  }
  for (int v = 0; v < q; ++v) {
    nlohmann::json rates = nlohmann::json::array();
    bool uniform = true;
    for (int l = 0; l < n; ++l) {
      const Number& k = p.redraw[static_cast<size_t>(v * n + l)];
      rates.push_back(num(k));
      const Number& k0 = p.redraw[static_cast<size_t>(v * n)];
      uniform = uniform && k.value == k0.value && k.text == k0.text;
    }
    j["redraw_rate"][speed_names[static_cast<size_t>(v)]] =
        redraw_scalar_when_uniform && uniform && n > 0 ? rates[0] : rates;
  }
  return j;
}

std::string perception_to_json(const Perception& p, const Spec& s) {
  return perception_json(p, s.level_names, s.speed_names).dump(2) + "\n";
}

}  // namespace safescad::synth
