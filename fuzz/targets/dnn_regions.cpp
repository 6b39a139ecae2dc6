// Fuzz target: the dnn analyser's regions file (JSON: a k-d tree of certified cells, each
// leaf with its proved class sets). An accepted file must be a tree whose descent ends in
// a leaf for any input, whose certified leaves have a class in every head, and whose lookup
// and level check (robust_level) run on it.
#include <limits>

#include "../fuzz_support.hpp"
#include "safescad/analyse/dnn.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  using namespace safescad::analyse::dnn;
  const std::string& path = fuzz::input_file(fuzz::as_text(data, size), "-regions.json");
  fuzz::refuse_cleanly<StartupError>([&] {
    const Regions r = load_regions(path);
    if (r.nodes.empty()) fuzz::finding("accepted regions without a root", path.c_str());
    for (const auto& n : r.nodes)
      if (n.dim < 0 && n.certified && (n.allowed[0] == 0 || n.allowed[1] == 0 || n.allowed[2] == 0))
        fuzz::finding("accepted a certified leaf with an empty class set", path.c_str());
    LabelInfo labels;
    labels.time_lo_s = 1, labels.time_hi_s = 6, labels.quality_lo = 0.3, labels.quality_hi = 0.7;
    labels.time_class_s = {1.5, 3.0, 7.0}, labels.quality_class = {0.2, 0.6, 0.8};
    const AttentivenessThresholds t;
    const float probes[] = {0.0f, 1.0f, -1.0f, 1e30f, -1e30f, std::numeric_limits<float>::infinity()};
    for (float v : probes) {
      const Input x = Input::Constant(v);
      const int leaf = r.leaf(x);
      if (leaf < 0 || static_cast<size_t>(leaf) >= r.nodes.size() || r.nodes[static_cast<size_t>(leaf)].dim >= 0)
        fuzz::finding("descent did not end in a leaf", path.c_str());
      const int found = r.find(x);
      if (found >= 0 && (found != leaf || !r.nodes[static_cast<size_t>(found)].certified))
        fuzz::finding("find() returned an uncertified or other leaf", path.c_str());
      (void)robust_level(r, x, true, 45.0, 10.0, labels, t);
    }
  });
  return 0;
}
