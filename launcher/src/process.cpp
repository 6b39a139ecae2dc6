#include "safescad/launcher/process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

extern char** environ;

namespace safescad::launcher {

ChildProcess::ChildProcess(std::string name, const std::vector<std::string>& argv, const std::string& log_path,
                           const std::vector<std::string>& extra_env)
    : name_(std::move(name)), log_(log_path) {
  if (argv.empty()) throw std::invalid_argument("ChildProcess " + name_ + ": empty argv");
  if (access(argv[0].c_str(), X_OK) != 0)
    throw std::runtime_error("cannot start " + name_ + ": " + argv[0] + " is not an executable (" +
                             std::strerror(errno) + ")");
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::vector<std::string> env_store;
  for (char** e = environ; *e; ++e) {
    const std::string entry(*e);
    const auto eq = entry.find('=');
    bool overridden = false;
    for (const auto& x : extra_env) overridden = overridden || x.compare(0, x.find('=') + 1, entry, 0, eq + 1) == 0;
    if (!overridden) env_store.push_back(entry);
  }
  for (const auto& x : extra_env) env_store.push_back(x);
  std::vector<char*> env;
  for (auto& e : env_store) env.push_back(e.data());
  env.push_back(nullptr);

  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawn_file_actions_addclose(&fa, 0);
  posix_spawnattr_t at;
  posix_spawnattr_init(&at);
  sigset_t none, all;
  sigemptyset(&none);
  sigfillset(&all);
  posix_spawnattr_setsigmask(&at, &none);
  posix_spawnattr_setsigdefault(&at, &all);
  posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  const int rc = posix_spawn(&pid_, argv[0].c_str(), &fa, &at, args.data(), env.data());
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&at);
  if (rc != 0) throw std::runtime_error("cannot start " + name_ + " (" + argv[0] + "): " + std::strerror(rc));
}

ChildProcess::ChildProcess(ChildProcess&& o) noexcept
    : name_(std::move(o.name_)),
      log_(std::move(o.log_)),
      pid_(std::exchange(o.pid_, -1)),
      exit_(o.exit_),
      peak_rss_kib_(o.peak_rss_kib_),
      cpu_s_(o.cpu_s_) {}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && !exit_) stop(2000);
}

std::optional<int> ChildProcess::poll() {
  if (exit_ || pid_ <= 0) return exit_;
  int status = 0;
  const pid_t r = waitpid(pid_, &status, WNOHANG);
  if (r == pid_) exit_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return exit_;
}

void ChildProcess::kill_now(int sig) {
  if (pid_ > 0 && !exit_) ::kill(pid_, sig);
}

int ChildProcess::stop(int grace_ms) {
  if (pid_ <= 0) return -1;
  if (poll()) return *exit_;
  ::kill(pid_, SIGTERM);
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(grace_ms);
  while (std::chrono::steady_clock::now() < until) {
    if (poll()) return *exit_;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(pid_, SIGKILL);
  int status = 0;
  waitpid(pid_, &status, 0);
  exit_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return *exit_;
}

void ChildProcess::sample_resources() {
  if (pid_ <= 0 || exit_) return;
  std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
  std::string key;
  while (status >> key) {
    if (key == "VmRSS:") {
      long kib = 0;
      status >> kib;
      rss_kib_ = kib;
      if (kib > peak_rss_kib_) peak_rss_kib_ = kib;
      break;
    }
    std::string rest;
    std::getline(status, rest);
  }
  std::ifstream stat("/proc/" + std::to_string(pid_) + "/stat");
  std::string line;
  if (std::getline(stat, line)) {
    // Fields after the command name (which may contain spaces) start behind ") ".
    const auto close = line.rfind(')');
    if (close != std::string::npos) {
      std::istringstream in(line.substr(close + 2));
      std::string field;
      unsigned long long utime = 0, stime = 0;
      for (int i = 3; i <= 15 && in >> field; ++i) {
        if (i == 14) utime = std::stoull(field);
        if (i == 15) stime = std::stoull(field);
      }
      cpu_s_ = static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
    }
  }
}

std::string ChildProcess::log_tail(int lines) const {
  std::ifstream in(log_);
  std::deque<std::string> last;
  std::string l;
  while (std::getline(in, l)) {
    last.push_back(l);
    if (static_cast<int>(last.size()) > lines) last.pop_front();
  }
  std::string out;
  for (const auto& x : last) out += "    " + x + "\n";
  return out;
}

}  // namespace safescad::launcher
