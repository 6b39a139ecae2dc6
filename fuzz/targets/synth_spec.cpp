// Fuzz target: the synthesiser's problem spec (TOML). A spec that parses must also write
// back and parse to the same text (spec_to_toml is documented to round-trip).
#include "../fuzz_support.hpp"
#include "safescad/synth/spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  fuzz::refuse_cleanly<synth::SpecError>([&] {
    const synth::Spec s = synth::parse_spec(fuzz::as_text(data, size), "spec.toml");
    const std::string text = synth::spec_to_toml(s);
    const std::string again = synth::spec_to_toml(synth::parse_spec(text, "spec.toml (written back)"));
    if (again != text) fuzz::finding("spec round trip", (text + "\n--- became ---\n" + again).c_str());
  });
  return 0;
}
