// Fuzz target: the dnn analyser's model file (JSON: normalisation, layers, labels,
// calibration). An accepted model must pass its own check() and, when calibrated, build
// the int8 network and run one forward pass.
#include "../fuzz_support.hpp"
#include "safescad/analyse/dnn_model.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  using namespace safescad::analyse::dnn;
  const std::string& path = fuzz::input_file(fuzz::as_text(data, size), "-model.json");
  fuzz::refuse_cleanly<StartupError>([&] {
    const Model m = load_model(path);
    if (const std::string problem = m.check(); !problem.empty())
      fuzz::finding("accepted model fails check()", problem.c_str());
    const Input zero = Input::Zero();
    (void)m.logits(zero);
    if (!m.act_range.empty()) {
      const Int8Model q(m);
      float out[kOutputs];
      q.logits(zero, out);
    }
  });
  return 0;
}
