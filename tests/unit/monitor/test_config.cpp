// Requirement (conventions 7): the monitor's configuration is fully validated (unknown keys,
// wrong sizes, bad values are start-up errors naming the key); the shipped
// deploy/config/monitor.toml loads and equals the built-in defaults; rates may depend on
// the speed level.
#include <gtest/gtest.h>

#include "safescad/monitor/config.hpp"

using namespace safescad;
using namespace safescad::monitor;

namespace {
MonitorConfig load(const std::string& text) {
  ConfigReader r = ConfigReader::from_string(text, "monitor.toml");
  return load_monitor_config(r);
}
std::string error_of(const std::string& text) {
  try {
    load(text);
  } catch (const StartupError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(MonitorConfig, EmptyIsTheDefaultInstance) {
  const MonitorConfig c = load("");
  const DriverRates d = DriverRates::defaults();
  for (uint32_t a = 0; a < 4; ++a)
    for (int v = 0; v < 2; ++v)
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) EXPECT_EQ(c.sim.rates.rate(a, v, i, j), d.rate(a, v, i, j));
  EXPECT_EQ(c.sim.rewards.nuisance, Rewards::defaults().nuisance);
  EXPECT_EQ(c.source, "sim");
  EXPECT_EQ(c.sim.rate_hz, 10.0);
}

TEST(MonitorConfig, ShippedFileLoadsAndMatchesDefaults) {
  ConfigReader r = ConfigReader::from_file(std::string(SAFESCAD_SOURCE_DIR) + "/deploy/config/monitor.toml");
  const MonitorConfig c = load_monitor_config(r);
  const MonitorConfig d = load("");
  EXPECT_EQ(describe(c), describe(d));
}

TEST(MonitorConfig, SpeedDependentRatesAndRewards) {
  const MonitorConfig c = load(R"(
[driver.rates]
"10" = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
"10/v1" = [1, 2, 3, 4, 5, 6]
[rewards.nuisance]
"00" = 0
"10" = 1.5
"01" = 2
"11" = 4
[rewards.risk]
S = [2.0, 0.5]
)");
  EXPECT_DOUBLE_EQ(c.sim.rates.rate(0b10, 0, 0, 1), 0.1);
  EXPECT_DOUBLE_EQ(c.sim.rates.rate(0b10, 1, 0, 1), 1.0);
  EXPECT_DOUBLE_EQ(c.sim.rates.rate(0b10, 1, 2, 1), 6.0);
  EXPECT_DOUBLE_EQ(c.sim.rates.rate(0b00, 1, 0, 1), 1 / 900.0);  // untouched rows keep the defaults
  EXPECT_DOUBLE_EQ(c.sim.rewards.nuisance[0b10], 1.5);
  EXPECT_DOUBLE_EQ(c.sim.rewards.risk[1][1], 0.5);
  EXPECT_DOUBLE_EQ(c.sim.rewards.risk[2][0], 8.0);
}

TEST(MonitorConfig, RejectsBadConfigurationNamingTheKey) {
  const std::pair<std::string, std::string> cases[] = {
      {"colour = 1", "unknown key(s) 'colour'"},
      {"rate_hz = 0", "rate_hz"},
      {"rate_hz = \"fast\"", "rate_hz"},
      {"[driver.rates]\n\"00\" = [1, 2]", "'00': 2 rates, expected 6"},
      {"[driver.rates]\n\"00\" = [0, 0, 1, 1, 1, 1]", "no exit"},
      {"[driver.rates]\n\"00\" = [-1, 0, 1, 1, 1, 1]", "must be finite and >= 0"},
      {"[driver.rates]\n\"02\" = [1, 1, 1, 1, 1, 1]", "unknown key(s) '02'"},
      {"[driver]\nrate = 1", "unknown key(s) 'rate'"},
      {"[rewards.risk]\nI = [1]", "'I': 1 values, expected one per speed level (2)"},
      {"[rewards.nuisance]\n\"11\" = -1", "'11'"},
      {"[dimensions]\nlevels = 4", "levels"},
      {"[dimensions]\nalerts = 3", "'000'"},
      {"driver_script = \"0:A,5:Q\"", "level 'Q'"},
      {"[vehicle]\ntime_constant_s = 0", "time_constant_s"},
      {"[signals]\neye_dropout = 1.5", "eye_dropout"},
  };
  for (const auto& [text, needle] : cases) {
    const std::string e = error_of(text);
    EXPECT_NE(e.find(needle), std::string::npos) << "config: " << text << "\nerror: " << e;
  }
}

TEST(MonitorConfig, CrossChecks) {
  MonitorConfig c = load("");
  c.source = "replay";
  EXPECT_THROW(validate_monitor_config(c), StartupError);  // no file
  c.replay_path = "x.csv";
  EXPECT_NO_THROW(validate_monitor_config(c));
  c.source = "sim";
  EXPECT_THROW(validate_monitor_config(c), StartupError);  // file given to the simulator
  c.replay_path.clear();
  c.source = "camera";
  EXPECT_THROW(validate_monitor_config(c), StartupError);
}
