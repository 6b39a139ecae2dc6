#include "dobrushin_kernels.hpp"

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <limits>

namespace safescad::synth::detail {

// Dobrushin tier kernels, single precision. Matrices are row-major, rows padded to a
// multiple of 4 and the leading dimension to a multiple of 16 (padding entries are zero and
// stay zero). The squaring keeps a 4 x 16 block of the product in eight 8-wide registers
// (GCC vector extensions; two SSE registers each without AVX). On x86-64 each kernel is also
// compiled for x86-64-v3 (AVX2, FMA) and picked at load time; an FMA rounds once where a
// multiply and an add round twice, which the rounding argument covers as well.
// Not under ThreadSanitizer: GCC instruments the ifunc resolver it generates for the clones
// (a __tsan_func_entry call), and the dynamic loader runs resolvers while relocating, before
// the TSan runtime is set up, so every TSan binary linking the synthesiser crashed before
// main (docs/sanitizers.md). The TSan build runs the baseline kernels.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
#define SAFESCAD_SYNTH_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define SAFESCAD_SYNTH_CLONES
#endif
namespace {
// The load/store helpers take or return a 32-byte vector, which the x86-64 ABI passes in
// memory without AVX and in a ymm register with it (GCC's -Wpsabi note). They are compiled
// for the default ISA only, so an out-of-line call from the x86-64-v3 clone of a kernel
// passes its arguments in the wrong places: at -O0 (Debug and sanitizer builds) load4 read
// from address 0x10 and crashed. always_inline makes every clone carry its own copy at
// every optimisation level, so no vector ever crosses a call (the -Wpsabi note then
// describes a call that never happens).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
#define SAFESCAD_SYNTH_INLINE [[gnu::always_inline]] inline
using v8f = float __attribute__((vector_size(32), aligned(4)));
SAFESCAD_SYNTH_INLINE v8f load8(const float* p) {
  v8f v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
SAFESCAD_SYNTH_INLINE void store8(float* p, v8f v) { std::memcpy(p, &v, sizeof v); }
using v4d = double __attribute__((vector_size(32), aligned(8)));
SAFESCAD_SYNTH_INLINE v4d load4(const double* p) {
  v4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
SAFESCAD_SYNTH_INLINE void store4(double* p, v4d v) { std::memcpy(p, &v, sizeof v); }
#undef SAFESCAD_SYNTH_INLINE
}  // namespace

// Entries below kTiny of the n x ld block set to 0; colmin[j] = min over the n rows (the
// start of the squarings).
void clamp_rows(int n, int ld, float* __restrict m, float* __restrict colmin) {
  for (int j = 0; j < ld; ++j) colmin[j] = std::numeric_limits<float>::infinity();
  for (int i = 0; i < n; ++i) {
    float* r = m + static_cast<ptrdiff_t>(i) * ld;
    for (int j = 0; j < ld; ++j) {
      const float v = r[j] < kTiny ? 0.0f : r[j];
      r[j] = v;
      colmin[j] = std::min(colmin[j], v);
    }
  }
}

// out = (D + N) in for the row-sparse matrix with diagonal d and off-diagonal coef (the
// term's scale already folded in), entries below kTinyD set to 0; acc += out. In double
// precision: its deflation is then negligible even after the 2^j-fold compounding of j
// squarings (in single precision its deflation, ~1e-3 per row on 192-state chains, grew to
// ~70 % of the mass after 10 squarings and lost certificates the old code had).
SAFESCAD_SYNTH_CLONES
void series_term(int n, int ld, const int* row_begin, const int* col, const double* coef, const double* d,
                 const double* __restrict in, double* __restrict out, double* __restrict acc) {
  for (int i = 0; i < n; ++i) {
    const double* x = in + static_cast<ptrdiff_t>(i) * ld;
    double* o = out + static_cast<ptrdiff_t>(i) * ld;
    for (int j0 = 0; j0 < ld; j0 += 8) {
      v4d o0 = d[i] * load4(x + j0), o1 = d[i] * load4(x + j0 + 4);
      for (int t = row_begin[i]; t < row_begin[i + 1]; ++t) {
        const double* y = in + static_cast<ptrdiff_t>(col[t]) * ld + j0;
        o0 += coef[t] * load4(y);
        o1 += coef[t] * load4(y + 4);
      }
      const v4d zero = {};
      o0 = o0 < kTinyD ? zero : o0;
      o1 = o1 < kTinyD ? zero : o1;
      store4(o + j0, o0);
      store4(o + j0 + 4, o1);
      double* s = acc + static_cast<ptrdiff_t>(i) * ld + j0;
      store4(s, load4(s) + o0);
      store4(s + 4, load4(s + 4) + o1);
    }
  }
}

// C = scale A A for the n x n matrix A (rows padded to 4, zero beyond n), entries below
// kTiny set to 0; colmin[j] = min_{i < n} C_ij. Rows of C beyond n are left as they are
// (zero).
SAFESCAD_SYNTH_CLONES
void square_f(int n, int rows, int ld, const float* __restrict A, float* __restrict C, float scale,
              float* __restrict colmin) {
  for (int j = 0; j < ld; ++j) colmin[j] = std::numeric_limits<float>::infinity();
  for (int i0 = 0; i0 < rows; i0 += 4) {
    const float* a0 = A + static_cast<ptrdiff_t>(i0) * ld;
    const float* a1 = a0 + ld;
    const float* a2 = a1 + ld;
    const float* a3 = a2 + ld;
    for (int j0 = 0; j0 < ld; j0 += 16) {
      v8f c00 = {}, c01 = {}, c10 = {}, c11 = {}, c20 = {}, c21 = {}, c30 = {}, c31 = {};
      for (int k = 0; k < n; ++k) {
        const float* b = A + static_cast<ptrdiff_t>(k) * ld + j0;
        const v8f b0 = load8(b), b1 = load8(b + 8);
        c00 += a0[k] * b0;
        c01 += a0[k] * b1;
        c10 += a1[k] * b0;
        c11 += a1[k] * b1;
        c20 += a2[k] * b0;
        c21 += a2[k] * b1;
        c30 += a3[k] * b0;
        c31 += a3[k] * b1;
      }
      // Scaled, entries below kTiny set to 0, stored; column minima over the rows < n.
      const v8f zero = {};
      v8f* acc[8] = {&c00, &c01, &c10, &c11, &c20, &c21, &c30, &c31};
      for (v8f* v : acc) {
        *v *= scale;
        *v = *v < kTiny ? zero : *v;
      }
      v8f m0 = load8(colmin + j0), m1 = load8(colmin + j0 + 8);
      for (int r = 0; r < 4 && i0 + r < n; ++r) {
        float* c = C + static_cast<ptrdiff_t>(i0 + r) * ld + j0;
        store8(c, *acc[2 * r]);
        store8(c + 8, *acc[2 * r + 1]);
        m0 = *acc[2 * r] < m0 ? *acc[2 * r] : m0;
        m1 = *acc[2 * r + 1] < m1 ? *acc[2 * r + 1] : m1;
      }
      store8(colmin + j0, m0);
      store8(colmin + j0 + 8, m1);
    }
  }
}

#pragma GCC diagnostic pop

}  // namespace safescad::synth::detail
