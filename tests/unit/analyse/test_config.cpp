// Configuration: the shipped file loads, unknown keys and bad values are errors naming
// the key, --analyser overrides, unknown analysers list the known ones.
#include <gtest/gtest.h>

#include "safescad/analyse/pipeline.hpp"
#include "safescad/analyse/rules.hpp"
#include "safescad/result.hpp"

using namespace safescad;
using namespace safescad::analyse;

namespace {
LoadedConfig load(const std::string& text, const std::string& override_name = "") {
  ConfigReader c = ConfigReader::from_string(text, "test.toml");
  return load_config(c, builtin_registry(), override_name);
}
std::string error_of(const std::string& text, const std::string& override_name = "") {
  try {
    (void)load(text, override_name);
  } catch (const StartupError& e) {
    return e.what();
  }
  return "";
}
bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
}  // namespace

TEST(AnalyseConfig, DefaultsWithoutAFile) {
  const LoadedConfig c = load("");
  EXPECT_EQ(c.stage.analyser, "dnn");
  EXPECT_DOUBLE_EQ(c.stage.window.length_s, 3.0);
  EXPECT_EQ(c.analysers.size(), 3u);
}

TEST(AnalyseConfig, ShippedFileLoadsAndMatchesTheBuiltInDefaults) {
  ConfigReader c = ConfigReader::from_file(SAFESCAD_ANALYSE_TOML);
  const LoadedConfig l = load_config(c, builtin_registry());
  EXPECT_EQ(l.stage.analyser, "dnn");
  EXPECT_DOUBLE_EQ(l.stage.window.length_s, StageSettings{}.window.length_s);
  EXPECT_DOUBLE_EQ(l.stage.staleness_s, StageSettings{}.staleness_s);
  EXPECT_EQ(l.analysers.at("rules").description, describe(RulesSettings{}));
}

TEST(AnalyseConfig, ReadsValues) {
  const LoadedConfig c = load(R"(
analyser = "rules"
staleness_s = 0.4
[window]
length_s = 2.0
[rules]
debounce = 7
[rules.features.gaze_sd_deg]
anchors = [3.0, 8.0, 14.0]
weight = 2.0
[rules.features.hrv_rmssd_ms]
anchors = [40.0, 35.0, 30.0]
weight = 0.5
min_support = 3
)");
  EXPECT_EQ(c.stage.analyser, "rules");
  EXPECT_DOUBLE_EQ(c.stage.staleness_s, 0.4);
  EXPECT_DOUBLE_EQ(c.stage.window.length_s, 2.0);
  auto a = c.analysers.at("rules").make();
  EXPECT_EQ(a->model_version(), "rules-v1-fs1-k7-0.5s");
  EXPECT_TRUE(contains(c.analysers.at("rules").description, "gaze_sd_deg[3/8/14 w2"));
  EXPECT_TRUE(contains(c.analysers.at("rules").description, "hrv_rmssd_ms[40/35/30 w0.5 n>=3]"));
}

TEST(AnalyseConfig, UnknownKeysAreErrors) {
  EXPECT_TRUE(contains(error_of("windw_s = 3.0"), "unknown key(s) 'windw_s'"));
  EXPECT_TRUE(contains(error_of("[window]\nlenght_s = 3.0"), "'lenght_s'"));
  EXPECT_TRUE(contains(error_of("[rules]\ndebounse = 3"), "'debounse'"));
  EXPECT_TRUE(contains(error_of("[rules.features.no_such_feature]\nweight = 1.0"), "'no_such_feature'"));
  EXPECT_TRUE(contains(error_of("[rules.features.perclos]\nwieght = 1.0"), "'wieght'"));
  // A typo in the section of an analyser that is not selected is still caught.
  EXPECT_TRUE(contains(error_of("analyser = \"oracle\"\n[rules]\nhysteresys = 0.1"), "'hysteresys'"));
  EXPECT_TRUE(contains(error_of("[oracle]\nanything = 1"), "'anything'"));
}

TEST(AnalyseConfig, BadValuesNameTheKey) {
  EXPECT_TRUE(contains(error_of("staleness_s = -1.0"), "staleness_s"));
  EXPECT_TRUE(contains(error_of("staleness_s = 2.0"), "staleness_s"));  // beyond the stream deadline
  EXPECT_TRUE(contains(error_of("unknown_period_s = 0.0"), "unknown_period_s"));
  EXPECT_TRUE(contains(error_of("[window]\nlength_s = 0.0"), "length_s"));
  EXPECT_TRUE(contains(error_of("[window]\nlength_s = \"3\""), "expected a number"));
  EXPECT_TRUE(contains(error_of("sensor_queue_depth = 0"), "sensor_queue_depth"));
  EXPECT_TRUE(contains(error_of("[rules]\ndebounce = 0"), "debounce"));
  EXPECT_TRUE(contains(error_of("[rules]\nhysteresis = 0.6"), "hysteresis"));
  EXPECT_TRUE(contains(error_of("[rules]\nsemi_above = 2.0"), "semi_above"));
  EXPECT_TRUE(contains(error_of("[rules.features.perclos]\nanchors = [0.1, 0.05, 0.3]"), "strictly"));
  EXPECT_TRUE(contains(error_of("[rules.features.perclos]\nanchors = [0.1, 0.2]"), "expected 3 numbers"));
  EXPECT_TRUE(contains(error_of("[rules.features.perclos]\nweight = -1.0"), "weight"));
  EXPECT_TRUE(contains(error_of("rules = 3"), "expected a table"));
}

TEST(AnalyseConfig, UnknownAnalyserListsTheKnownOnes) {
  const std::string e = error_of("analyser = \"neural\"");
  EXPECT_TRUE(contains(e, "test.toml")) << e;
  EXPECT_TRUE(contains(e, "unknown analyser 'neural' (known: dnn, oracle, rules)")) << e;
  const std::string o = error_of("", "cnn");
  EXPECT_TRUE(contains(o, "--analyser: unknown analyser 'cnn' (known: dnn, oracle, rules)")) << o;
}

TEST(AnalyseConfig, CommandLineOverridesTheFile) {
  EXPECT_EQ(load("analyser = \"oracle\"", "rules").stage.analyser, "rules");
  // An unknown name in the file does not matter when --analyser chooses a known one.
  EXPECT_EQ(load("analyser = \"neural\"", "rules").stage.analyser, "rules");
}
