// A small, fast, portable random generator (xoshiro256**, seeded by splitmix64), so that
// searches and simulations are reproducible across standard libraries.
#pragma once
#include <cmath>
#include <cstdint>

namespace safescad::synth {

class Rng {
 public:
  explicit Rng(uint64_t seed) noexcept {
    for (auto& s : s_) s = splitmix(seed);
  }
  uint64_t next() noexcept {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0, 1).
  double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in (0, 1].
  double uniform_open0() noexcept { return (static_cast<double>(next() >> 11) + 1.0) * 0x1.0p-53; }
  /// Uniform integer in [0, n) (Lemire's multiply-shift; negligible bias for small n).
  uint32_t below(uint32_t n) noexcept {
    return static_cast<uint32_t>((static_cast<unsigned __int128>(next() >> 32) * n) >> 32);
  }
  double exponential(double rate) noexcept { return -std::log(uniform_open0()) / rate; }

  static uint64_t splitmix(uint64_t& x) noexcept {
    uint64_t z = (x += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }

 private:
  static uint64_t rotl(uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace safescad::synth
