// TableTrust (common/table_trust.hpp), the one table policy of the planner and of adapt:
// without a key tables are taken unsigned; with one, files and received messages must
// carry a verifying signature of that key; a swapped-in table persists with its signature
// and resumes only while the pair still verifies.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "safescad/table_message.hpp"
#include "safescad/table_trust.hpp"

using namespace safescad;
namespace sg = safescad::signing;

namespace {
std::string dir() {
  static const std::string d = [] {
    const std::string p = ::testing::TempDir() + "safescad-trust-" + std::to_string(getpid());
    std::filesystem::remove_all(p);
    std::filesystem::create_directories(p);
    return p;
  }();
  return d;
}
// A fresh Ed25519 key pair <name>.key / <name>.pub in dir().
std::string keypair(const std::string& name) {
  const std::string priv = dir() + "/" + name + ".key", pub = dir() + "/" + name + ".pub";
  if (!std::filesystem::exists(pub)) {
    const std::string gen = "openssl genpkey -algorithm ED25519 -out " + priv + " 2>/dev/null && openssl pkey -in " +
                            priv + " -pubout -out " + pub;
    EXPECT_EQ(std::system(gen.c_str()), 0);
  }
  return dir() + "/" + name;
}
ControllerTable newer_table(uint32_t version) {
  ControllerTable t = default_table();
  t.id = "trust-test";
  t.version = version;
  seal(t);
  return t;
}
}  // namespace

TEST(TableTrust, WithoutKeyTablesAreTakenUnsigned) {
  const TableTrust trust("");
  EXPECT_FALSE(trust.checks_signatures());
  const std::string f = dir() + "/unsigned.json";
  ASSERT_TRUE(save_table_file(newer_table(2), f));
  auto t = trust.load(f);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->version, 2u);
  TableMessage m;
  to_message(*t, "vehicle-1", msg::Stamp{}, m);
  auto r = trust.receive(m.m);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->signature.has_value());
}

TEST(TableTrust, WithKeyOnlyTablesSignedByThatKeyAreBelieved) {
  const std::string k = keypair("operator"), other = keypair("intruder");
  const TableTrust trust(k + ".pub");
  EXPECT_TRUE(trust.checks_signatures());
  EXPECT_EQ(trust.key_description().size(), 16u);  // the key id
  const ControllerTable t = newer_table(3);
  const std::string f = dir() + "/signed.json";
  ASSERT_TRUE(save_table_file(t, f));
  // A file without its .sig is refused, naming the signature.
  auto missing = trust.load(f);
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find(".sig"), std::string::npos) << missing.error().message;
  auto sig = sg::sign(t, k + ".key");
  ASSERT_TRUE(sig) << sig.error().message;
  ASSERT_TRUE(sg::save(*sig, sg::signature_path(f)));
  auto loaded = trust.load(f);
  ASSERT_TRUE(loaded) << loaded.error().message;

  // Received: unsigned, signed by another key, and signed by the key.
  TableMessage unsigned_m, foreign_m, good_m;
  to_message(t, "vehicle-1", msg::Stamp{}, unsigned_m);
  EXPECT_FALSE(trust.receive(unsigned_m.m));
  auto foreign = sg::sign(t, other + ".key");
  ASSERT_TRUE(foreign);
  to_message(t, "vehicle-1", msg::Stamp{}, foreign_m, foreign->signature, foreign->key_id);
  auto refused = trust.receive(foreign_m.m);
  ASSERT_FALSE(refused);
  to_message(t, "vehicle-1", msg::Stamp{}, good_m, sig->signature, sig->key_id);
  auto good = trust.receive(good_m.m);
  ASSERT_TRUE(good) << good.error().message;
  ASSERT_TRUE(good->signature.has_value());
  EXPECT_EQ(good->signature->key_id, sig->key_id);
  // A table changed after signing does not verify with the original signature.
  ControllerTable changed = t;
  changed.options[0] = static_cast<uint16_t>((changed.options[0] + 1) % 8);
  seal(changed);
  EXPECT_FALSE(trust.verify(changed, good_m.m));
}

TEST(TableTrust, PersistedTableResumesOnlyWhileItVerifies) {
  const std::string k = keypair("operator");
  const TableTrust trust(k + ".pub");
  const std::string state = dir() + "/state";
  std::filesystem::create_directories(state);
  EXPECT_FALSE(trust.resume(state).has_value());  // nothing persisted yet

  const ControllerTable t = newer_table(7);
  auto sig = sg::sign(t, k + ".key");
  ASSERT_TRUE(sig);
  ASSERT_TRUE(trust.persist(state, {t, *sig}));
  auto resumed = trust.resume(state);
  ASSERT_TRUE(resumed.has_value());
  ASSERT_TRUE(*resumed) << resumed->error().message;
  EXPECT_EQ((*resumed)->version, 7u);
  EXPECT_EQ((*resumed)->sha256, t.sha256);

  // A table file changed on disk no longer matches its signature: resume refuses it.
  ControllerTable other = newer_table(8);
  ASSERT_TRUE(save_table_file(other, TableTrust::persisted_path(state)));
  auto tampered = trust.resume(state);
  ASSERT_TRUE(tampered.has_value());
  EXPECT_FALSE(*tampered);
}
