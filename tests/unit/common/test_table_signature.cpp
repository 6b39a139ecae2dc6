// Controller-table signatures (common/table_signature.hpp): a table signed with the
// synthesiser's key verifies with its public key; a changed table, another key, a
// signature for another table or a damaged file is refused, naming what is wrong.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "safescad/table_signature.hpp"

using namespace safescad;
namespace sg = safescad::signing;

namespace {
std::string dir() {
  static const std::string d = [] {
    const std::string p = ::testing::TempDir() + "safescad-sig-" + std::to_string(getpid());
    std::filesystem::create_directories(p);
    return p;
  }();
  return d;
}
std::string key(const std::string& name, const std::string& kind) {
  const std::string priv = dir() + "/" + name + ".key", pub = dir() + "/" + name + ".pub";
  if (!std::filesystem::exists(priv)) {
    const std::string gen = kind == "ed25519"
                                ? "openssl genpkey -algorithm ED25519 -out " + priv
                                : "openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out " + priv;
    EXPECT_EQ(std::system((gen + " 2>/dev/null && openssl pkey -in " + priv + " -pubout -out " + pub).c_str()), 0);
  }
  return name;
}
ControllerTable table() {
  ControllerTable t = default_table();
  return t;
}
}  // namespace

TEST(TableSignature, SignedTableVerifiesEd25519AndP256) {
  for (const char* kind : {"ed25519", "p256"}) {
    const std::string k = key(std::string("synth-") + kind, kind);
    auto s = sg::sign(table(), dir() + "/" + k + ".key");
    ASSERT_TRUE(s) << s.error().message;
    EXPECT_EQ(s->algorithm, std::string(kind) == "ed25519" ? "ed25519" : "ecdsa-p256-sha256");
    EXPECT_TRUE(sg::verify(table(), *s, dir() + "/" + k + ".pub"));
    // Round trip through the file format.
    auto parsed = sg::parse(sg::to_text(*s), "x.sig");
    ASSERT_TRUE(parsed) << parsed.error().message;
    EXPECT_TRUE(sg::verify(table(), *parsed, dir() + "/" + k + ".pub"));
  }
}

TEST(TableSignature, TamperedTableOtherKeyAndBadFilesAreRefused) {
  const std::string k = key("synth-ed25519", "ed25519"), other = key("other", "ed25519");
  ControllerTable t = table();
  auto s = sg::sign(t, dir() + "/" + k + ".key");
  ASSERT_TRUE(s);
  ControllerTable changed = t;
  changed.options[0] = static_cast<uint16_t>((changed.options[0] + 1) % 8);
  seal(changed);
  auto r = sg::verify(changed, *s, dir() + "/" + k + ".pub");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("signature sha256"), std::string::npos) << r.error().message;
  // A forged signature block that claims the right digest still fails the cryptography.
  sg::TableSignature forged = *s;
  forged.sha256 = sha256_hex(canonical_content(changed));
  r = sg::verify(changed, forged, dir() + "/" + k + ".pub");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("signature does not verify"), std::string::npos) << r.error().message;
  r = sg::verify(t, *s, dir() + "/" + other + ".pub");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("signed by key-id"), std::string::npos) << r.error().message;
  ControllerTable newer = t;
  newer.version += 1;
  seal(newer);
  r = sg::verify(newer, *s, dir() + "/" + k + ".pub");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("signature is for table-version"), std::string::npos);
  EXPECT_FALSE(sg::verify_bytes(t, {}, dir() + "/" + k + ".pub"));

  std::string text = sg::to_text(*s);
  EXPECT_EQ(sg::parse(text.substr(0, text.find("key-id")), "t.sig").error().message, "t.sig: missing 'key-id:' line");
  std::string bad = text;
  bad.replace(bad.find("algorithm: ed25519"), 18, "algorithm: rsa1024");
  EXPECT_EQ(sg::parse(bad, "t.sig").error().message,
            "t.sig:2: algorithm 'rsa1024' is not ed25519 or ecdsa-p256-sha256");
}

TEST(TableSignature, DetachedFileNextToTheTable) {
  const std::string k = key("synth-ed25519", "ed25519");
  const std::string tp = dir() + "/t.json";
  ASSERT_TRUE(save_table_file(table(), tp));
  auto s = sg::sign(table(), dir() + "/" + k + ".key");
  ASSERT_TRUE(s);
  ASSERT_TRUE(sg::save(*s, sg::signature_path(tp)));
  auto t = sg::load_verified_table(tp, dir() + "/" + k + ".pub");
  ASSERT_TRUE(t) << t.error().message;
  std::filesystem::remove(sg::signature_path(tp));
  auto missing = sg::load_verified_table(tp, dir() + "/" + k + ".pub");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("cannot read signature '" + tp + ".sig'"), std::string::npos);
}

TEST(TableSignature, SignatureReceivedWithATableIsCheckedLikeTheFile) {
  const std::string k = key("synth-ed25519", "ed25519"), other = key("other", "ed25519");
  const std::string pub = dir() + "/" + k + ".pub";
  const ControllerTable t = table();
  auto s = sg::sign(t, dir() + "/" + k + ".key");
  ASSERT_TRUE(s);
  ASSERT_LE(s->signature.size(), 128u);  // fits the IDL's sequence<octet, 128>

  auto ok = sg::verify_received(t, s->signature, s->key_id, pub);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->key_id, s->key_id);
  EXPECT_EQ(ok->sha256, s->sha256);
  EXPECT_TRUE(sg::verify(t, *ok, pub));  // what the planner persists verifies again

  auto unsigned_table = sg::verify_received(t, {}, "", pub);
  ASSERT_FALSE(unsigned_table);
  EXPECT_NE(unsigned_table.error().message.find("is unsigned"), std::string::npos);

  auto by_other = sg::sign(t, dir() + "/" + other + ".key");
  ASSERT_TRUE(by_other);
  auto wrong_key = sg::verify_received(t, by_other->signature, by_other->key_id, pub);
  ASSERT_FALSE(wrong_key);
  EXPECT_NE(wrong_key.error().message.find("signed by key-id " + by_other->key_id), std::string::npos)
      << wrong_key.error().message;
  // The other key's signature under the trusted key-id: the key id is only a hint.
  EXPECT_FALSE(sg::verify_received(t, by_other->signature, s->key_id, pub));

  ControllerTable changed = t;
  changed.options[0] = static_cast<uint16_t>((changed.options[0] + 1) % 8);
  seal(changed);
  EXPECT_FALSE(sg::verify_received(changed, s->signature, s->key_id, pub));
}
