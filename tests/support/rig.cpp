#include "rig.hpp"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "safescad/dds.hpp"

namespace safescad::deploytest {

int sh(const std::string& cmd, std::string* out) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::string s;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) s.append(buf, n);
  const int st = pclose(p);
  if (out) *out = s;
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

std::string netns_unavailable_reason() {
  if (geteuid() != 0) return "needs root (network namespaces and veth pairs)";
  std::string out;
  if (sh("ip netns list", &out) != 0) return "'ip netns' does not work here: " + out;
  const std::string probe = "ssmh-probe-" + std::to_string(getpid());
  if (sh("ip netns add " + probe, &out) != 0) return "cannot create a network namespace: " + out;
  const bool veth = sh("ip -n " + probe + " link add p0 type veth peer name p1", &out) == 0;
  sh("ip netns del " + probe);
  if (!veth) return "cannot create veth pairs: " + out;
  return "";
}

double wall_s() { return static_cast<double>(wall_now_ns()) * 1e-9; }

std::pair<double, double> plan_latency_ms(const std::vector<Seen>& plans) {
  std::vector<double> v;
  for (const auto& p : plans)
    if (p.plan.wake == safescad_msg_WAKE_LEVEL_CHANGE && p.plan.stamp.origin_wall_ns > 0)
      v.push_back((p.wall_s - static_cast<double>(p.plan.stamp.origin_wall_ns) * 1e-9) * 1e3);
  if (v.empty()) return {0, 0};
  std::sort(v.begin(), v.end());
  return {v[v.size() / 2], v.back()};
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  return nlohmann::json::parse(in);
}

namespace {
void must(const std::string& cmd) {
  std::string out;
  if (sh(cmd, &out) != 0) throw std::runtime_error("'" + cmd + "' failed: " + out);
}

// Namespaces left by test processes that died (e.g. killed on a CTest timeout).
void remove_stale_namespaces() {
  std::string out;
  if (sh("ip netns list", &out) != 0) return;
  std::istringstream in(out);
  std::string line;
  const std::regex re("^(ssmh([0-9]+)-[a-z]+)");
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, re)) {
      const pid_t pid = static_cast<pid_t>(std::stol(m[2]));
      if (kill(pid, 0) != 0 && errno == ESRCH) sh("ip netns del " + m[1].str());
    }
  }
}
}  // namespace

NetnsLab::NetnsLab(const std::vector<std::string>& hosts) : prefix_("ssmh" + std::to_string(getpid())), hosts_(hosts) {
  remove_stale_namespaces();
  try {
    const std::string br = prefix_ + "-br";
    must("ip netns add " + br);
    must("ip -n " + br + " link add br0 type bridge forward_delay 0 stp_state 0");
    must("ip -n " + br + " link set br0 up");
    for (const auto& h : hosts_) {
      must("ip netns add " + ns(h));
      // Created straight into the two namespaces: nothing appears in the caller's namespace.
      must("ip link add eth0 netns " + ns(h) + " type veth peer name v-" + h + " netns " + br);
      must("ip -n " + br + " link set v-" + h + " master br0 up");
      must("ip -n " + ns(h) + " addr add " + address(h) + "/24 dev eth0");
      must("ip -n " + ns(h) + " link set eth0 up");
      must("ip -n " + ns(h) + " link set lo up");
    }
  } catch (...) {
    this->~NetnsLab();
    throw;
  }
}

NetnsLab::~NetnsLab() {
  for (const auto& h : hosts_) sh("ip netns del " + ns(h));
  sh("ip netns del " + prefix_ + "-br");
}

std::string NetnsLab::address(const std::string& host) const {
  for (size_t i = 0; i < hosts_.size(); ++i)
    if (hosts_[i] == host) return "10.77.0." + std::to_string(i + 1);
  throw std::runtime_error("no host " + host);
}

void NetnsLab::link_down(const std::string& host) { must("ip -n " + prefix_ + "-br link set v-" + host + " down"); }
void NetnsLab::link_up(const std::string& host) { must("ip -n " + prefix_ + "-br link set v-" + host + " up"); }

void NetnsLab::enter(const std::string& host) const {
  const std::string path = "/var/run/netns/" + ns(host);
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error("cannot open " + path);
  const int rc = setns(fd, CLONE_NEWNET);
  close(fd);
  if (rc != 0) throw std::runtime_error("setns " + path + " failed");
}

Rig::Rig(const std::string& tag, uint32_t domain, double time_scale, double startup_s)
    : domain_(domain), epoch_(wall_now_ns() + seconds_to_ns(startup_s)), clock_(epoch_, time_scale) {
  dir_ = std::filesystem::temp_directory_path().string() + "/safescad-" + tag + "-" + std::to_string(getpid());
  std::filesystem::remove_all(dir_);
  launcher::LoopOptions o;
  o.bin_dir = SAFESCAD_BIN_DIR;
  o.dir = dir_;
  o.domain = domain_;
  o.time_scale = time_scale;
  o.epoch_ns = epoch_;
  loop_ = std::make_unique<launcher::LoopLauncher>(o);
}

Rig::~Rig() {
  stop_ = true;
  if (observer_.joinable()) observer_.join();
  loop_->stop_all(3000);
}

std::string Rig::bin(const std::string& exe) const { return std::string(SAFESCAD_BIN_DIR) + "/" + exe; }

void Rig::start(const std::string& stage, const std::vector<std::string>& extra, const std::vector<std::string>& env,
                const std::string& netns) {
  std::vector<std::string> prefix;
  if (!netns.empty()) prefix = {"/usr/sbin/ip", "netns", "exec", netns};  // ip execs the stage: same pid
  loop_->start(stage, extra, env, prefix);
}

void Rig::stop_all() { loop_->stop_all(5000); }

void Rig::observe(const std::string& uri, const NetnsLab* lab, const std::string& host) {
  setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  observer_ = std::thread([this, lab, host] {
    try {
      if (lab) lab->enter(host);
      dds::Participant pp(domain_);
      dds::Topic<msg::Plan> t_plan(pp);
      dds::Topic<msg::ActuatorCommand> t_cmd(pp);
      const dds::Qos rel(dds::QosProfile::Reliable, event_qos_settings());
      dds::Reader<msg::Plan> r_plan(pp, t_plan, rel);
      dds::Reader<msg::ActuatorCommand> r_cmd(pp, t_cmd, rel);
      dds::WaitSet ws(pp);
      ws.attach(r_plan, 1);
      ws.attach(r_cmd, 2);
      ready_ = true;
      int alive = 0;
      while (!stop_) {
        ws.wait(20'000'000);
        const double w = wall_s(), t = clock_.now_s();
        std::lock_guard<std::mutex> lk(mu_);
        (void)r_plan.take_each([&](const msg::Plan& p, const dds_sample_info_t&) { plans_.push_back({w, t, p, {}}); });
        (void)r_cmd.take_each([&](const msg::ActuatorCommand& c, const dds_sample_info_t&) {
          cmds_.push_back({w, t, {}, c});
        });
        const auto ev = r_plan.take_events();
        if (ev.writers_alive != alive) {
          alive = ev.writers_alive;
          live_.push_back({w, alive});
        }
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lk(mu_);
      observer_error_ = e.what();
      ready_ = true;
    }
  });
  while (!ready_) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::lock_guard<std::mutex> lk(mu_);
  if (!observer_error_.empty()) throw std::runtime_error("observer: " + observer_error_);
}

std::vector<Seen> Rig::plans() {
  std::lock_guard<std::mutex> lk(mu_);
  return plans_;
}
std::vector<Seen> Rig::commands() {
  std::lock_guard<std::mutex> lk(mu_);
  return cmds_;
}
std::vector<LivelinessChange> Rig::plan_liveliness() {
  std::lock_guard<std::mutex> lk(mu_);
  return live_;
}

void Rig::wait_until_journey(double t_s) const {
  const int64_t d = clock_.to_real_ns(seconds_to_ns(t_s) - clock_.now_ns());
  if (d > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(d));
}

}  // namespace safescad::deploytest
