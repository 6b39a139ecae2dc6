// Start-up check of the effective Cyclone DDS configuration (CYCLONEDDS_URI), run BEFORE
// the participant is created: Cyclone's own XML errors are terse and some mistakes (a
// misspelt interface, multicast off with no peers, a missing certificate) only show up
// as a participant that never finds anyone. The check reads the same sources Cyclone
// reads (a comma-separated list of file:// URIs, plain paths or inline XML, with
// ${VAR}, ${VAR:-default}, ${VAR:+alt} and ${VAR:?message} expanded as Cyclone does),
// reports the first problem as "<source>:<line>: <problem>", and otherwise returns a
// summary to log as the effective DDS configuration.
#pragma once
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/result.hpp"

namespace safescad::ddsconfig {

struct CheckOptions {
  uint32_t domain = 0;                     // the domain the participant will join (which <Domain> applies)
  bool allow_shared_memory = false;        // SharedMemory/Enable=true is refused unless set (blocks without RouDi)
  bool require_interfaces_present = true;  // a named <NetworkInterface> must exist on this host
  bool check_security_files = true;        // certificates, keys and signed documents must be readable
};

/// Environment lookup; the default reads the process environment.
using EnvLookup = std::function<std::optional<std::string>(const std::string&)>;
EnvLookup process_env();

struct Summary {
  std::vector<std::string> sources;     // "file:///..." or "inline XML #k"; empty: Cyclone defaults
  std::vector<std::string> interfaces;  // names/addresses; empty: Cyclone picks one
  std::string multicast = "default";    // AllowMulticast value
  std::vector<std::string> peers;       // unicast discovery peers
  std::string participant_index = "default";
  bool security = false;
  std::string identity_certificate;  // when security is on
  bool shared_memory = false;
  /// One line: "DDS config file:///a.xml: interfaces lo; multicast false; peers 127.0.0.1; ..."
  std::string describe() const;
};

/// Expands ${...} references as Cyclone does (CYCLONEDDS_DOMAIN_ID is the domain id);
/// `where` names the text in errors (an unset ${VAR:?msg} or an unterminated ${).
Result<std::string> expand(std::string_view text, const EnvLookup& env, uint32_t domain, std::string_view where);

/// When this environment variable is set (and not "0"), Cyclone's defaults are an error: a
/// participant needs CYCLONEDDS_URI to name a configuration. scripts/test.sh sets it for every
/// test, so no test process can fall back to multicast on the machine's default interface.
inline constexpr const char* kRequireConfigVariable = "SAFESCAD_REQUIRE_DDS_CONFIG";

/// Checks the configuration in `uri` (the value of CYCLONEDDS_URI; empty: Cyclone's defaults,
/// refused when `env` has kRequireConfigVariable).
Result<Summary> check_uri(std::string_view uri, const CheckOptions& opt, const EnvLookup& env = process_env());

/// Checks the process's CYCLONEDDS_URI; the call the stages make before dds::Participant.
Result<Summary> check_environment(const CheckOptions& opt);

}  // namespace safescad::ddsconfig
