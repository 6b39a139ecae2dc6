// Fuzz target: the analyse stage's configuration (analyse.toml): top-level keys, [window]
// and every registered analyser's section (oracle, rules, dnn), all validated at start-up.
#include "../fuzz_support.hpp"
#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/config.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  static const analyse::AnalyserRegistry registry = analyse::builtin_registry();
  fuzz::refuse_cleanly<StartupError>([&] {
    ConfigReader r = ConfigReader::from_string(fuzz::as_text(data, size), "analyse.toml");
    const analyse::LoadedConfig c = analyse::load_config(r, registry);
    (void)analyse::describe(c.stage);
  });
  return 0;
}
