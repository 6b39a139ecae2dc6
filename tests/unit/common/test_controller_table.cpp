// Requirement: controller tables are validated (dimensions, option range, digest) and a
// bad table is refused with a message naming the field (design.md, conventions 10).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include <nlohmann/json.hpp>

#include "safescad/controller_table.hpp"
#include "safescad/table_message.hpp"

using namespace safescad;

namespace {
ControllerTable sample_table() {
  ControllerTable t;
  t.id = "t1";
  t.version = 3;
  t.dims = {3, 2, 2};
  t.options = {0, 1, 2, 3, 4, 5, 6, 7, 7, 6, 5, 4, 3, 2, 1, 0};
  t.objectives = Objectives{1.5, 200.0, 3.25};
  t.spec_id = "default-instance";
  seal(t);
  return t;
}
}  // namespace

TEST(CombinationEncoding, MatchesDefaultInstance) {
  const Dimensions d{3, 2, 2};
  // index(a, v) is the bit string a1 a2 v
  EXPECT_EQ(combination_index(0b10, 0, d), 4);
  EXPECT_EQ(combination_index(0b01, 1, d), 3);
  EXPECT_EQ(combination_index(0b11, 1, d), 7);
  EXPECT_EQ(combination_alerts(6, d), 0b11u);
  EXPECT_EQ(combination_speed(5, d), 1);
  EXPECT_TRUE(alert_on(0b10, 0, d));   // a1 = acoustic
  EXPECT_FALSE(alert_on(0b10, 1, d));  // a2 = haptic
  EXPECT_EQ(d.option_count(), 16);
}

TEST(ControllerTable, RoundTripsThroughJson) {
  const ControllerTable t = sample_table();
  auto back = parse_table_json(to_json_text(t), "mem");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->options, t.options);
  EXPECT_EQ(back->sha256, t.sha256);
  ASSERT_TRUE(back->objectives);
  EXPECT_DOUBLE_EQ(back->objectives->risk, 3.25);
  EXPECT_EQ(back->next(1, 2), 2);
  EXPECT_EQ(back->next(2, 0), 7);
}

TEST(ControllerTable, DigestCoversOptionsAndVersion) {
  ControllerTable t = sample_table();
  const std::string before = t.sha256;
  t.options[3] = 0;
  EXPECT_FALSE(validate(t));
  t = sample_table();
  t.version = 4;
  auto r = validate(t);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("sha256 mismatch"), std::string::npos);
  seal(t);
  EXPECT_NE(t.sha256, before);
  EXPECT_TRUE(validate(t));
}

TEST(ControllerTable, RejectsBadTablesNamingTheField) {
  auto msg_of = [](ControllerTable t, bool reseal = true) {
    if (reseal) seal(t);
    auto r = validate(t);
    return r ? std::string() : r.error().message;
  };
  ControllerTable t = sample_table();
  t.options.pop_back();
  EXPECT_NE(msg_of(t).find("15 entries, expected"), std::string::npos);
  t = sample_table();
  t.options[5] = 8;
  EXPECT_NE(msg_of(t).find("options[5] = 8"), std::string::npos);
  t = sample_table();
  t.dims.levels = 1;
  EXPECT_NE(msg_of(t).find("levels"), std::string::npos);
  t = sample_table();
  t.id.clear();
  EXPECT_NE(msg_of(t).find("id"), std::string::npos);
  EXPECT_FALSE(validate_for(sample_table(), Dimensions{3, 3, 2}));
}

TEST(ControllerTable, ParserRejectsMalformedFiles) {
  const std::string good = to_json_text(sample_table());
  EXPECT_FALSE(parse_table_json("{", "f.json"));
  auto r = parse_table_json("[]", "f.json");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("f.json"), std::string::npos);
  auto j = nlohmann::json::parse(good);
  j["surprise"] = 1;
  r = parse_table_json(j.dump(), "f.json");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("surprise"), std::string::npos);
  j = nlohmann::json::parse(good);
  j["options"][0] = -1;
  EXPECT_FALSE(parse_table_json(j.dump(), "f.json"));
  j = nlohmann::json::parse(good);
  j["version"] = 0;
  EXPECT_FALSE(parse_table_json(j.dump(), "f.json"));
  j = nlohmann::json::parse(good);
  j["format_version"] = 2;
  EXPECT_FALSE(parse_table_json(j.dump(), "f.json"));
  j = nlohmann::json::parse(good);
  j["dimensions"]["speeds"] = "two";
  EXPECT_FALSE(parse_table_json(j.dump(), "f.json"));
  // Without a digest the file is sealed on load (hand-written tables).
  j = nlohmann::json::parse(good);
  j.erase("sha256");
  r = parse_table_json(j.dump(), "f.json");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->sha256, sample_table().sha256);
}

TEST(ControllerTable, DevicesAndDirectoriesAreRefusedUnread) {
  auto dev = load_table_file("/dev/zero");  // reading it would never end
  ASSERT_FALSE(dev);
  EXPECT_NE(dev.error().message.find("/dev/zero: not a regular file"), std::string::npos) << dev.error().message;
  auto dir = load_table_file("/tmp");
  ASSERT_FALSE(dir);
  EXPECT_NE(dir.error().message.find("not a regular file"), std::string::npos) << dir.error().message;
}

TEST(ControllerTable, SaveIsAtomicAndLoadsBack) {
  const std::string path = ::testing::TempDir() + "table_save_test.json";
  ASSERT_TRUE(save_table_file(sample_table(), path));
  auto r = load_table_file(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->id, "t1");
  std::remove(path.c_str());
  EXPECT_FALSE(load_table_file(path));
}

TEST(ControllerTable, DefaultTableIsTheShippedFile) {
  const ControllerTable t = default_table();
  EXPECT_TRUE(validate_for(t, Dimensions{3, 2, 2}));
  auto file = load_table_file(SAFESCAD_SOURCE_DIR "/deploy/controllers/default.json");
  ASSERT_TRUE(file) << file.error().message;
  EXPECT_EQ(t.sha256, file->sha256);
  EXPECT_EQ(t.options, file->options);
  ASSERT_TRUE(t.objectives);
}

TEST(TableMessage, RoundTripAndNullBufferGuard) {
  TableMessage tm;
  Stamper st;
  to_message(sample_table(), "car", st.next(0), tm);
  EXPECT_EQ(tm.m.options._length, 16u);
  EXPECT_EQ(dds::TopicTraits<msg::ControllerTable>::check(tm.m), nullptr);
  auto back = from_message(tm.m);
  ASSERT_TRUE(back);
  EXPECT_TRUE(validate(*back));
  EXPECT_EQ(back->options, sample_table().options);
  msg::ControllerTable bad = tm.m;
  bad.options._buffer = nullptr;
  EXPECT_NE(dds::TopicTraits<msg::ControllerTable>::check(bad), nullptr);
  EXPECT_FALSE(from_message(bad));
}

TEST(TableMessage, CarriesASignatureWithinItsBound) {
  TableMessage tm;
  Stamper st;
  to_message(sample_table(), "car", st.next(0), tm);
  auto none = signature_of(tm.m);
  ASSERT_TRUE(none);
  EXPECT_TRUE(none->bytes.empty());
  EXPECT_EQ(none->key_id, "");

  const std::vector<unsigned char> sig(64, 0xab);
  to_message(sample_table(), "car", st.next(0), tm, sig, "0123456789abcdef");
  EXPECT_EQ(dds::TopicTraits<msg::ControllerTable>::check(tm.m), nullptr);
  auto got = signature_of(tm.m);
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_EQ(got->bytes, sig);
  EXPECT_EQ(got->key_id, "0123456789abcdef");

  msg::ControllerTable bad = tm.m;
  bad.signature._buffer = nullptr;
  EXPECT_NE(dds::TopicTraits<msg::ControllerTable>::check(bad), nullptr);
  auto refused = signature_of(bad);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("signature length 64"), std::string::npos);

  const std::vector<unsigned char> too_long(129, 1);
  EXPECT_THROW(to_message(sample_table(), "car", st.next(0), tm, too_long, "k"), std::length_error);
}
