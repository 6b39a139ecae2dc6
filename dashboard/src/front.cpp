#include "safescad/dashboard/front.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "safescad/controller_table.hpp"

namespace safescad::dashboard {

namespace fs = std::filesystem;

std::vector<Mark> shipped_marks(const std::string& controllers_dir) {
  std::vector<Mark> marks;
  std::error_code ec;
  if (fs::exists(fs::path(controllers_dir) / "default.json", ec))
    marks.push_back({"shipped default", (fs::path(controllers_dir) / "default.json").string()});
  std::vector<std::string> fronts;
  for (const auto& e : fs::directory_iterator(controllers_dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("front-", 0) == 0 && e.path().extension() == ".json") fronts.push_back(e.path().string());
  }
  std::sort(fronts.begin(), fronts.end());
  for (const auto& f : fronts) marks.push_back({fs::path(f).stem().string(), f});
  return marks;
}

namespace {
std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789/._-+=:,") ==
                        std::string::npos)
    return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
nlohmann::json table_json(const ControllerTable& t) {
  nlohmann::json j = {
      {"id", t.id},
      {"version", t.version},
      {"sha256", t.sha256},
      {"spec_id", t.spec_id},
      {"options", t.options},
      {"dimensions", {{"levels", t.dims.levels}, {"alerts", t.dims.alerts}, {"speeds", t.dims.speeds}}}};
  if (t.objectives)
    j["objectives"] = {
        {"nuisance", t.objectives->nuisance}, {"progress", t.objectives->progress}, {"risk", t.objectives->risk}};
  else
    j["objectives"] = nullptr;
  return j;
}
}  // namespace

Result<nlohmann::json> load_front(const std::string& dir, const std::vector<Mark>& marks, int domain) {
  const fs::path base = fs::absolute(dir);
  const std::string fj = (base / "front.json").string();
  std::ifstream in(fj);
  if (!in) return make_error(fj + ": cannot open (is " + dir + " a safescad-synth search --out directory?)");
  nlohmann::json front;
  try {
    front = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    return make_error(fj + ": not JSON: " + e.what());
  }
  if (!front.is_object() || front.value("format", std::string()) != "safescad-synth-front")
    return make_error(fj + ": \"format\" is not \"safescad-synth-front\"");
  if (!front.contains("members") || !front["members"].is_array() || front["members"].empty())
    return make_error(fj + ": \"members\" must be a non-empty array");

  nlohmann::json out = {{"dir", base.string()}, {"spec_id", front.value("spec_id", std::string())}};
  auto& members = out["members"] = nlohmann::json::array();
  std::vector<std::vector<uint16_t>> member_options;
  const auto& ms = front["members"];
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& m = ms[i];
    const std::string where = fj + ": members[" + std::to_string(i) + "]";
    if (!m.is_object() || !m.contains("table") || !m["table"].is_string())
      return make_error(where + ": \"table\" must name the member's table file");
    const std::string rel = m["table"].get<std::string>();
    // The table must lie inside DIR: front.json is outside input.
    const fs::path p = (base / rel).lexically_normal();
    const std::string ps = p.string(), bs = base.lexically_normal().string();
    if (fs::path(rel).is_absolute() || ps.compare(0, bs.size(), bs) != 0 || rel.find("..") != std::string::npos)
      return make_error(where + ": table \"" + rel + "\" is not inside " + bs);
    auto t = load_table_file(ps);
    if (!t) return make_error(where + ": " + t.error().message);
    if (auto v = validate(*t); !v) return make_error(where + ": " + ps + ": " + v.error().message);
    if (m.contains("options") && m["options"].is_array() && m["options"].get<std::vector<uint16_t>>() != t->options)
      return make_error(where + ": options differ from those in " + ps);
    if (!t->objectives) return make_error(where + ": " + ps + " has no objectives");
    nlohmann::json j = table_json(*t);
    j["index"] = i;
    j["file"] = ps;
    j["table"] = rel;
    j["marks"] = nlohmann::json::array();
    j["publish"] = "safescad-table publish " + shell_quote(ps) + " --domain " + std::to_string(domain);
    members.push_back(std::move(j));
    member_options.push_back(t->options);
  }
  if (front.contains("default") && front["default"].is_object() && front["default"].contains("member"))
    out["search_default"] = front["default"]["member"];
  else
    out["search_default"] = nullptr;

  auto& mk = out["marks"] = nlohmann::json::array();
  for (const auto& mark : marks) {
    auto t = load_table_file(mark.path);
    if (!t) return make_error("marked controller " + mark.label + ": " + t.error().message);
    nlohmann::json j = table_json(*t);
    j["label"] = mark.label;
    j["file"] = fs::absolute(mark.path).string();
    j["publish"] =
        "safescad-table publish " + shell_quote(j["file"].get<std::string>()) + " --domain " + std::to_string(domain);
    j["member"] = nullptr;
    for (size_t i = 0; i < member_options.size(); ++i)
      if (member_options[i] == t->options) {
        j["member"] = i;
        members[i]["marks"].push_back(mark.label);
      }
    mk.push_back(std::move(j));
  }
  return out;
}

}  // namespace safescad::dashboard
