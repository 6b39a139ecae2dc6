// Fuzz target: the planner's configuration (plan.toml), through the same file loader the
// stage uses.
#include "../fuzz_support.hpp"
#include "safescad/plan/config.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  const std::string& path = fuzz::input_file(fuzz::as_text(data, size), "-plan.toml");
  fuzz::refuse_cleanly<StartupError>([&] { (void)plan::load_plan_config(path); });
  return 0;
}
