// The front explorer's loader on a search output directory written like safescad-synth's.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "safescad/controller_table.hpp"
#include "safescad/dashboard/front.hpp"

using namespace safescad;
using namespace safescad::dashboard;
namespace fs = std::filesystem;

namespace {
struct FrontDir {
  fs::path dir;
  nlohmann::json front;
  FrontDir() {
    dir = fs::temp_directory_path() / ("dash-front-" + std::to_string(::getpid()) + "-" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir / "tables");
    front = {{"format", "safescad-synth-front"}, {"format_version", 1}, {"spec_id", "default-instance"}};
    front["members"] = nlohmann::json::array();
    ControllerTable shipped = default_table();
    for (int i = 0; i < 3; ++i) {
      ControllerTable t = shipped;
      t.id = "m" + std::to_string(i);
      if (i > 0) t.options[static_cast<size_t>(i)] = static_cast<uint16_t>((t.options[static_cast<size_t>(i)] + 1) % 8);
      t.objectives = Objectives{100.0 + i, 200.0 + i, 300.0 - i};
      seal(t);
      const std::string rel = "tables/front-000" + std::to_string(i) + ".json";
      EXPECT_TRUE(save_table_file(t, (dir / rel).string()));
      front["members"].push_back({{"id", t.id},
                                  {"options", t.options},
                                  {"table", rel},
                                  {"nuisance", 100.0 + i},
                                  {"progress", 200.0 + i},
                                  {"risk", 300.0 - i}});
    }
    write();
  }
  void write() { std::ofstream(dir / "front.json") << front.dump(2); }
  ~FrontDir() { fs::remove_all(dir); }
};
}  // namespace

TEST(Front, MembersCarryTheirTableFilesGridAndPublishCommand) {
  FrontDir d;
  const auto marks = shipped_marks(std::string(SAFESCAD_SOURCE_DIR) + "/deploy/controllers");
  ASSERT_EQ(marks.size(), 3u);  // default.json, front-low-nuisance.json, front-low-risk.json
  EXPECT_EQ(marks[0].label, "shipped default");
  auto f = load_front(d.dir.string(), marks, 5);
  ASSERT_TRUE(f) << f.error().message;
  const auto& m = (*f)["members"];
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[1]["options"], d.front["members"][1]["options"]);
  EXPECT_EQ(m[2]["objectives"]["risk"], 298.0);
  EXPECT_EQ(m[0]["publish"], "safescad-table publish " + (d.dir / "tables/front-0000.json").string() + " --domain 5");
  // Member 0 has the shipped default's options, so it carries that mark.
  EXPECT_EQ(m[0]["marks"], nlohmann::json::array({"shipped default"}));
  EXPECT_EQ((*f)["marks"][0]["member"], 0);
  EXPECT_TRUE((*f)["marks"][1]["member"].is_null());
  EXPECT_EQ((*f)["marks"][1]["objectives"]["risk"].is_number(), true);
}

TEST(Front, BadDirectoriesAreRefusedByName) {
  FrontDir d;
  d.front["members"][1]["table"] = "../../etc/passwd";
  d.write();
  auto f = load_front(d.dir.string(), {});
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("members[1]"), std::string::npos) << f.error().message;
  EXPECT_NE(f.error().message.find("not inside"), std::string::npos) << f.error().message;

  FrontDir e;
  e.front["members"][2]["options"][0] = (e.front["members"][2]["options"][0].get<int>() + 1) % 8;
  e.write();
  f = load_front(e.dir.string(), {});
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("options differ"), std::string::npos) << f.error().message;

  FrontDir g;
  std::ofstream(g.dir / "front.json") << "{\"format\": \"something-else\", \"members\": []}";
  f = load_front(g.dir.string(), {});
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("format"), std::string::npos);
  EXPECT_FALSE(load_front("/nonexistent/dir", {}));
}
