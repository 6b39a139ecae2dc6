// A deliberately small interpreter for exactly the PRISM subset synth's exporter writes
// (export_test.cpp, mrm_test.cpp): constants, one module of guarded commands with an
// optional action label, and reward structures with state items and [label] transition
// items. Guards are evaluated on named integer variables (l, r, k, c, j, z as the model has
// them); a guard on a variable the caller did not give throws, so a model that refers to
// one it should not have fails the test. Any other line is a test failure.
#pragma once
#include <gtest/gtest.h>

#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

struct PrismInterpreter {
  struct Command {
    std::string label;
    std::vector<std::string> guard;
    std::string rate;
    std::vector<std::pair<std::string, std::string>> updates;
  };
  struct Reward {
    std::string label;  ///< empty: a state reward; otherwise the action of a transition reward
    std::vector<std::string> guard;
    std::string value;
  };
  std::map<std::string, double> consts;
  std::vector<Command> commands;
  std::map<std::string, std::vector<Reward>> rewards;
  int modules = 0, endmodules = 0;

  static std::vector<std::string> split_and(const std::string& s) {
    std::vector<std::string> out;
    size_t p = 0;
    for (;;) {
      const size_t q = s.find(" & ", p);
      out.push_back(s.substr(p, q == std::string::npos ? std::string::npos : q - p));
      if (q == std::string::npos) return out;
      p = q + 3;
    }
  }

  double value(const std::string& e) const {
    if (auto it = consts.find(e); it != consts.end()) return it->second;
    // A difference (the jump share of a step model): "1 - sf_nominal".
    if (const auto minus = e.find(" - "); minus != std::string::npos)
      return value(e.substr(0, minus)) - value(e.substr(minus + 3));
    // Products of factors, a factor optionally in parentheses: "(1/900)*p_nominal_S_S",
    // "kappa_nominal_S*p_nominal_S_A".
    if (const auto star = e.find(")*"); star != std::string::npos && e.front() == '(')
      return value(e.substr(1, star - 1)) * value(e.substr(star + 2));
    if (const auto star = e.find('*'); star != std::string::npos)
      return value(e.substr(0, star)) * value(e.substr(star + 1));
    if (const auto sl = e.find(" / "); sl != std::string::npos) return value(e.substr(0, sl)) / value(e.substr(sl + 3));
    if (const auto sl = e.find('/'); sl != std::string::npos)
      return std::stod(e.substr(0, sl)) / std::stod(e.substr(sl + 1));
    return std::stod(e);
  }

  void parse(const std::string& text) {
    std::istringstream in(text);
    std::string line, reward;
    const std::regex konst(R"(const (int|double) (\w+)( = ([^;]+))?;.*)");
    const std::regex cmd(R"(\s*\[(\w*)\] (.+) -> (\S+) : (.+);)");
    const std::regex rew(R"(\s*(\[(\w+)\] )?(.+) : (\S+);)");
    std::smatch m;
    while (std::getline(in, line)) {
      if (line.empty() || line.find_first_not_of(" ") == line.find("//")) continue;
      if (std::regex_match(line, m, konst)) {
        consts[m[2]] = m[3].matched ? value(m[4]) : -1;  // -1: undefined (left for -const)
      } else if (line.rfind("module ", 0) == 0) {
        ++modules;
      } else if (line == "endmodule") {
        ++endmodules;
      } else if (line.rfind("rewards \"", 0) == 0) {
        reward = line.substr(9, line.size() - 10);
        rewards[reward];
      } else if (line == "endrewards") {
        reward.clear();
      } else if (!reward.empty() && std::regex_match(line, m, rew)) {
        rewards[reward].push_back({m[2], split_and(m[3]), m[4]});
      } else if (std::regex_match(line, m, cmd)) {
        Command c{m[1], split_and(m[2]), m[3], {}};
        for (const auto& u : split_and(m[4])) {
          const auto eq = u.find("'=");
          ASSERT_EQ(u.front(), '(') << u;
          c.updates.push_back({u.substr(1, eq - 1), u.substr(eq + 2, u.size() - eq - 3)});
        }
        commands.push_back(c);
      } else if (line != "ctmc" && line.find(" : [0..") == std::string::npos &&
                 line.find(" : bool") == std::string::npos) {
        ADD_FAILURE() << "unexpected line: " << line;
      }
    }
  }

  /// The guard on variables `v` (booleans as 0 / 1).
  bool holds(const std::vector<std::string>& guard, const std::map<std::string, int>& v) const {
    for (const auto& g : guard) {
      if (g == "true") continue;
      if (g == "c" || g == "z") {
        if (!v.at(g)) return false;
        continue;
      }
      if (g == "!c" || g == "!z") {
        if (v.at(g.substr(1))) return false;
        continue;
      }
      const std::string var(1, g[0]);
      const char op = g[1];
      const std::string rhs = g.substr(2);
      const int x = rhs == "K-1" ? static_cast<int>(consts.at("K")) - 1 : std::stoi(rhs);
      if (op == '=' && v.at(var) != x) return false;
      if (op == '>' && !(v.at(var) > x)) return false;
      if (op == '<' && !(v.at(var) < x)) return false;
    }
    return true;
  }
  /// The design space without MRM: l, k, c, and r when r >= 0 (a perception model).
  bool holds(const std::vector<std::string>& guard, int l, int k, bool c, int r = -1) const {
    std::map<std::string, int> v{{"l", l}, {"k", k}, {"c", c}};
    if (r >= 0) v["r"] = r;
    return holds(guard, v);
  }
};
