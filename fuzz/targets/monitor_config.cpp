// Fuzz target: the monitor stage's configuration (monitor.toml): TOML parsing, every key's
// type and range, the [driver]/[signals]/[vehicle]/[rewards] sections and the cross-field
// checks the stage runs after its command-line overrides.
#include "../fuzz_support.hpp"
#include "safescad/config.hpp"
#include "safescad/monitor/config.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  fuzz::refuse_cleanly<StartupError>([&] {
    ConfigReader r = ConfigReader::from_string(fuzz::as_text(data, size), "monitor.toml");
    const monitor::MonitorConfig c = monitor::load_monitor_config(r);
    monitor::validate_monitor_config(c);
    (void)monitor::describe(c).dump();
  });
  return 0;
}
