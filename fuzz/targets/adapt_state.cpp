// Fuzz target: safescad-adapt's state file (JSON, adapt/src/state.cpp), through the same file
// loader the process uses. A state that parses must write back and parse to the same text.
#include "../fuzz_support.hpp"
#include "safescad/adapt/process.hpp"
#include "safescad/result.hpp"
#include "safescad/synth/spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  static const synth::Spec shipped = synth::load_spec_file(synth::default_spec_path());
  const std::string& path = fuzz::input_file(fuzz::as_text(data, size), "-adapt-state.json");
  fuzz::refuse_cleanly<StartupError>([&] {
    const auto s = adapt::load_state_file(path, shipped);
    if (!s) fuzz::finding("state file", "an existing file read as absent");
    const std::string text = adapt::state_to_json(*s);
    const std::string again = adapt::state_to_json(adapt::parse_state_json(text, "state (written back)", shipped));
    if (again != text) fuzz::finding("state round trip", (text + "\n--- became ---\n" + again).c_str());
  });
  return 0;
}
