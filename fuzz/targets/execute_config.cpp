// Fuzz target: the execute stage's configuration (execute.toml), through the stage's own
// file loader (take-over window, speeds, effectors, safe default, dimensions).
#include "../fuzz_support.hpp"
#include "safescad/execute/config.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  const std::string& path = fuzz::input_file(fuzz::as_text(data, size), "-execute.toml");
  fuzz::refuse_cleanly<StartupError>([&] { (void)execute::load_execute_config(path); });
  return 0;
}
