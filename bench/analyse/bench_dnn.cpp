// bench_dnn: per-sample latency of the dnn analyser's parts on the shipped model
// (deploy/models), each call timed on its own (steady_clock, ~20 ns overhead included):
// float forward pass, int8 forward pass, region lookup (inside a box / outside all boxes),
// and the whole assess() (normalise, int8, lookup, attentiveness model, debounce).
// Inputs are the regions' centres plus noise, i.e. realistic normalised feature vectors.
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
    ns[static_cast<size_t>(i)] = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  }
  std::sort(ns.begin(), ns.end());
  std::printf("%-34s median %8.0f ns   p99 %8.0f ns   (%d calls)\n", name, ns[ns.size() / 2], ns[ns.size() * 99 / 100], n);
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
    x = r.boxes[std::uniform_int_distribution<size_t>(0, r.boxes.size() - 1)(rng)].centre;
    for (int i = 0; i < kInputs; ++i) x(i) += 0.3f * N(rng);
  }
  std::printf("model %s (%zu layers), %zu certified boxes\n", m.version.c_str(), m.layers.size(), r.boxes.size());
  measure("float forward (Eigen, dynamic)", n, [&](int i) { g_sink = g_sink + m.logits(xs[static_cast<size_t>(i) & 4095])(0); });
  measure("int8 forward (own kernels)", n, [&](int i) {
    float z[kOutputs];
    q.logits(xs[static_cast<size_t>(i) & 4095], z);
    g_sink = g_sink + z[0];
  });
  measure("region lookup, outside all boxes", n, [&](int i) { g_sink = g_sink + static_cast<float>(r.find(xs[static_cast<size_t>(i) & 4095])); });
  measure("region lookup, inside the last box", n, [&](int) { g_sink = g_sink + static_cast<float>(r.find(r.boxes.back().centre)); });
  Features f;
  for (int i = 0; i < kFeatureCount; ++i) f.support[static_cast<size_t>(i)] = 30;
  safescad::msg::SensorSample latest{};
  measure("assess() (whole analyser)", n, [&](int i) {
    const Input& x = xs[static_cast<size_t>(i) & 4095];
    for (int k = 0; k < kFeatureCount; ++k) f.value[static_cast<size_t>(k)] = m.mean[static_cast<size_t>(k)] + m.sd[static_cast<size_t>(k)] * x(k);
    latest.stamp.sim_ns = static_cast<int64_t>(i) * 100'000'000;
    g_sink = g_sink + a.assess(f, latest).intention;
  });
  return 0;
}
