// A small W3C WebDriver client over cpp-httplib, enough to drive Debian's headless
// Chromium through chromedriver from a GoogleTest: open a page, run a script, click,
// hover, take a screenshot. No npm, no Selenium.
#pragma once
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "safescad/launcher/process.hpp"

namespace safescad::testing {

class Browser {
 public:
  /// Starts chromedriver on a free port and a headless Chromium session with a fresh
  /// profile under `dir`. Throws std::runtime_error with chromedriver's log on failure.
  explicit Browser(const std::string& dir, int width = 1400, int height = 1800);
  ~Browser();
  Browser(const Browser&) = delete;
  Browser& operator=(const Browser&) = delete;

  void open(const std::string& url);
  /// Runs `script` (a function body; `arguments` holds args) and returns its value.
  nlohmann::json run(const std::string& script, const nlohmann::json& args = nlohmann::json::array());
  /// Polls `condition` (a JS expression) until true or timeout; returns whether it held.
  bool wait_for(const std::string& condition, double timeout_s);
  /// The WebDriver element id of the first match of a CSS selector (empty: none).
  std::string find(const std::string& css);
  void click(const std::string& element);
  void hover(const std::string& element);
  /// Saves a PNG of the viewport.
  void screenshot(const std::string& path);

 private:
  nlohmann::json call(const char* method, const std::string& path, const nlohmann::json& body = nullptr);
  std::string dir_;
  int port_ = 0;
  std::unique_ptr<launcher::ChildProcess> driver_;
  std::string session_;
  int browser_pid_ = 0;
};

}  // namespace safescad::testing
