// The self-contained reports (dashboard/src/report.cpp): the observer's record in, a page
// out with the series, the live view's markup and scripts inline, a CSP that allows only
// those scripts, no external URL, and untrusted strings kept out of the markup.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>

#include "safescad/controller_table.hpp"
#include "safescad/dashboard/observer.hpp"
#include "safescad/dashboard/report.hpp"
#include "safescad/table_message.hpp"

using namespace safescad;
using namespace safescad::dashboard;
namespace fs = std::filesystem;

namespace {
const std::string kHostile = "</script><img src=x onerror=alert(1)>&\"'<!--";
const std::string kHostileSigner = "<svg/onload=x()>";  // key ids are 16 characters

msg::Stamp stamp(uint64_t seq, double t_s) {
  msg::Stamp s{};
  s.seq = seq;
  s.sim_ns = static_cast<int64_t>(t_s * 1e9);
  s.wall_ns = 1'000'000'000'000 + s.sim_ns;
  s.origin_wall_ns = s.wall_ns;
  return s;
}

// A short journey of one vehicle: A, S, I (level), alerts switched on twice, a transition
// demand and an MRM, samples every second; the plan names a table with a hostile id.
nlohmann::json journey(const std::string& vehicle, const std::string& table_id) {
  ObserverOptions o;
  o.journey_s = 60;
  Observer obs(o);
  uint64_t seq = 0;
  for (int t = 0; t <= 60; ++t) {
    msg::SensorSample s{};
    copy_bounded(s.vehicle_id, vehicle);
    s.stamp = stamp(++seq, t);
    s.truth_valid = true;
    s.true_level = static_cast<safescad_msg_Level>(t < 20 ? 0 : t < 40 ? 1 : 2);
    s.speed_kmh = 60;
    obs.on_sample(s, 1);
  }
  const std::pair<double, Level> levels[] = {{0, Level::Attentive}, {21, Level::Semi}, {41, Level::Inattentive}};
  for (const auto& [t, l] : levels) {
    msg::Attentiveness a{};
    copy_bounded(a.vehicle_id, vehicle);
    a.stamp = stamp(++seq, t);
    a.level = static_cast<safescad_msg_Level>(l);
    copy_bounded(a.analyser, "oracle");
    obs.on_attentiveness(a, 2);
  }
  // The table arrives on the topic, signed by a hostile key id.
  ControllerTable tab = default_table();
  tab.id = table_id;
  tab.version = 7;
  seal(tab);
  TableMessage tm;
  const std::vector<unsigned char> sig(64, 0xab);
  to_message(tab, vehicle, stamp(++seq, 1), tm, sig, kHostileSigner);
  obs.on_table(tm.m, 5);
  msg::Plan p{};
  copy_bounded(p.vehicle_id, vehicle);
  p.stamp = stamp(++seq, 21);
  p.level = safescad_msg_LEVEL_SEMI;
  copy_bounded(p.table_id, table_id);
  p.table_version = 7;
  obs.on_plan(p, 3);
  // alerts: haptic on (1), acoustic added (2), both off, acoustic again (3): three marks
  const struct {
    double t;
    uint32_t alerts;
    bool td, mrm;
  } cmds[] = {{0, 0, false, false},  {22, 1, false, false}, {42, 3, false, false},
              {50, 0, false, false}, {52, 2, true, false},  {57, 2, true, true}};
  for (const auto& c : cmds) {
    msg::ActuatorCommand m{};
    copy_bounded(m.vehicle_id, vehicle);
    m.stamp = stamp(++seq, c.t);
    m.alerts = c.alerts;
    m.acoustic = (c.alerts & 2) != 0;
    m.haptic = (c.alerts & 1) != 0;
    m.speed_setpoint_kmh = 60;
    m.transition_demand = c.td;
    m.mrm = c.mrm;
    obs.on_command(m, 4);
  }
  return obs.snapshot();
}

// The text of <script type="application/json" id="report-data">, parsed.
nlohmann::json embedded_data(const std::string& html) {
  auto j = report_data(html);
  EXPECT_TRUE(j.ok()) << (j ? "" : j.error().message);
  return j ? *j : nlohmann::json();
}

std::string base64(const std::string& hex) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string bytes, out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) bytes += static_cast<char>(std::stoi(hex.substr(i, 2), nullptr, 16));
  int val = 0, bits = -6;
  for (unsigned char c : bytes) {
    val = (val << 8) + c;
    bits += 8;
    while (bits >= 0) {
      out += k[(val >> bits) & 63];
      bits -= 6;
    }
  }
  if (bits > -6) out += k[((val << 8) >> (bits + 8)) & 63];
  while (out.size() % 4) out += '=';
  return out;
}

// Nothing in the page names anything to fetch: no src/href attributes, no CSS url() or
// @import, and the only absolute URL is the SVG namespace name (an identifier, never loaded).
void expect_self_contained(const std::string& page) {
  // The embedded data is JSON text that no browser parses as markup (checked apart).
  const std::string open = "<script type=\"application/json\" id=\"report-data\">";
  const auto a = page.find(open), b = page.find("</script>", a);
  ASSERT_NE(a, std::string::npos);
  const std::string html = page.substr(0, a) + page.substr(b + 9);
  EXPECT_FALSE(std::regex_search(
      html, std::regex(R"(<[^>]*\s(src|href|srcset|action|formaction|poster|data)\s*=)", std::regex::icase)));
  EXPECT_EQ(html.find("url("), std::string::npos);
  EXPECT_EQ(html.find("@import"), std::string::npos);
  std::string rest = html;
  for (size_t p; (p = rest.find("http://www.w3.org/2000/svg")) != std::string::npos;) rest.erase(p, 26);
  EXPECT_FALSE(std::regex_search(rest, std::regex(R"(https?:|wss?:|//[a-z0-9.-]+\.[a-z]{2,}/)", std::regex::icase)));
  EXPECT_NE(html.find("<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; script-src 'sha256-"),
            std::string::npos);
  // Every executable script is allowed by its own hash, and only those.
  const std::regex script(R"(<script>([\s\S]*?)</script>)");
  int scripts = 0;
  for (std::sregex_iterator it(html.begin(), html.end(), script), end; it != end; ++it, ++scripts)
    EXPECT_NE(html.find("'sha256-" + base64(sha256_hex((*it)[1].str())) + "'"), std::string::npos)
        << "script " << scripts << " not in the CSP";
  EXPECT_GE(scripts, 2);
  const std::regex style(R"(<style>([\s\S]*?)</style>)");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(html, m, style));
  EXPECT_NE(html.find("style-src 'sha256-" + base64(sha256_hex(m[1].str())) + "'"), std::string::npos);
  const auto csp_end = html.find("\">", html.find("Content-Security-Policy"));
  const std::string csp = html.substr(0, csp_end);
  EXPECT_EQ(csp.find("unsafe-inline"), std::string::npos);
  EXPECT_EQ(csp.find("unsafe-eval"), std::string::npos);
}
}  // namespace

TEST(Report, JourneyPageCarriesTheSeriesTheViewAndNoExternalUrl) {
  const std::string vehicle = "car<b>1</b>";
  const nlohmann::json state = journey(vehicle, kHostile);
  const nlohmann::json summary = {{"alerts_raised", 3}, {"transition_demands", 1}, {"mrms", 1}, {"nuisance", 12.5}};
  const std::string html = journey_report_html(state, summary, {{"journey_s", 60}, {"analyser", "oracle"}});

  expect_self_contained(html);
  // The live view's own markup and renderer, inline.
  for (const char* id : {"id=\"level-chart\"", "id=\"setpoint-chart\"", "id=\"objectives-chart\"",
                         "id=\"table-signer\"", "id=\"health\"", "id=\"estimate-chart\"", "function renderVehicle(",
                         "function levelTimeline(", "function commandMarks(", "renderReport();"})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  // The data: every series of the journey, the summary, unchanged by the escaping.
  const nlohmann::json d = embedded_data(html);
  EXPECT_EQ(d["kind"], "journey");
  EXPECT_EQ(d["summary"], summary);
  const auto& v = d["state"]["vehicles"][vehicle];
  ASSERT_TRUE(v.is_object()) << d["state"]["vehicles"].dump();
  EXPECT_EQ(v["series"]["level"], nlohmann::json::parse("[[0.0, 0], [21.0, 1], [41.0, 2]]"));
  EXPECT_EQ(v["series"]["truth"].size(), 3u);
  EXPECT_EQ(v["series"]["command"].size(), 6u);
  EXPECT_EQ(v["series"]["objectives"].size(), 61u);  // one per journey second (objectives_step_s)
  EXPECT_EQ(v["series"]["objectives"].back()[0], 60.0);
  EXPECT_EQ(v["counts"]["alerts_raised"], 3);
  EXPECT_EQ(v["counts"]["transition_demands"], 1);
  EXPECT_EQ(v["counts"]["mrms"], 1);
  EXPECT_EQ(v["active_table"]["id"], kHostile);
  EXPECT_EQ(v["active_table"]["version"], 7);
  EXPECT_EQ(v["active_table"]["source"], "topic");
  EXPECT_EQ(v["active_table"]["key_id"], kHostileSigner);
  EXPECT_EQ(v["tables"][0]["key_id"], kHostileSigner);
  // The hostile strings never appear as markup: not raw, not as a closing tag.
  EXPECT_EQ(html.find(kHostile), std::string::npos);
  EXPECT_EQ(html.find("<img"), std::string::npos);
  EXPECT_EQ(html.find("<b>1</b>"), std::string::npos);
  EXPECT_EQ(html.find(kHostileSigner), std::string::npos);
  EXPECT_EQ(html.find("<svg/onload"), std::string::npos);
  EXPECT_EQ(html.find("<!--\""), std::string::npos);
  // The scripts write loop strings as text only.
  EXPECT_EQ(html.find("innerHTML"), std::string::npos);
  EXPECT_EQ(html.find("insertAdjacentHTML"), std::string::npos);
  EXPECT_EQ(html.find("document.write"), std::string::npos);
}

TEST(Report, JsonForScriptEscapesEverythingThatCouldEndTheElement) {
  const nlohmann::json j = {{"a", "</script><!-- & -->"}, {"b", "line\u2028sep\u2029"}, {"n", 1.5}};
  const std::string s = json_for_script(j);
  for (const char* bad : {"<", ">", "&", "\u2028", "\u2029"}) EXPECT_EQ(s.find(bad), std::string::npos) << bad;
  EXPECT_EQ(nlohmann::json::parse(s), j);
  // Invalid UTF-8 (a vehicle id is bytes off the wire) still gives a page.
  EXPECT_NO_THROW(json_for_script(nlohmann::json{{"v", std::string("a\xff"
                                                                   "b")}}));
}

TEST(Report, ValidationPageCarriesTheComparisonAndEscapesTheController) {
  nlohmann::json val = {{"format", "safescad-validation"},
                        {"controller", kHostile + " v1"},
                        {"analyser", "oracle"},
                        {"mode", "in-process"},
                        {"journeys", 3},
                        {"journey_s", 600},
                        {"first_seed", 1},
                        {"confidence", 0.99},
                        {"spec_id", "default"},
                        {"all_inside", true}};
  for (const char* k : {"nuisance", "progress", "risk"})
    val["objectives"][k] = {{"predicted", 10.0},
                            {"predicted_bound", 1e-9},
                            {"measured", {{"n", 3}, {"mean", 10.5}, {"lo", 9.0}, {"hi", 12.0}, {"confidence", 0.99}}},
                            {"inside", true},
                            {"relative_difference", 0.05}};
  val["per_journey"] = nlohmann::json::array();
  for (int i = 0; i < 3; ++i)
    val["per_journey"].push_back(
        {{"seed", 1 + i}, {"nuisance", 9.5 + i}, {"progress_km", 10.0 + i}, {"risk", 11.0 - i}});
  const std::string html = validation_report_html(val);
  expect_self_contained(html);
  EXPECT_EQ(html.find(kHostile), std::string::npos);
  EXPECT_EQ(html.find("<img"), std::string::npos);
  // The title names the controller, HTML-escaped.
  EXPECT_NE(html.find("<title>Safe-SCAD validation report: &lt;/script&gt;&lt;img src=x"), std::string::npos);
  for (const char* id : {"id=\"vs-chart\"", "id=\"dist-chart\"", "id=\"objectives\"", "id=\"journeys\"",
                         "function drawVs(", "function drawDist("})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  const nlohmann::json d = embedded_data(html);
  EXPECT_EQ(d["kind"], "validation");
  EXPECT_EQ(d["validation"], val);
}

TEST(Report, BadPathsAreRefusedBeforeAnythingRuns) {
  const std::string dir = ::testing::TempDir() + "safescad-report-" + std::to_string(getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto r = check_report_path(dir);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("is a directory"), std::string::npos) << r.error().message;
  r = check_report_path(dir + "/no/such/dir/report.html");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("does not exist"), std::string::npos) << r.error().message;
  EXPECT_FALSE(check_report_path(""));
  // A good path is accepted without creating anything.
  EXPECT_TRUE(check_report_path(dir + "/report.html"));
  EXPECT_FALSE(fs::exists(dir + "/report.html"));
  ASSERT_TRUE(write_report(dir + "/report.html", "<!DOCTYPE html>x"));
  std::ifstream in(dir + "/report.html");
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(in)), {}), "<!DOCTYPE html>x");
  EXPECT_FALSE(fs::exists(dir + "/report.html.tmp"));
  auto w = write_report(dir + "/missing/report.html", "x");
  ASSERT_FALSE(w);
  EXPECT_NE(w.error().message.find(dir + "/missing/report.html"), std::string::npos) << w.error().message;
  fs::remove_all(dir);
}

TEST(Report, ReportDataReadsBackWhatThePageCarriesAndNamesWhatIsMissing) {
  const std::string page = validation_report_html({{"controller", "</script><b>x"}});
  const auto data = report_data(page);
  ASSERT_TRUE(data.ok()) << data.error().message;
  EXPECT_EQ((*data)["kind"], "validation");
  EXPECT_EQ((*data)["validation"]["controller"], "</script><b>x");

  const auto none = report_data("<html><body>no data</body></html>");
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().message.find("no report-data element"), std::string::npos) << none.error().message;
  const std::string open = "<script type=\"application/json\" id=\"report-data\">";
  const auto unclosed = report_data(open + "{}");
  ASSERT_FALSE(unclosed.ok());
  EXPECT_NE(unclosed.error().message.find("not closed"), std::string::npos) << unclosed.error().message;
  const auto bad = report_data(open + "{\"kind\": </script>");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("valid JSON"), std::string::npos) << bad.error().message;
}
