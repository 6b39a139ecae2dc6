// Requirement: configuration is fully validated at start-up; unknown keys, wrong types
// and out-of-range values are errors naming the file and key (conventions 7).
#include <gtest/gtest.h>

#include "safescad/config.hpp"
#include "safescad/result.hpp"

using namespace safescad;

namespace {
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const StartupError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, ReadsValuesAndKeepsDefaults) {
  auto r = ConfigReader::from_string("a = 3\nb = 2.5\n[s]\nname = \"x\"\nlist = [1.0, 2]\n", "t.toml");
  int a = 0, missing = 7;
  double b = 0;
  r.get("a", a);
  r.get("b", b);
  r.get("missing", missing);
  auto s = r.section("s");
  std::string name;
  std::vector<double> list;
  s.get("name", name);
  s.get("list", list);
  s.finish();
  r.finish();
  EXPECT_EQ(a, 3);
  EXPECT_DOUBLE_EQ(b, 2.5);
  EXPECT_EQ(missing, 7);
  EXPECT_EQ(name, "x");
  EXPECT_EQ(list, (std::vector<double>{1.0, 2.0}));
}

TEST(Config, ErrorsNameFileKeyAndValue) {
  auto e = error_of([] {
    auto r = ConfigReader::from_string("a = 3\ntypo = 1\n", "t.toml");
    int a;
    r.get("a", a);
    r.finish();
  });
  EXPECT_NE(e.find("t.toml"), std::string::npos);
  EXPECT_NE(e.find("'typo'"), std::string::npos);
  e = error_of([] {
    auto r = ConfigReader::from_string("a = 30\n", "t.toml");
    int a;
    r.get("a", a, 0, 10);
  });
  EXPECT_NE(e.find("30 is out of range"), std::string::npos);
  e = error_of([] {
    auto r = ConfigReader::from_string("a = \"x\"\n", "t.toml");
    double a;
    r.get("a", a);
  });
  EXPECT_NE(e.find("expected a number"), std::string::npos);
  e = error_of([] { ConfigReader::from_string("a = = 3\n", "broken.toml"); });
  EXPECT_NE(e.find("broken.toml:1"), std::string::npos);
  e = error_of([] { ConfigReader::from_file("/nonexistent/x.toml"); });
  EXPECT_NE(e.find("/nonexistent/x.toml"), std::string::npos);
  e = error_of([] {
    auto r = ConfigReader::from_string("[s]\nq = 1\n", "t.toml");
    auto s = r.section("s");
    s.finish();
  });
  EXPECT_NE(e.find("[s]"), std::string::npos);
  // An array or a table where a number belongs is shown as written (the message once went
  // through toml++'s formatter, whose width estimate is undefined for numbers below 1).
  e = error_of([] {
    auto r = ConfigReader::from_string("a = [0.03, 0.1, [-0.5]]\n", "t.toml");
    double a;
    r.get("a", a);
  });
  EXPECT_NE(e.find("expected a number, got [0.03, 0.1, [-0.5]]"), std::string::npos) << e;
  e = error_of([] {
    auto r = ConfigReader::from_string("a = { b = 0.2 }\n", "t.toml");
    double a;
    r.get("a", a);
  });
  EXPECT_NE(e.find("expected a number, got a table"), std::string::npos) << e;
}

TEST(Config, RefusesNonAsciiTextAndNonRegularFiles) {
  // Two bytes that drive Debian 12's toml++ 3.3 into an unreachable branch (fuzz finding).
  auto e = error_of([] { ConfigReader::from_string("a = 1\nb\xCC\xAA = 2\n", "u.toml"); });
  EXPECT_NE(e.find("u.toml: line 2, column 2: non-ASCII byte 0xCC"), std::string::npos) << e;
  // A UTF-8 byte-order mark (some editors write one) is accepted.
  auto r = ConfigReader::from_string(
      "\xEF\xBB\xBF"
      "a = 4\n",
      "bom.toml");
  int a = 0;
  r.get("a", a);
  EXPECT_EQ(a, 4);
  EXPECT_EQ(non_ascii_problem("x = \"plain\"\n# comment\n"), "");
  e = error_of([] { ConfigReader::from_file("/dev/zero"); });
  EXPECT_NE(e.find("/dev/zero: not a regular file"), std::string::npos) << e;
  e = error_of([] { ConfigReader::from_file("/tmp"); });
  EXPECT_NE(e.find("not a regular file"), std::string::npos) << e;
}
