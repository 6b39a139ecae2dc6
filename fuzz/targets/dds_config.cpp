// Fuzz target: the start-up check of the Cyclone DDS configuration (common/dds_config):
// the input is a CYCLONEDDS_URI value (inline XML, paths, file:// URIs, ${VAR} references).
// The environment is a fixed fake, so the result does not depend on the machine's.
#include "../fuzz_support.hpp"
#include "safescad/dds_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  static const ddsconfig::EnvLookup env = [](const std::string& name) -> std::optional<std::string> {
    if (name == "SAFESCAD_IFACE") return std::string("lo");
    if (name == "EMPTY") return std::string();
    return std::nullopt;
  };
  ddsconfig::CheckOptions opt;
  opt.domain = 7;
  fuzz::refuse_cleanly<StartupError>([&] {
    auto r = ddsconfig::check_uri(fuzz::as_text(data, size), opt, env);
    if (r) (void)r->describe();
  });
  return 0;
}
