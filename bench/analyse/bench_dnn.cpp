// bench_dnn: per-sample latency of the dnn analyser's parts on the shipped model
// (deploy/models), each call timed on its own (steady_clock, ~20 ns overhead included):
// float forward pass, int8 forward pass, region lookup (the k-d tree descent to a leaf),
// the whole assess() (normalise, int8, lookup, attentiveness model, debounce), and for
// reference what a run-time proof would cost instead of the lookup (interval then linear
// bound on x +- radius). Inputs are N(0, 1) per normalised feature (the training
// distribution's mean and sd).
// Usage: bench_dnn [iterations]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "safescad/analyse/dnn.hpp"

using namespace safescad::analyse;
using namespace safescad::analyse::dnn;

namespace {
volatile float g_sink = 0;

template <class F>
void measure(const char* name, int n, F&& f) {
  std::vector<double> ns(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f(i);
    ns[static_cast<size_t>(i)] =
        std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  }
  std::sort(ns.begin(), ns.end());
  std::printf("%-34s median %8.0f ns   p99 %8.0f ns   (%d calls)\n", name, ns[ns.size() / 2], ns[ns.size() * 99 / 100],
              n);
}
}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 200000;
  DnnSettings s;
  DnnAnalyser a(s);
  const Model& m = a.model();
  const Int8Model& q = a.int8();
  const Regions& r = a.regions();
  std::mt19937 rng(1);
  std::normal_distribution<float> N(0.0f, 1.0f);
  std::vector<Input> xs(4096);
  for (auto& x : xs) {
    for (int i = 0; i < kInputs; ++i) x(i) = N(rng);
  }
  size_t depth_sum = 0, depth_max = 0;
  for (const auto& x : xs) {  // descent depth of the bench inputs
    size_t d = 0;
    for (int k = 0; r.nodes[static_cast<size_t>(k)].dim >= 0; ++d) {
      const auto& nd = r.nodes[static_cast<size_t>(k)];
      k = x(nd.dim) < nd.threshold ? nd.left : nd.left + 1;
    }
    depth_sum += d, depth_max = std::max(depth_max, d);
  }
  std::printf(
      "model %s (%zu layers); regions: %zu nodes, %zu certified leaves, radius %.3f; descent depth mean %.1f max %zu\n",
      m.version.c_str(), m.layers.size(), r.nodes.size(), r.certified_leaves(), static_cast<double>(r.radius),
      static_cast<double>(depth_sum) / static_cast<double>(xs.size()), depth_max);
  measure("float forward (Eigen, dynamic)", n,
          [&](int i) { g_sink = g_sink + m.logits(xs[static_cast<size_t>(i) & 4095])(0); });
  measure("int8 forward (own kernels)", n, [&](int i) {
    float z[kOutputs];
    q.logits(xs[static_cast<size_t>(i) & 4095], z);
    g_sink = g_sink + z[0];
  });
  measure("region lookup (tree descent)", n,
          [&](int i) { g_sink = g_sink + static_cast<float>(r.find(xs[static_cast<size_t>(i) & 4095])); });
  const Input e = Input::Constant(r.radius);
  const int nb = std::max(1, n / 50);
  measure("run-time proof instead (reference)", nb, [&](int i) {
    const Input& x = xs[static_cast<size_t>(i) & 4095];
    const Decision d = q.decide(x);
    g_sink = g_sink + static_cast<float>(q.certify(x - e, x + e, d) || q.certify_linear(x - e, x + e, d).certified);
  });
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  safescad::msg::SensorSample latest{};
  measure("assess() (whole analyser)", n, [&](int i) {
    const Input& x = xs[static_cast<size_t>(i) & 4095];
    for (int k = 0; k < kFeatureCount; ++k)
      f.value[static_cast<size_t>(k)] = m.mean[static_cast<size_t>(k)] + m.sd[static_cast<size_t>(k)] * x(k);
    latest.stamp.sim_ns = static_cast<int64_t>(i) * 100'000'000;
    g_sink = g_sink + a.assess(f, latest).intention;
  });
  // The opt-in IBP-trained model, whose cells do hold inputs: lookup plus the level check.
  DnnSettings si;
  si.model = "models/takeover-v2-ibp.model.json";
  si.regions = "models/takeover-v2-ibp.regions.json";
  const DnnAnalyser b(si);
  const Regions& ri = b.regions();
  // Inputs that are robust (the full check runs: up to 18 decisions x 2 speeds), drawn at a
  // third of the bench inputs' spread.
  std::vector<Input> ti;
  long tried = 0;
  while (ti.size() < 4096 && tried < 4'000'000) {
    Input x;
    for (int i = 0; i < kInputs; ++i) x(i) = 0.3f * N(rng);
    ++tried;
    if (robust_level(ri, x, true, 45.0, b.model().sd[7], b.model().labels, si.thresholds)) ti.push_back(x);
  }
  if (ti.empty()) ti.push_back(Input::Zero());
  std::printf("model %s: regions %zu nodes, %zu certified leaves; %zu robust of %ld random inputs\n",
              b.model().version.c_str(), ri.nodes.size(), ri.certified_leaves(), ti.size(), tried);
  measure("robust_level (lookup + level check)", n, [&](int i) {
    g_sink = g_sink + static_cast<float>(robust_level(ri, ti[static_cast<size_t>(i) % ti.size()], true, 45.0,
                                                      b.model().sd[7], b.model().labels, si.thresholds));
  });
  return 0;
}
