// The Debian packages as a vehicle integrator gets them (issue 6): cpack builds them from
// this build tree; the test checks each package's metadata (name, dependencies), its
// maintainer scripts and conffiles, its files, verifies the systemd units with
// systemd-analyze, and then starts the four services and the optional safescad-adapt
// exactly as their units would (the ExecStartPre check, then ExecStart with the unit's
// Environment= and EnvironmentFile=) from the extracted packages, as one loop on loopback
// and a private domain, and stops them as systemd does (SIGTERM). safescad-adapt is
// installed but not enabled (its maintainer scripts must not enable or start it). Paths under /usr, /etc/safescad and
// /var/lib/safescad are mapped into the extraction directory; nothing is installed on the machine.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <regex>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "loop_harness.hpp"
#include "safescad/launcher/process.hpp"

namespace fs = std::filesystem;

namespace {
const char* const kStages[] = {"monitor", "analyse", "plan", "execute"};
// Every packaged unit: the four stages and the optional adaptation process.
const char* const kUnits[] = {"monitor", "analyse", "plan", "execute", "adapt"};

struct Out {
  int code;
  std::string text;
};
Out run(const std::string& cmd) {
  std::array<char, 4096> buf{};
  std::string text;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {-1, "popen failed"};
  while (size_t n = fread(buf.data(), 1, buf.size(), p)) text.append(buf.data(), n);
  const int st = pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : 128, text};
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The test's directory; the packages are built once for all tests of the run.
const std::string& work() {
  static const std::string d = [] {
    const std::string p = ::testing::TempDir() + "safescad-packaging-" + std::to_string(getpid());
    fs::remove_all(p);
    fs::create_directories(p + "/debs");
    fs::create_directories(p + "/root");
    fs::create_directories(p + "/var");
    return p;
  }();
  return d;
}
const std::string root() { return work() + "/root"; }

// Builds the packages (once) and returns package name -> .deb path.
const std::map<std::string, std::string>& packages() {
  static const std::map<std::string, std::string> debs = [] {
    std::map<std::string, std::string> m;
    const Out c = run("cd '" SAFESCAD_BUILD_DIR "' && cpack -G DEB -B '" + work() + "/debs'");
    if (c.code != 0) {
      ADD_FAILURE() << "cpack failed:\n" << c.text;
      return m;
    }
    for (const auto& e : fs::directory_iterator(work() + "/debs"))
      if (e.path().extension() == ".deb") {
        const Out name = run("dpkg-deb -f '" + e.path().string() + "' Package");
        m[name.text.substr(0, name.text.find('\n'))] = e.path().string();
        EXPECT_EQ(run("dpkg-deb -x '" + e.path().string() + "' '" + root() + "'").code, 0);
      }
    return m;
  }();
  return debs;
}

// "KEY=VAL KEY2=VAL2" of an Environment= line (no quoting in our units).
void add_assignments(const std::string& line, std::map<std::string, std::string>& env) {
  std::istringstream in(line);
  std::string kv;
  while (in >> kv)
    if (const auto eq = kv.find('='); eq != std::string::npos) env[kv.substr(0, eq)] = kv.substr(eq + 1);
}

std::string mapped(std::string s) {
  s = std::regex_replace(s, std::regex("/var/lib/safescad"), work() + "/var");
  s = std::regex_replace(s, std::regex("(^|[ =:,/\"'])/(usr|etc/safescad)/"), "$1" + root() + "/$2/");
  return s;
}

struct Unit {
  std::map<std::string, std::string> env;
  std::string exec_start_pre, exec_start;
};
Unit read_unit(const std::string& stage) {
  Unit u;
  std::ifstream in(root() + "/lib/systemd/system/safescad-" + stage + ".service");
  std::string line;
  std::vector<std::string> env_files;
  while (std::getline(in, line)) {
    if (line.rfind("Environment=", 0) == 0) add_assignments(line.substr(12), u.env);
    if (line.rfind("EnvironmentFile=", 0) == 0) env_files.push_back(line.substr(16));
    if (line.rfind("ExecStartPre=", 0) == 0) u.exec_start_pre = mapped(line.substr(13));
    if (line.rfind("ExecStart=", 0) == 0) u.exec_start = mapped(line.substr(10));
  }
  for (std::string f : env_files) {
    if (!f.empty() && f[0] == '-') f = f.substr(1);  // optional file
    std::ifstream ef(mapped(f));
    while (std::getline(ef, line))
      if (!line.empty() && line[0] != '#') add_assignments(line, u.env);
  }
  for (auto& [k, v] : u.env) v = mapped(v);
  return u;
}
}  // namespace

// The packages and their extraction are large: removed after a run without failures.
class Cleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    if (!::testing::UnitTest::GetInstance()->Failed()) fs::remove_all(work());
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new Cleanup);

TEST(Packaging, PackagesCarryTheirFilesDependenciesAndMaintainerScripts) {
  const auto& debs = packages();
  for (const char* p : {"safescad-common", "safescad-monitor", "safescad-analyse", "safescad-plan", "safescad-execute",
                        "safescad-synth", "safescad-adapt"})
    ASSERT_TRUE(debs.count(p)) << p << " was not built";
  for (const char* stage : kStages) {
    const std::string deb = debs.at(std::string("safescad-") + stage);
    const std::string depends = run("dpkg-deb -f '" + deb + "' Depends").text;
    EXPECT_NE(depends.find("safescad-common"), std::string::npos) << stage << ": " << depends;
    EXPECT_NE(depends.find("libddsc0debian"), std::string::npos)
        << stage << " does not depend on Cyclone DDS: " << depends;
    const std::string ctl = work() + "/control-" + stage;
    ASSERT_EQ(run("dpkg-deb -e '" + deb + "' '" + ctl + "'").code, 0);
    const std::string service = "safescad-" + std::string(stage) + ".service";
    const std::pair<const char*, std::vector<std::string>> scripts[] = {
        {"postinst", {"systemctl enable " + service, "systemctl restart " + service}},
        {"prerm", {"systemctl stop " + service, "systemctl disable " + service}},
        {"postrm", {"systemctl daemon-reload"}}};
    for (const auto& [script, must] : scripts) {
      ASSERT_TRUE(fs::exists(ctl + "/" + script)) << stage << " has no " << script;
      EXPECT_EQ(run("sh -n '" + ctl + "/" + script + "'").code, 0) << stage << " " << script << " is not valid sh";
      const std::string text = slurp(ctl + "/" + script);
      for (const auto& m : must)
        EXPECT_NE(text.find(m), std::string::npos) << stage << " " << script << " lacks '" << m << "'";
    }
    EXPECT_NE(slurp(ctl + "/conffiles").find("/etc/safescad/" + std::string(stage) + ".toml"), std::string::npos);
    for (const std::string& f :
         {"/usr/bin/safescad-" + std::string(stage), "/etc/safescad/" + std::string(stage) + ".toml",
          "/lib/systemd/system/safescad-" + std::string(stage) + ".service"})
      EXPECT_TRUE(fs::exists(root() + f)) << f << " not in safescad-" << stage;
  }
  for (const char* f :
       {"/usr/bin/safescad-up", "/usr/bin/safescad-table", "/usr/bin/safescad-sign", "/usr/bin/safescad-dds-config",
        "/etc/safescad/safescad.env", "/etc/safescad/cyclonedds/loopback.xml", "/etc/safescad/cyclonedds/multihost.xml",
        "/usr/share/safescad/controllers/default.json", "/usr/share/safescad/controllers/front-low-nuisance.json",
        "/usr/share/safescad/controllers/front-low-risk.json", "/usr/share/safescad/models/takeover-v3.model.json",
        "/usr/share/safescad/models/takeover-v3.regions.json", "/usr/share/safescad/models/takeover-v2.model.json",
        "/usr/share/safescad/models/takeover-v2.regions.json", "/usr/share/safescad/models/takeover-v2-ibp.model.json",
        "/usr/bin/safescad-synth", "/usr/share/safescad/spec/default-instance.toml"})
    EXPECT_TRUE(fs::exists(root() + f)) << f << " is in no package";
  // safescad-adapt: depends on common and Cyclone DDS; ships binary, conffile and unit; its
  // postinst reloads systemd but neither enables nor starts the service (the operator does,
  // once the table signing key is in place); prerm stops and disables it on removal.
  {
    const std::string deb = debs.at("safescad-adapt");
    const std::string depends = run("dpkg-deb -f '" + deb + "' Depends").text;
    EXPECT_NE(depends.find("safescad-common"), std::string::npos) << "adapt: " << depends;
    EXPECT_NE(depends.find("libddsc0debian"), std::string::npos) << "adapt does not depend on Cyclone DDS: " << depends;
    const std::string ctl = work() + "/control-adapt";
    ASSERT_EQ(run("dpkg-deb -e '" + deb + "' '" + ctl + "'").code, 0);
    for (const char* script : {"postinst", "prerm", "postrm"}) {
      ASSERT_TRUE(fs::exists(ctl + "/" + script)) << "adapt has no " << script;
      EXPECT_EQ(run("sh -n '" + ctl + "/" + script + "'").code, 0) << "adapt " << script << " is not valid sh";
      // No command (echoed advice aside) that enables or starts the service.
      std::istringstream lines(slurp(ctl + "/" + script));
      for (std::string l; std::getline(lines, l);)
        if (l.find("echo") == std::string::npos) {
          EXPECT_FALSE(
              std::regex_search(l, std::regex("systemctl\\s+(enable|start|restart|reenable|reload-or-restart)\\b")))
              << "adapt " << script << " enables or starts the service: " << l;
        }
    }
    EXPECT_NE(slurp(ctl + "/postinst").find("systemctl daemon-reload"), std::string::npos);
    EXPECT_NE(slurp(ctl + "/postinst").find("systemctl enable --now safescad-adapt.service"), std::string::npos)
        << "the postinst does not tell the operator how to enable the service";
    EXPECT_NE(slurp(ctl + "/prerm").find("systemctl stop safescad-adapt.service"), std::string::npos);
    EXPECT_NE(slurp(ctl + "/prerm").find("systemctl disable safescad-adapt.service"), std::string::npos);
    EXPECT_EQ(slurp(ctl + "/conffiles"), "/etc/safescad/adapt.toml\n");
    const Out files = run("dpkg-deb -c '" + deb + "'");
    for (const char* f :
         {"./usr/bin/safescad-adapt", "./etc/safescad/adapt.toml", "./lib/systemd/system/safescad-adapt.service"})
      EXPECT_NE(files.text.find(std::string(f) + "\n"), std::string::npos) << f << " not in safescad-adapt:\n"
                                                                           << files.text;
    // The installed adapt.toml names the installed spec and table and a state file in the
    // unit's StateDirectory; the signing key is the operator's.
    const std::string adapt_toml = slurp(root() + "/etc/safescad/adapt.toml");
    for (const char* line : {"\nspec_file = \"/usr/share/safescad/spec/default-instance.toml\"\n",
                             "\ntable_file = \"/usr/share/safescad/controllers/default.json\"\n",
                             "\nstate_file = \"/var/lib/safescad/adapt.state.json\"\n", "\ntable_private_key = \"\"\n"})
      EXPECT_NE(adapt_toml.find(line), std::string::npos) << "installed adapt.toml lacks" << line << adapt_toml;
  }
  // No path is shipped by two packages (dpkg would refuse to install the second).
  {
    std::map<std::string, std::string> owner;
    for (const auto& [name, deb] : debs) {
      std::istringstream lines(run("dpkg-deb -c '" + deb + "'").text);
      for (std::string l; std::getline(lines, l);) {
        if (l.empty() || l[0] == 'd') continue;                                             // directories may be shared
        if (const auto arrow = l.find(" -> "); arrow != std::string::npos) l.erase(arrow);  // a symlink's target
        const std::string path = l.substr(l.rfind(' ') + 1);
        const auto [it, fresh] = owner.emplace(path, name);
        EXPECT_TRUE(fresh) << path << " is in both " << it->second << " and " << name;
      }
    }
  }
  // The installed analyse.toml names the model by its installed path.
  const std::string analyse_toml = slurp(root() + "/etc/safescad/analyse.toml");
  EXPECT_NE(analyse_toml.find("model = \"/usr/share/safescad/models/takeover-v3.model.json\""), std::string::npos)
      << analyse_toml;
  // ... the installed configuration chooses the dnn (the shipped default analyser), and the
  // packaged analyser loads it with that configuration (the paths mapped into the extraction).
  EXPECT_NE(analyse_toml.find("\nanalyser = \"dnn\""), std::string::npos) << analyse_toml;
  std::string dnn_toml = mapped(analyse_toml);
  ASSERT_NE(dnn_toml.find("analyser = \"dnn\""), std::string::npos);
  std::ofstream(work() + "/analyse-dnn.toml") << dnn_toml;
  // On the packaged loopback profile and this run's own domain (before, Cyclone's defaults on
  // domain 7: multicast on the default interface, which SAFESCAD_REQUIRE_DDS_CONFIG now refuses).
  const Out dnn =
      run("CYCLONEDDS_URI='file://" + root() + "/etc/safescad/cyclonedds/loopback.xml' timeout --preserve-status -s " +
          "TERM 3 '" + root() + "/usr/bin/safescad-analyse' --config '" + work() + "/analyse-dnn.toml' --domain " +
          std::to_string(safescad::testing::private_domain(43)) + " --stats '" + work() + "/dnn.stats.json'");
  EXPECT_EQ(dnn.code, 0) << dnn.text;
  EXPECT_NE(dnn.text.find("model takeover-v3"), std::string::npos) << dnn.text;
}

TEST(Packaging, SystemdUnitsVerify) {
  ASSERT_FALSE(packages().empty());
  if (run("command -v systemd-analyze").code != 0) GTEST_SKIP() << "systemd-analyze not installed";
  for (const char* stage : kUnits) {
    const Out v = run("systemd-analyze verify --root='" + root() + "' '" + root() + "/lib/systemd/system/safescad-" +
                      stage + ".service'");
    // Without a systemd installation inside the extraction root the targets the units are
    // ordered after are unknown; anything else (syntax, a bad key, a missing executable) fails.
    std::string problems;
    std::istringstream lines(v.text);
    for (std::string l; std::getline(lines, l);)
      if (!l.empty() && l.find("network-online.target") == std::string::npos &&
          l.find("multi-user.target") == std::string::npos && l.find("Failed to ") == std::string::npos)
        problems += l + "\n";
    EXPECT_EQ(problems, "") << stage << ":\n" << v.text;
  }
}

TEST(Packaging, TheFourServicesStartAsTheirUnitsSayAndFormTheLoop) {
  ASSERT_FALSE(packages().empty());
  const uint32_t domain = safescad::testing::private_domain(41);
  std::vector<std::unique_ptr<safescad::launcher::ChildProcess>> services;
  // safescad-adapt runs beside them as an operator would enable it. Its installed config, and
  // analyse's (the dnn's model files), name /usr and /var/lib paths, so those two run with a
  // copy mapped into the extraction.
  for (const char* stage : kUnits) {
    Unit u = read_unit(stage);
    ASSERT_FALSE(u.exec_start.empty()) << stage;
    if (std::string(stage) == "adapt" || std::string(stage) == "analyse") {
      const std::string conf = root() + "/etc/safescad/" + stage + ".toml";
      const std::string copy = work() + "/" + stage + "-mapped.toml";
      std::ofstream(copy) << mapped(slurp(conf));
      const auto at = u.exec_start.find("--config " + conf);
      ASSERT_NE(at, std::string::npos) << "the " << stage << " unit does not run the installed " << stage
                                       << ".toml: " << u.exec_start;
      u.exec_start.replace(at + 9, conf.size(), copy);
    }
    u.env["SAFESCAD_DOMAIN"] = std::to_string(domain);
    EXPECT_NE(u.env["CYCLONEDDS_URI"].find(root() + "/etc/safescad/cyclonedds/loopback.xml"), std::string::npos)
        << "the shipped safescad.env does not select the loopback profile: " << u.env["CYCLONEDDS_URI"];
    for (const auto& [k, v] : u.env) setenv(k.c_str(), v.c_str(), 1);
    // ${VAR} in the unit's command lines is systemd's (and the shell's) expansion.
    const Out pre = run("bash -c 'exec " + u.exec_start_pre + "'");
    ASSERT_EQ(pre.code, 0) << stage << " ExecStartPre failed:\n" << u.exec_start_pre << "\n" << pre.text;
    services.push_back(std::make_unique<safescad::launcher::ChildProcess>(
        stage, std::vector<std::string>{"/bin/bash", "-c", "exec " + u.exec_start}, work() + "/" + stage + ".log"));
  }
  std::this_thread::sleep_for(std::chrono::seconds(8));
  for (auto& s : services) ASSERT_FALSE(s->poll().has_value()) << s->name() << " exited:\n" << s->log_tail(20);
  for (auto it = services.rbegin(); it != services.rend(); ++it)  // downstream first, as a shutdown would
    EXPECT_EQ((*it)->stop(5000), 0) << (*it)->name() << ":\n" << (*it)->log_tail(20);

  auto stats = [&](const std::string& stage) {
    std::ifstream in(work() + "/var/" + stage + ".stats.json");
    EXPECT_TRUE(in.good()) << stage << " wrote no stats to its StateDirectory";
    return in ? nlohmann::json::parse(in) : nlohmann::json::object();
  };
  const auto mon = stats("monitor"), an = stats("analyse"), pl = stats("plan"), ex = stats("execute"),
             ad = stats("adapt");
  // 8 s at the default 10 Hz, real time: the samples flowed through every hop.
  const auto n = [](const nlohmann::json& j, const char* topic, const char* what) {
    return j.contains("topics") && j["topics"].contains(topic) ? j["topics"][topic].value(what, 0) : 0;
  };
  EXPECT_GE(n(mon, "safescad_SensorSample", "sent"), 40) << mon.dump();
  EXPECT_GE(n(an, "safescad_SensorSample", "received"), 30) << an.dump();
  EXPECT_GE(n(an, "safescad_Attentiveness", "sent"), 30) << an.dump();
  EXPECT_GE(n(pl, "safescad_Attentiveness", "received"), 30) << pl.dump();
  EXPECT_GE(n(ex, "safescad_Attentiveness", "received"), 30) << ex.dump();
  EXPECT_GE(n(mon, "safescad_ActuatorCommand", "received"), 1) << mon.dump();
  EXPECT_EQ(pl["active_table"].value("id", ""), "default-instance-default") << pl.dump();
  // safescad-adapt observed the loop from the installed spec and table and saved its state.
  EXPECT_GE(n(ad, "safescad_Attentiveness", "received"), 30) << ad.dump();
  EXPECT_GT(ad.value("observed_seconds", 0.0), 0.0) << ad.dump();
  EXPECT_EQ(ad["running_table"].value("id", ""), "default-instance-default") << ad.dump();
  EXPECT_TRUE(fs::exists(work() + "/var/adapt.state.json")) << "adapt saved no state to its StateDirectory";
  std::printf("packaged services: monitor sent %d samples, analyse %d classifications, execute received %d\n",
              n(mon, "safescad_SensorSample", "sent"), n(an, "safescad_Attentiveness", "sent"),
              n(ex, "safescad_Attentiveness", "received"));
}
