#include "safescad/dashboard/report.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "safescad/controller_table.hpp"
#include "safescad/dashboard/assets.hpp"
#include "safescad/markup.hpp"

namespace safescad::dashboard {

namespace {
namespace fs = std::filesystem;

std::string asset(const char* path) {
  const Asset* a = find_asset(path);
  if (!a) throw std::logic_error(std::string("report: no embedded asset ") + path);
  return {a->data, a->size};
}

std::string base64(const std::vector<unsigned char>& b) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < b.size(); i += 3) {
    const uint32_t n = (uint32_t{b[i]} << 16) | (i + 1 < b.size() ? uint32_t{b[i + 1]} << 8 : 0u) |
                       (i + 2 < b.size() ? uint32_t{b[i + 2]} : 0u);
    out += k[(n >> 18) & 63];
    out += k[(n >> 12) & 63];
    out += i + 1 < b.size() ? k[(n >> 6) & 63] : '=';
    out += i + 2 < b.size() ? k[n & 63] : '=';
  }
  return out;
}

// The CSP source of an inline element's exact text: 'sha256-<base64 of the digest>'.
std::string csp_hash(const std::string& text) {
  const std::string hex = sha256_hex(text);
  std::vector<unsigned char> bytes;
  for (size_t i = 0; i + 1 < hex.size(); i += 2)
    bytes.push_back(static_cast<unsigned char>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return "'sha256-" + base64(bytes) + "'";
}

// The vehicle view's markup: the one in the live page (assets/index.html), between its
// view markers, so the report and the live page show the same elements.
std::string view_markup() {
  const std::string page = asset("/index.html");
  const auto a = page.find("<!-- view");
  const auto b = page.find("<!-- /view -->");
  if (a == std::string::npos || b == std::string::npos || b < a)
    throw std::logic_error("report: assets/index.html has no <!-- view --> ... <!-- /view --> section");
  const auto start = page.find("-->", a) + 3;
  return page.substr(start, b - start);
}

constexpr const char* kDataOpen = "<script type=\"application/json\" id=\"report-data\">";

// A whole page: the style sheet and each script inline, each allowed by its hash and
// nothing else (default-src 'none': no fetch, no frame, no font, no connection).
std::string page(const std::string& title, const std::string& body, const std::vector<const char*>& scripts,
                 const nlohmann::json& data) {
  const std::string css = asset("/assets/app.css");
  std::vector<std::string> js;
  std::string script_src;
  for (const char* s : scripts) {
    js.push_back(asset(s));
    if (js.back().find("</script") != std::string::npos)
      throw std::logic_error(std::string("report: ") + s + " contains </script");
    script_src += " " + csp_hash(js.back());
  }
  std::string o;
  o.reserve(css.size() + 65536);
  o += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  o += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; script-src" + script_src +
       "; style-src " + csp_hash(css) + "; img-src data:; base-uri 'none'; form-action 'none'\">\n";
  o += "<meta name=\"generator\" content=\"safescad-dashboard report\">\n";
  o += "<title>" + markup_escape(title) + "</title>\n<style>" + css + "</style>\n</head>\n";
  o += "<body class=\"report\" data-ready=\"0\">\n" + body;
  o += kDataOpen + json_for_script(data) + "</script>\n";
  for (const auto& s : js) o += "<script>" + s + "</script>\n";
  o += "</body>\n</html>\n";
  return o;
}

const char* kValidationBody = R"(<header>
  <h1>Safe-SCAD validation report</h1>
  <span id="report-meta" class="muted"></span>
</header>
<main id="validation">
  <section class="card wide">
    <h2>Measured against predicted</h2>
    <p id="verdict" class="muted"></p>
    <svg id="vs-chart" class="chart tall"></svg>
    <p class="legend"><span class="key predicted"></span> exact prediction (&plusmn; its certified bound)
      <span class="key measured"></span> measured mean and its confidence interval; dots: one per journey</p>
    <table class="grid" id="objectives"><thead><tr><th>objective</th><th>predicted</th><th>bound</th><th>measured mean</th><th>interval</th><th>journeys</th><th>relative difference</th><th>prediction inside</th></tr></thead><tbody></tbody></table>
    <p id="paired" class="muted" hidden></p>
    <p id="mrm" class="muted" hidden></p>
    <p id="mismatches" class="warn" hidden></p>
  </section>
  <section class="card wide">
    <h2>Per-journey distribution</h2>
    <svg id="dist-chart" class="chart tall"></svg>
    <p class="legend">histogram of the per-journey values; <span class="key predicted"></span> prediction <span class="key measured"></span> measured mean</p>
    <details><summary>every journey</summary>
    <table class="grid" id="journeys"><thead><tr><th>seed</th><th>nuisance</th><th>progress (km)</th><th>risk</th><th>level changes</th><th>alerts raised</th><th>transition demands</th><th>MRMs</th></tr></thead><tbody></tbody></table>
    </details>
  </section>
</main>
)";
}  // namespace

std::string json_for_script(const nlohmann::json& json) {
  // Replace-invalid-UTF-8 rather than throw: a vehicle id with bad bytes still gives a page.
  const std::string s = json.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::string o;
  o.reserve(s.size() + s.size() / 16);
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c == '<')
      o += "\\u003c";
    else if (c == '>')
      o += "\\u003e";
    else if (c == '&')
      o += "\\u0026";
    else if (c == '\xe2' && i + 2 < s.size() && s[i + 1] == '\x80' && (s[i + 2] == '\xa8' || s[i + 2] == '\xa9')) {
      o += s[i + 2] == '\xa8' ? "\\u2028" : "\\u2029";
      i += 2;
    } else {
      o += c;
    }
  }
  return o;
}

std::string journey_report_html(const nlohmann::json& state, const nlohmann::json& summary,
                                const nlohmann::json& info) {
  std::string body = R"(<header>
  <h1>Safe-SCAD journey report</h1>
  <span id="report-meta" class="muted"></span>
</header>
<section class="card wide report-summary">
  <h2>The journey</h2>
  <p id="report-notes" class="muted"></p>
  <table class="grid" id="report-summary"><thead><tr><th></th><th>nuisance</th><th>progress (km)</th><th>risk</th><th>true level changes</th><th>alerts raised</th><th>transition demands</th><th>MRMs</th><th>table</th></tr></thead><tbody></tbody></table>
</section>
<div id="vehicles" class="tabs"></div>
<p id="empty" class="muted">No vehicle was seen on the DDS domain during the journey.</p>
)";
  body += view_markup();
  nlohmann::json data = {{"kind", "journey"}, {"state", state}, {"summary", summary}, {"info", info}};
  std::string title = "Safe-SCAD journey report";
  if (info.is_object() && info.contains("journey_s") && info["journey_s"].is_number())
    title += " (" + std::to_string(static_cast<long long>(info["journey_s"].get<double>())) + " s)";
  return page(title, body, {"/assets/plot.js", "/assets/view.js", "/assets/report.js"}, data);
}

std::string validation_report_html(const nlohmann::json& validation) {
  std::string title = "Safe-SCAD validation report";
  if (validation.contains("controller") && validation["controller"].is_string())
    title += ": " + validation["controller"].get<std::string>();
  nlohmann::json data = {{"kind", "validation"}, {"validation", validation}};
  return page(title, kValidationBody, {"/assets/plot.js", "/assets/validation.js"}, data);
}

Result<nlohmann::json> report_data(const std::string& html) {
  const std::string open = kDataOpen;
  const size_t a = html.find(open);
  if (a == std::string::npos) return make_error("not a safescad report: no report-data element");
  const size_t b = html.find("</script>", a);
  if (b == std::string::npos) return make_error("report-data element is not closed");
  auto j = nlohmann::json::parse(html.begin() + static_cast<std::ptrdiff_t>(a + open.size()),
                                 html.begin() + static_cast<std::ptrdiff_t>(b), nullptr, false);
  if (j.is_discarded()) return make_error("report-data element does not hold valid JSON");
  return j;
}

Result<void> check_report_path(const std::string& path) {
  if (path.empty()) return make_error("report path is empty");
  std::error_code ec;
  const fs::path p(path);
  if (fs::is_directory(p, ec)) return make_error("report " + path + " is a directory");
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!fs::is_directory(dir, ec))
    return make_error("report " + path + ": directory " + dir.string() + " does not exist");
  // The page is written through PATH.tmp and a rename: the directory must be writable.
  if (access(dir.c_str(), W_OK | X_OK) != 0)
    return make_error("report " + path + ": directory " + dir.string() + " is not writable (" + std::strerror(errno) +
                      ")");
  if (fs::exists(p, ec) && access(p.c_str(), W_OK) != 0)
    return make_error("report " + path + " is not writable (" + std::strerror(errno) + ")");
  return {};
}

Result<void> write_report(const std::string& path, const std::string& html) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return make_error("cannot write the report to " + tmp + ": " + std::strerror(errno));
    out.write(html.data(), static_cast<std::streamsize>(html.size()));
    out.close();
    if (!out) {
      std::remove(tmp.c_str());
      return make_error("cannot write the report to " + tmp + ": " + std::strerror(errno));
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    return make_error("cannot move the report to " + path + ": " + why);
  }
  return {};
}

}  // namespace safescad::dashboard
