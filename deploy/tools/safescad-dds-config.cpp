// safescad-dds-config: checks a Cyclone DDS configuration the way the stages do before
// they create their participant, and prints the one-line summary they log. For
// operators preparing a compute unit, and for install-time checks.
#include <cstdio>
#include <cstdlib>

#include <CLI/CLI.hpp>

#include "safescad/dds_config.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "safescad-dds-config: check the effective Cyclone DDS configuration (CYCLONEDDS_URI, or --uri) and "
      "print what it configures (interfaces, multicast, peers, security). Exit 0 when it is sensible."};
  std::string uri;
  bool have_uri = false;
  safescad::ddsconfig::CheckOptions opt;
  bool no_iface = false, no_files = false;
  app.add_option("--uri", uri, "configuration to check instead of $CYCLONEDDS_URI (file://..., path or inline XML)")
      ->each([&](const std::string&) { have_uri = true; });
  app.add_option("--domain", opt.domain, "domain id the participant will join")->check(CLI::Range(0, 230));
  app.add_flag("--allow-shared-memory", opt.allow_shared_memory, "accept SharedMemory/Enable=true");
  app.add_flag("--no-interface-check", no_iface,
               "do not require named interfaces to exist here (checking for another unit)");
  app.add_flag("--no-file-check", no_files, "do not read the security files");
  CLI11_PARSE(app, argc, argv);
  opt.require_interfaces_present = !no_iface;
  opt.check_security_files = !no_files;
  if (!have_uri) {
    const char* e = std::getenv("CYCLONEDDS_URI");
    uri = e ? e : "";
  }
  auto r = safescad::ddsconfig::check_uri(uri, opt);
  if (!r) {
    std::fprintf(stderr, "safescad-dds-config: %s\n", r.error().message.c_str());
    return 1;
  }
  std::printf("%s\n", r->describe().c_str());
  return 0;
}
