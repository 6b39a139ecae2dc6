#include "safescad/launcher/loop.hpp"

#include <signal.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace safescad::launcher {

const std::vector<std::string> kStageOrder = {"monitor", "analyse", "adapt", "plan", "execute"};

std::string exact_arg(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

LoopLauncher::LoopLauncher(LoopOptions o) : o_(std::move(o)) {
  if (o_.dir.empty()) throw std::invalid_argument("LoopLauncher: no directory for the stages' logs and stats");
  if (!(o_.time_scale > 0)) throw std::invalid_argument("LoopLauncher: time scale must be > 0");
  fs::create_directories(o_.dir);
}

LoopLauncher::~LoopLauncher() { stop_all(3000); }

std::vector<std::string> LoopLauncher::argv(const std::string& stage, const std::vector<std::string>& extra) const {
  std::vector<std::string> a = {
      o_.bin_dir + "/safescad-" + stage, "--domain",   std::to_string(o_.domain),  "--time-scale",
      exact_arg(o_.time_scale),          "--epoch-ns", std::to_string(o_.epoch_ns)};
  if (!o_.log_level.empty()) a.insert(a.end(), {"--log-level", o_.log_level});
  a.insert(a.end(), {"--stats", stats_path(stage)});
  const bool own_config = std::find(extra.begin(), extra.end(), "--config") != extra.end();
  const std::string conf = o_.config_dir + "/" + stage + ".toml";
  if (!own_config && !o_.config_dir.empty() && fs::exists(conf)) a.insert(a.end(), {"--config", conf});
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

std::vector<std::string> LoopLauncher::observer_argv(const std::string& name,
                                                     const std::vector<std::string>& extra) const {
  std::vector<std::string> a = {o_.bin_dir + "/safescad-" + name, "--domain", std::to_string(o_.domain), "--time-scale",
                                exact_arg(o_.time_scale)};
  if (!o_.log_level.empty()) a.insert(a.end(), {"--log-level", o_.log_level});
  a.insert(a.end(), {"--stats", stats_path(name)});
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

ChildProcess& LoopLauncher::spawn(const std::string& name, std::vector<std::string> cmd, std::vector<std::string> env) {
  if (auto it = kids_.find(name); it != kids_.end() && !it->second->poll())
    throw std::logic_error("LoopLauncher: stage " + name + " is already running");
  std::vector<std::string> e = o_.env;
  e.insert(e.end(), env.begin(), env.end());
  fs::remove(stats_path(name));
  started_[name] = {cmd, e};
  auto kid = std::make_unique<ChildProcess>(name, cmd, log_path(name), e);
  if (std::find(order_.begin(), order_.end(), name) == order_.end()) order_.push_back(name);
  return *(kids_[name] = std::move(kid));
}

ChildProcess& LoopLauncher::start(const std::string& stage, const std::vector<std::string>& extra,
                                  const std::vector<std::string>& env, const std::vector<std::string>& prefix) {
  std::vector<std::string> cmd = prefix;
  const auto a = argv(stage, extra);
  cmd.insert(cmd.end(), a.begin(), a.end());
  return spawn(stage, std::move(cmd), env);
}

ChildProcess& LoopLauncher::start_observer(const std::string& name, const std::vector<std::string>& extra) {
  return spawn(name, observer_argv(name, extra), {});
}

ChildProcess& LoopLauncher::restart(const std::string& stage) {
  const Started s = started_.at(stage);
  kids_.at(stage)->poll();
  return *(kids_[stage] = std::make_unique<ChildProcess>(stage, s.argv, log_path(stage), s.env));
}

std::vector<ChildProcess*> LoopLauncher::stages() {
  std::vector<ChildProcess*> out;
  for (const auto& n : order_) out.push_back(kids_.at(n).get());
  return out;
}

std::optional<std::string> LoopLauncher::check(const std::string& ender) {
  if (auto rc = kids_.at(ender)->poll())
    return *rc == 0 ? std::string() : "stage " + ender + " exited with code " + std::to_string(*rc);
  for (const auto& n : order_)
    if (n != ender)
      if (auto rc = kids_.at(n)->poll()) return "stage " + n + " exited early with code " + std::to_string(*rc);
  return std::nullopt;
}

std::map<std::string, int> LoopLauncher::stop_all(int grace_ms) {
  std::vector<std::string> seq;
  for (const auto& n : kStageOrder)
    if (kids_.count(n)) seq.push_back(n);
  for (auto it = order_.rbegin(); it != order_.rend(); ++it)
    if (std::find(seq.begin(), seq.end(), *it) == seq.end()) seq.push_back(*it);
  std::map<std::string, int> rc;
  for (const auto& n : seq) {
    ChildProcess& k = *kids_.at(n);
    k.sample_resources();
    rc[n] = k.stop(grace_ms);
  }
  return rc;
}

void LoopLauncher::sample_resources() {
  for (auto& [n, k] : kids_) k->sample_resources();
}

std::map<std::string, nlohmann::json> LoopLauncher::read_stats(std::vector<std::string>* errors) const {
  std::map<std::string, nlohmann::json> out;
  for (const auto& n : order_) {
    std::ifstream in(stats_path(n));
    if (!in) continue;
    try {
      out[n] = nlohmann::json::parse(in);
    } catch (const std::exception& e) {
      const std::string why = "stats of " + n + " (" + stats_path(n) + ") unreadable: " + e.what();
      if (!errors) throw std::runtime_error(why);
      errors->push_back(why);
    }
  }
  return out;
}

std::string LoopLauncher::failure_logs(int lines, bool all_stages) const {
  std::string s;
  for (const auto& n : order_) {
    const ChildProcess& k = *kids_.at(n);
    const auto rc = k.exit_code();
    if (all_stages || (rc && *rc != 0 && *rc != 128 + SIGTERM))
      s += "  last lines of " + k.log_path() + ":\n" + k.log_tail(lines);
  }
  return s;
}

}  // namespace safescad::launcher
