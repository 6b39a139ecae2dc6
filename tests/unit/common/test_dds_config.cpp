// The start-up check of the Cyclone DDS configuration (common/dds_config.hpp): the
// shipped profiles pass, and each kind of mistake is reported with source, line and value.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <map>

#include "safescad/dds_config.hpp"

using namespace safescad::ddsconfig;

namespace {
EnvLookup env_of(std::map<std::string, std::string> m) {
  return [m](const std::string& k) -> std::optional<std::string> {
    auto it = m.find(k);
    if (it == m.end()) return std::nullopt;
    return it->second;
  };
}
const std::string kDeploy = std::string(SAFESCAD_SOURCE_DIR) + "/deploy/cyclonedds/";
CheckOptions opts(uint32_t domain = 3) {
  CheckOptions o;
  o.domain = domain;
  return o;
}
std::string error_of(const std::string& uri, const CheckOptions& o = opts(), const EnvLookup& env = env_of({})) {
  auto r = check_uri(uri, o, env);
  return r ? std::string("OK: ") + r->describe() : r.error().message;
}
const char* kPeers =
    "<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery>";
}  // namespace

TEST(DdsConfig, ShippedLoopbackProfile) {
  auto r = check_uri("file://" + kDeploy + "loopback.xml", opts(), env_of({}));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->interfaces, std::vector<std::string>{"lo"});
  EXPECT_EQ(r->peers, std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(r->multicast, "false");
  EXPECT_FALSE(r->security);
  EXPECT_NE(r->describe().find("interfaces lo; multicast false; peers 127.0.0.1; participant index auto; security off"),
            std::string::npos)
      << r->describe();
}

TEST(DdsConfig, MultihostProfileExpandsVariablesLikeCyclone) {
  CheckOptions o = opts();
  o.require_interfaces_present = false;
  auto r = check_uri(kDeploy + "multihost.xml", o,
                     env_of({{"SAFESCAD_DDS_INTERFACE", "veth3"}, {"SAFESCAD_PEER_PLAN", "192.168.7.3"}}));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->interfaces, std::vector<std::string>{"veth3"});
  EXPECT_EQ(r->peers, (std::vector<std::string>{"10.77.0.1", "10.77.0.2", "192.168.7.3", "10.77.0.4", "10.77.0.5"}));
}

TEST(DdsConfig, UnsetEnvironmentIsCycloneDefaults) {
  auto r = check_uri("", opts(), env_of({}));
  ASSERT_TRUE(r);
  EXPECT_NE(r->describe().find("Cyclone defaults"), std::string::npos);
}

// scripts/test.sh sets SAFESCAD_REQUIRE_DDS_CONFIG: then Cyclone's defaults are refused with
// a message that names both variables, and a named configuration is still accepted.
TEST(DdsConfig, RequiredConfigurationRefusesCycloneDefaults) {
  const std::string e = error_of("", opts(), env_of({{"SAFESCAD_REQUIRE_DDS_CONFIG", "1"}}));
  EXPECT_NE(e.find("CYCLONEDDS_URI names no configuration"), std::string::npos) << e;
  EXPECT_NE(e.find("SAFESCAD_REQUIRE_DDS_CONFIG=1"), std::string::npos) << e;
  EXPECT_NE(e.find("loopback.xml"), std::string::npos) << e;
  EXPECT_TRUE(check_uri("", opts(), env_of({{"SAFESCAD_REQUIRE_DDS_CONFIG", "0"}})));
  const auto named =
      check_uri("file://" + kDeploy + "loopback.xml", opts(), env_of({{"SAFESCAD_REQUIRE_DDS_CONFIG", "1"}}));
  EXPECT_TRUE(named) << named.error().message;
}

TEST(DdsConfig, ExpansionForms) {
  const auto env = env_of({{"A", "x"}, {"E", ""}});
  EXPECT_EQ(*expand("${A}${B}", env, 0, "t"), "x");
  EXPECT_EQ(*expand("${B:-d${A}}", env, 0, "t"), "dx");
  EXPECT_EQ(*expand("${E:-d}", env, 0, "t"), "d");
  EXPECT_EQ(*expand("${A:+y}${B:+y}", env, 0, "t"), "y");
  EXPECT_EQ(*expand("${CYCLONEDDS_DOMAIN_ID}", env, 42, "t"), "42");
  auto bad = expand("${B:?set B to the unit's address}", env, 0, "here");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "here: ${B} is not set: set B to the unit's address");
  EXPECT_FALSE(expand("${A", env, 0, "t"));
}

TEST(DdsConfig, InlineFragmentsAndShortClosingTags) {
  const std::string uri =
      std::string("<General><Interfaces><NetworkInterface name=\"lo\"/></><AllowMulticast>false</></General>,") +
      kPeers;
  auto r = check_uri(uri, opts(), env_of({}));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->sources.size(), 2u);
  EXPECT_EQ(r->peers, std::vector<std::string>{"127.0.0.1"});
}

TEST(DdsConfig, ErrorsNameSourceLineAndValue) {
  EXPECT_EQ(
      error_of(
          "<CycloneDDS><Domain>\n<General>\n<AllowMultycast>false</AllowMultycast></General></Domain></CycloneDDS>")
          .rfind("CYCLONEDDS_URI inline XML #1:3: unknown element <AllowMultycast> in <General>", 0),
      0u);
  EXPECT_EQ(error_of("<General><AllowMulticast>maybe</AllowMulticast></General>"),
            "CYCLONEDDS_URI inline XML #1:1: AllowMulticast 'maybe': each item must be false, true, default, spdp, asm "
            "or ssm");
  EXPECT_NE(error_of("<General><AllowMulticast>false</AllowMulticast></General>")
                .find("AllowMulticast is false but no <Discovery><Peers><Peer> is configured"),
            std::string::npos);
  EXPECT_NE(error_of("<Discovery><Peers><Peer address=\"10.77.0.300\"/></Peers></Discovery>")
                .find("<Peer address=\"10.77.0.300\">: '10.77.0.300' is not an IPv4 address"),
            std::string::npos);
  EXPECT_NE(error_of("<General><Interfaces><NetworkInterface name=\"nosuch9\"/></Interfaces></General>")
                .find(":1: network interface 'nosuch9' does not exist on this host"),
            std::string::npos);
  EXPECT_NE(error_of("<CycloneDDS><Domain id=\"7\"><General/></Domain></CycloneDDS>")
                .find("no <Domain> applies to domain 3 (ids present: 7)"),
            std::string::npos);
  EXPECT_NE(error_of("<CycloneDDS><Domain id=\"300\"/></CycloneDDS>").find("id must be 'any' or a number in 0..230"),
            std::string::npos);
  EXPECT_NE(error_of("<General><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>none</"
                     "ParticipantIndex>"
                     "<Peers><Peer address=\"10.0.0.1\"/></Peers></Discovery>")
                .find("unicast discovery needs ParticipantIndex auto"),
            std::string::npos);
  EXPECT_NE(error_of("<SharedMemory><Enable>true</Enable></SharedMemory>").find("RouDi"), std::string::npos);
  EXPECT_NE(error_of("<Discovery><LeaseDuration>10 parsecs</LeaseDuration></Discovery>").find("is not a duration"),
            std::string::npos);
  EXPECT_NE(error_of("<General><Interfaces></General>").find("closing tag </General> does not match <Interfaces>"),
            std::string::npos);
  EXPECT_NE(error_of("file:///nonexistent/dds.xml").find("cannot read '/nonexistent/dds.xml'"), std::string::npos);
}

TEST(DdsConfig, MalformedFileReportsItsLine) {
  const std::string p = ::testing::TempDir() + "bad-dds.xml";
  std::ofstream(p) << "<CycloneDDS>\n  <Domain id=\"any\">\n    <General foo=bar/>\n  </Domain>\n</CycloneDDS>\n";
  const std::string e = error_of("file://" + p);
  EXPECT_EQ(e.rfind("file://" + p + ":3: malformed XML", 0), 0u) << e;
}

TEST(DdsConfig, SecurityNeedsEveryDocumentReadable) {
  const std::string sec =
      "<Security><Authentication><IdentityCA>file:/nonexistent/ca.pem</IdentityCA>"
      "<IdentityCertificate>file:/x.pem</IdentityCertificate><PrivateKey>file:/k.pem</PrivateKey>"
      "</Authentication><AccessControl><Governance>file:/g.p7s</Governance><Permissions>file:/p.p7s</Permissions>"
      "<PermissionsCA>file:/ca.pem</PermissionsCA></AccessControl></Security>";
  EXPECT_NE(error_of(sec).find("<identityca> file '/nonexistent/ca.pem' cannot be read"), std::string::npos)
      << error_of(sec);
  const std::string partial =
      "<Security><Authentication><IdentityCA>file:/a</IdentityCA></Authentication><AccessControl/></Security>";
  CheckOptions o = opts();
  o.check_security_files = false;
  EXPECT_NE(error_of(partial, o).find("<Security> lacks <identitycertificate>"), std::string::npos);
}
