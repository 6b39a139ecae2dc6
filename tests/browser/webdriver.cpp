#include "webdriver.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

namespace safescad::testing {

namespace {
constexpr const char* kElement = "element-6066-11e4-a52e-4f735466cecf";  // the W3C element reference key

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(fd);
  return ntohs(a.sin_port);
}

std::string base64_decode(const std::string& in) {
  static int8_t map[256];
  static bool init = false;
  if (!init) {
    for (auto& m : map) m = -1;
    const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for (int i = 0; i < 64; ++i) map[static_cast<unsigned char>(abc[i])] = static_cast<int8_t>(i);
    init = true;
  }
  std::string out;
  uint32_t acc = 0;
  int bits = 0;
  for (unsigned char c : in) {
    if (map[c] < 0) continue;  // padding and line breaks
    acc = (acc << 6) | static_cast<uint32_t>(map[c]);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<char>((acc >> bits) & 0xff));
    }
  }
  return out;
}
}  // namespace

Browser::Browser(const std::string& dir, int width, int height) : dir_(dir) {
  std::filesystem::create_directories(dir_);
  port_ = free_port();
  driver_ = std::make_unique<launcher::ChildProcess>(
      "chromedriver", std::vector<std::string>{"/usr/bin/chromedriver", "--port=" + std::to_string(port_)},
      dir_ + "/chromedriver.log");
  bool ready = false;
  for (int i = 0; i < 100 && !ready; ++i) {
    httplib::Client c("127.0.0.1", port_);
    auto r = c.Get("/status");
    ready = r && r->status == 200;
    if (!ready) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (!ready) throw std::runtime_error("chromedriver did not start:\n" + driver_->log_tail());
  const std::string profile = dir_ + "/profile";
  std::filesystem::remove_all(profile);
  // Flags that work as root in a container; no network beyond what the page asks for.
  const nlohmann::json args = {"--headless",
                               "--no-sandbox",
                               "--disable-gpu",
                               "--disable-quic",
                               "--no-first-run",
                               "--disable-background-networking",
                               "--disable-component-update",
                               "--disable-sync",
                               "--disable-dev-shm-usage",
                               "--user-data-dir=" + profile,
                               "--window-size=" + std::to_string(width) + "," + std::to_string(height)};
  const nlohmann::json caps = {
      {"capabilities",
       {{"alwaysMatch",
         {{"browserName", "chrome"}, {"goog:chromeOptions", {{"binary", "/usr/bin/chromium"}, {"args", args}}}}}}}};
  const auto r = call("POST", "/session", caps);
  session_ = r.at("sessionId").get<std::string>();
  browser_pid_ = r.at("capabilities").value("goog:processID", 0);
}

Browser::~Browser() {
  try {
    if (!session_.empty()) call("DELETE", "/session/" + session_);
  } catch (...) {
  }
  if (driver_) driver_->stop(3000);
  // The browser outlives a killed chromedriver: end it by its own pid if it is still there.
  if (browser_pid_ > 0 && ::kill(browser_pid_, 0) == 0) ::kill(browser_pid_, SIGKILL);
}

nlohmann::json Browser::call(const char* method, const std::string& path, const nlohmann::json& body) {
  httplib::Client c("127.0.0.1", port_);
  c.set_read_timeout(60, 0);
  const std::string m = method;
  httplib::Result r = m == "GET" ? c.Get(path.c_str())
                      : m == "DELETE"
                          ? c.Delete(path.c_str())
                          : c.Post(path.c_str(), body.is_null() ? std::string("{}") : body.dump(), "application/json");
  if (!r)
    throw std::runtime_error(m + " " + path + ": no answer from chromedriver (" + httplib::to_string(r.error()) + ")");
  nlohmann::json j = nlohmann::json::parse(r->body, nullptr, false);
  if (r->status != 200 || j.is_discarded())
    throw std::runtime_error(m + " " + path + ": HTTP " + std::to_string(r->status) + ": " + r->body.substr(0, 600));
  return j.value("value", nlohmann::json());
}

void Browser::open(const std::string& url) { call("POST", "/session/" + session_ + "/url", {{"url", url}}); }

nlohmann::json Browser::run(const std::string& script, const nlohmann::json& args) {
  return call("POST", "/session/" + session_ + "/execute/sync", {{"script", script}, {"args", args}});
}

bool Browser::wait_for(const std::string& condition, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  do {
    if (run("return !!(" + condition + ");").get<bool>()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  } while (std::chrono::steady_clock::now() < end);
  return false;
}

std::string Browser::find(const std::string& css) {
  const auto v = call("POST", "/session/" + session_ + "/elements", {{"using", "css selector"}, {"value", css}});
  if (!v.is_array() || v.empty()) return {};
  if (!v[0].contains(kElement)) throw std::runtime_error("find " + css + ": unexpected answer " + v.dump());
  return v[0][kElement].get<std::string>();
}

void Browser::click(const std::string& element) {
  call("POST", "/session/" + session_ + "/element/" + element + "/click", nlohmann::json::object());
}

void Browser::hover(const std::string& element) {
  const nlohmann::json move = {
      {"type", "pointerMove"}, {"duration", 0}, {"x", 0}, {"y", 0}, {"origin", {{kElement, element}}}};
  const nlohmann::json actions = {
      {"actions",
       {{{"type", "pointer"}, {"id", "mouse"}, {"parameters", {{"pointerType", "mouse"}}}, {"actions", {move}}}}}};
  call("POST", "/session/" + session_ + "/actions", actions);
}

void Browser::screenshot(const std::string& path) {
  const std::string png = base64_decode(call("GET", "/session/" + session_ + "/screenshot").get<std::string>());
  std::ofstream(path, std::ios::binary) << png;
}

}  // namespace safescad::testing
