#include "safescad/controller_table.hpp"

#include "safescad/config.hpp"

#include <openssl/evp.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace safescad {

extern const char* const kDefaultTableJson;

namespace {
constexpr const char* kFormat = "safescad-controller-table";
constexpr int kFormatVersion = 1;
}  // namespace

Result<void> validate_dimensions(const Dimensions& d) {
  if (d.levels < 2 || d.levels > 8)
    return make_error("dimensions.levels must be 2..8, got " + std::to_string(d.levels));
  if (d.alerts < 0 || d.alerts > 6)
    return make_error("dimensions.alerts must be 0..6, got " + std::to_string(d.alerts));
  if (d.speeds < 1 || d.speeds > 8)
    return make_error("dimensions.speeds must be 1..8, got " + std::to_string(d.speeds));
  if (d.option_count() > 4096)
    return make_error("dimensions give " + std::to_string(d.option_count()) +
                      " options, more than the 4096 a table may hold");
  return {};
}

std::string canonical_content(const ControllerTable& t) {
  std::string s = std::string(kFormat) + "/v" + std::to_string(kFormatVersion) + ";n=" + std::to_string(t.dims.levels) +
                  ";m=" + std::to_string(t.dims.alerts) + ";q=" + std::to_string(t.dims.speeds) + ";id=" + t.id +
                  ";version=" + std::to_string(t.version) + ";options=";
  for (size_t i = 0; i < t.options.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(t.options[i]);
  }
  return s;
}

std::string sha256_hex(std::string_view bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(bytes.data(), bytes.size(), md, &len, EVP_sha256(), nullptr);
  static const char* hex = "0123456789abcdef";
  std::string out;
  out.reserve(len * 2);
  for (unsigned i = 0; i < len; ++i) {
    out += hex[md[i] >> 4];
    out += hex[md[i] & 15];
  }
  return out;
}

void seal(ControllerTable& t) { t.sha256 = sha256_hex(canonical_content(t)); }

Result<void> validate(const ControllerTable& t) {
  if (auto r = validate_dimensions(t.dims); !r) return r;
  if (t.id.empty() || t.id.size() > 64) return make_error("id must be 1..64 characters, got '" + t.id + "'");
  if (t.spec_id.size() > 64) return make_error("spec_id longer than 64 characters");
  const size_t want = static_cast<size_t>(t.dims.option_count());
  if (t.options.size() != want)
    return make_error("options has " + std::to_string(t.options.size()) +
                      " entries, expected (n-1)*2^m*q = " + std::to_string(want));
  const int c = t.dims.combinations();
  for (size_t i = 0; i < t.options.size(); ++i)
    if (t.options[i] >= c)
      return make_error("options[" + std::to_string(i) + "] = " + std::to_string(t.options[i]) +
                        " is not a combination index (0.." + std::to_string(c - 1) + ")");
  if (t.sha256.empty()) return make_error("sha256 missing");
  if (const std::string want_sha = sha256_hex(canonical_content(t)); t.sha256 != want_sha)
    return make_error("sha256 mismatch: table says " + t.sha256 + ", content gives " + want_sha);
  return {};
}

Result<void> validate_for(const ControllerTable& t, const Dimensions& expected) {
  if (auto r = validate(t); !r) return r;
  if (!(t.dims == expected))
    return make_error("dimensions (n=" + std::to_string(t.dims.levels) + ", m=" + std::to_string(t.dims.alerts) +
                      ", q=" + std::to_string(t.dims.speeds) +
                      ") do not match this planner's (n=" + std::to_string(expected.levels) +
                      ", m=" + std::to_string(expected.alerts) + ", q=" + std::to_string(expected.speeds) + ")");
  return {};
}

Result<ControllerTable> parse_table_json(std::string_view text, std::string_view source) {
  const std::string src(source);
  auto fail = [&](const std::string& what) -> Result<ControllerTable> {
    return make_error("controller table " + src + ": " + what);
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return fail(std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) return fail("top level must be a JSON object");
  static const char* known[] = {"format",  "format_version", "id",      "version", "dimensions",
                                "options", "objectives",     "spec_id", "sha256",  "comment"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = false;
    for (const char* k : known) ok = ok || it.key() == k;
    if (!ok) return fail("unknown member '" + it.key() + "'");
  }
  try {
    if (j.value("format", std::string()) != kFormat) return fail(std::string("\"format\" must be \"") + kFormat + "\"");
    if (!j.contains("format_version") || j["format_version"].get<int>() != kFormatVersion)
      return fail("\"format_version\" must be " + std::to_string(kFormatVersion));
    ControllerTable t;
    if (!j.contains("id") || !j["id"].is_string()) return fail("\"id\" (string) missing");
    t.id = j["id"].get<std::string>();
    if (!j.contains("version") || !j["version"].is_number_unsigned())
      return fail("\"version\" (unsigned integer) missing");
    const auto v = j["version"].get<uint64_t>();
    if (v == 0 || v > 0xffffffffu) return fail("\"version\" must be 1..4294967295, got " + std::to_string(v));
    t.version = static_cast<uint32_t>(v);
    if (!j.contains("dimensions") || !j["dimensions"].is_object()) return fail("\"dimensions\" (object) missing");
    const auto& d = j["dimensions"];
    for (const char* k : {"levels", "alerts", "speeds"})
      if (!d.contains(k) || !d[k].is_number_integer())
        return fail(std::string("\"dimensions.") + k + "\" (integer) missing");
    t.dims = Dimensions{d["levels"].get<int>(), d["alerts"].get<int>(), d["speeds"].get<int>()};
    if (auto r = validate_dimensions(t.dims); !r) return fail(r.error().message);
    if (!j.contains("options") || !j["options"].is_array()) return fail("\"options\" (array) missing");
    for (size_t i = 0; i < j["options"].size(); ++i) {
      const auto& o = j["options"][i];
      if (!o.is_number_unsigned() || o.get<uint64_t>() > 0xffff)
        return fail("options[" + std::to_string(i) + "] is not a combination index: " + o.dump());
      t.options.push_back(static_cast<uint16_t>(o.get<uint64_t>()));
    }
    if (j.contains("objectives") && !j["objectives"].is_null()) {
      const auto& o = j["objectives"];
      for (const char* k : {"nuisance", "progress", "risk"})
        if (!o.contains(k) || !o[k].is_number()) return fail(std::string("\"objectives.") + k + "\" (number) missing");
      t.objectives = Objectives{o["nuisance"].get<double>(), o["progress"].get<double>(), o["risk"].get<double>()};
    }
    if (j.contains("spec_id")) t.spec_id = j["spec_id"].get<std::string>();
    if (j.contains("sha256")) {
      t.sha256 = j["sha256"].get<std::string>();
    } else {
      seal(t);
    }
    if (auto r = validate(t); !r) return fail(r.error().message);
    return t;
  } catch (const nlohmann::json::exception& e) {
    return fail(std::string("wrong type: ") + e.what());
  }
}

std::string to_json_text(const ControllerTable& t) {
  nlohmann::ordered_json j;
  j["format"] = kFormat;
  j["format_version"] = kFormatVersion;
  j["id"] = t.id;
  j["version"] = t.version;
  j["dimensions"] = {{"levels", t.dims.levels}, {"alerts", t.dims.alerts}, {"speeds", t.dims.speeds}};
  j["options"] = t.options;
  if (t.objectives)
    j["objectives"] = {
        {"nuisance", t.objectives->nuisance}, {"progress", t.objectives->progress}, {"risk", t.objectives->risk}};
  else
    j["objectives"] = nullptr;
  j["spec_id"] = t.spec_id;
  j["sha256"] = t.sha256;
  return j.dump(2) + "\n";
}

Result<ControllerTable> load_table_file(const std::string& path) {
  if (const std::string why = unreadable_reason(path); !why.empty())
    return make_error("controller table " + path + ": " + why);
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error("controller table " + path + ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_table_json(ss.str(), path);
}

Result<void> save_table_file(const ControllerTable& t, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return make_error("controller table " + path + ": cannot open " + tmp + " for writing");
    out << to_json_text(t);
    if (!out.flush()) return make_error("controller table " + path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return make_error("controller table " + path + ": rename failed");
  return {};
}

ControllerTable default_table() {
  // deploy/controllers/default.json, the synthesiser's chosen table for the default
  // instance, compiled in (default_table_json.cpp is generated by CMake from that file).
  return parse_table_json(kDefaultTableJson, "built-in deploy/controllers/default.json").value_or_throw();
}

}  // namespace safescad
