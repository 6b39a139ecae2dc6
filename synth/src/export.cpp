// The front's artefacts: one sealed controller table per member, the chosen default, the
// front as CSV and JSON, and its pictures (front_svg.cpp draws them).
#include "safescad/synth/export.hpp"

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace safescad::synth {

namespace {
void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out << text;
  if (!out.flush()) throw std::runtime_error(path + ": write failed");
}
std::string fmt(double v, int digits = 17) {
  std::ostringstream o;
  o << std::setprecision(digits) << v;
  return o.str();
}
}  // namespace

ControllerTable make_table(const DesignSpace& ds, const Options& o, const std::array<double, 3>& value,
                           const std::string& id) {
  ControllerTable t;
  t.id = id;
  t.version = 1;
  t.dims = ds.dims();
  t.options = o;
  t.objectives = Objectives{value[0], value[1], value[2]};
  t.spec_id = ds.spec().id;
  seal(t);
  if (auto r = validate(t); !r) throw std::runtime_error("controller table " + id + ": " + r.error().message);
  return t;
}

FrontFiles write_front(const std::string& dir, const DesignSpace& ds, const SearchResult& res, int chosen,
                       const std::string& meta_json) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "tables", ec);
  if (ec) throw std::runtime_error(dir + ": cannot create output directory: " + ec.message());
  FrontFiles out;
  const auto& front = res.front;
  const int L = ds.option_count();
  // CSV: nuisance, progress, risk, then the options o1..oL.
  {
    std::ostringstream c;
    c << "nuisance,progress,risk";
    for (int i = 1; i <= L; ++i) c << ",o" << i;
    c << "\n";
    for (const auto& ind : front) {
      c << fmt(ind.value[0]) << "," << fmt(ind.value[1]) << "," << fmt(ind.value[2]);
      for (auto v : ind.options) c << "," << v;
      c << "\n";
    }
    out.csv = (fs::path(dir) / "front.csv").string();
    write_file(out.csv, c.str());
  }
  nlohmann::ordered_json j;
  j["format"] = "safescad-synth-front";
  j["format_version"] = 1;
  j["spec_id"] = ds.spec().id;
  j["meta"] = nlohmann::json::parse(meta_json.empty() ? "{}" : meta_json);
  const Normalisation norm = Normalisation::from_spec(ds.spec());
  j["hypervolume"] = {{"value", res.stats.hypervolume},
                      {"normalisation", "f' = (f - offset) / scale with f = (nuisance, -progress, risk)"},
                      {"offset", norm.offset},
                      {"scale", norm.scale},
                      {"reference_point_normalised", {1, 1, 1}},
                      {"reference_point", {norm.scale[0], -norm.offset[1] - norm.scale[1], norm.scale[2]}}};
  j["stats"] = {{"generations", res.stats.generations},
                {"evaluations", res.stats.evaluations},
                {"unique_evaluations", res.stats.unique_evaluations},
                {"seconds", res.stats.seconds},
                {"max_relative_bound", res.max_relative_bound}};
  auto& members = j["members"] = nlohmann::json::array();
  for (size_t i = 0; i < front.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "front-%04zu", i);
    const std::string id = (ds.spec().id.size() <= 50 ? ds.spec().id : ds.spec().id.substr(0, 50)) + "-" + name;
    const ControllerTable t = make_table(ds, front[i].options, front[i].value, id);
    const std::string path = (fs::path(dir) / "tables" / (std::string(name) + ".json")).string();
    if (auto r = save_table_file(t, path); !r) throw std::runtime_error(r.error().message);
    out.tables.push_back(path);
    members.push_back({{"id", id},
                       {"nuisance", front[i].value[0]},
                       {"progress", front[i].value[1]},
                       {"risk", front[i].value[2]},
                       {"bound", front[i].bound},
                       {"options", front[i].options},
                       {"table", fs::path(path).lexically_relative(dir).string()},
                       {"sha256", t.sha256}});
  }
  if (chosen >= 0) {
    const auto& c = front[static_cast<size_t>(chosen)];
    const ControllerTable t = make_table(ds, c.options, c.value, ds.spec().id.substr(0, 50) + "-default");
    out.default_table = (fs::path(dir) / "default.json").string();
    if (auto r = save_table_file(t, out.default_table); !r) throw std::runtime_error(r.error().message);
    j["default"] = {{"member", chosen},       {"table", "default.json"}, {"id", t.id},         {"sha256", t.sha256},
                    {"nuisance", c.value[0]}, {"progress", c.value[1]},  {"risk", c.value[2]}, {"options", c.options}};
  } else {
    j["default"] = nullptr;
  }
  out.json = (fs::path(dir) / "front.json").string();
  write_file(out.json, j.dump(2) + "\n");
  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (const auto& p : pairs) {
    const std::string path = (fs::path(dir) / (std::string("front-") + kObjectiveNames[static_cast<size_t>(p[0])] +
                                               "-" + kObjectiveNames[static_cast<size_t>(p[1])] + ".svg"))
                                 .string();
    write_file(path, front_svg(ds.spec(), front, chosen, p[0], p[1]));
    out.pictures.push_back(path);
  }
  return out;
}

}  // namespace safescad::synth
