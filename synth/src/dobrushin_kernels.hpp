// Internal to the synth library: the vectorised kernels of the Dobrushin tier of the
// evaluator (evaluate.cpp's dobrushin_bound), in their own file so the ISA clones and the
// vector-extension code stay apart from the numerical method. Matrices are row-major, rows
// padded to a multiple of 4 and the leading dimension to a multiple of 16 (padding entries
// are zero and stay zero).
#pragma once

namespace safescad::synth::detail {

// Stored entries and coefficients below this are set to 0, which only lowers a lower bound.
// Then no product in the kernels underflows (a product of two stored values or of a stored
// value and a coefficient is 0 or at least 2^-120, normal in single precision), so every
// rounding error is relative and covered by the deflation factors; subnormal arithmetic
// would also be slow.
constexpr float kTiny = 0x1p-60f;
constexpr double kTinyD = 0x1p-400;  // the same for the double-precision series

/// Entries below kTiny of the n x ld block set to 0; colmin[j] = min over the n rows (the
/// start of the squarings).
void clamp_rows(int n, int ld, float* __restrict m, float* __restrict colmin);
/// out = (D + N) in for the row-sparse matrix with diagonal d and off-diagonal coef (the
/// term's scale already folded in), entries below kTinyD set to 0; acc += out (double).
void series_term(int n, int ld, const int* row_begin, const int* col, const double* coef, const double* d,
                 const double* __restrict in, double* __restrict out, double* __restrict acc);
/// C = scale A A for the n x n matrix A (rows padded to 4, zero beyond n), entries below
/// kTiny set to 0; colmin[j] = min_{i < n} C_ij. Rows of C beyond n are left as they are.
void square_f(int n, int rows, int ld, const float* __restrict A, float* __restrict C, float scale,
              float* __restrict colmin);

}  // namespace safescad::synth::detail
