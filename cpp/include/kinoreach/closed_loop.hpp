// The closed loop in s (kinoreach.motion._collocation): with y = ṡ² the forward system
// (11) is dy/ds = F(s, y) = 2 (D + λ (A − D)) (10). For constant limits every row's
// candidates are affine in y, D_i = aD_i + bD_i y and A_i = aA_i + bA_i y (eqs. (2)-(3)),
// so a collocation stage evaluates the rows' coefficients once and every Newton sweep
// reuses them; these kernels give the coefficients at stage points and F, dF/dy and the
// mode (active rows, λ clipped) at stage values, as kinoreach.motion._collocation_field
// computes them (the same operations in the same order: bit for bit).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "kinoreach/path_dynamics.hpp"

namespace kinoreach {

/// (aD, bD, aA, bA) of the K rows at one s from its row values, as affine_coefficients
/// writes them: τ_lo = lo_i, τ_hi = hi_i where M_i >= 0 (swapped where M_i < 0),
/// aD = (τ_lo − g)/M, aA = (τ_hi − g)/M, bD = bA = (−C)/M; a zero-inertia row
/// (|M_i| <= ZERO_INERTIA_RTOL · max |M_j| of its group) gives aD = −inf, aA = inf,
/// b = 0. Outputs K values each, `stride` apart.
void affine_rows(const ConstantRows& rows, const RowValues& v, double* aD, double* bD,
                 double* aA, double* bA, std::size_t stride) noexcept;

/// affine_rows at the points s[0..n) of the cache's range (side "right"): each output
/// (K, n) in C order, a line of n stages per row.
void affine_rows_batch(const PathDynamics& dyn, const ConstantRows& rows, const double* s,
                       std::size_t n, double* aD, double* bD, double* aA, double* bA);

/// The rows' coefficients of n stages: element (i, j) of each at [i row_stride + j].
struct StageRows {
  const double *aD, *bD, *aA, *bA;
  std::size_t K, n, row_stride;
  const double *zu, *zl;  // the controller's inner boundaries (unused when constant)
};

/// F = 2 (D + λ (A − D)), J = dF/dy, the mode and D, A at stage values Y[0..n):
/// D = max_i D_i (3), A = min_i A_i (2) (the first such row; the first NaN if any, as
/// NumPy's argmax), λ of Theorem 1 from (zu, zl) or the constant `level`;
/// mode = clip + 3 (row_D + K row_A), clip 0 (λ = 0), 1 (inside) or 2 (λ = 1).
void collocation_field(const StageRows& r, bool constant, double level, const double* Y,
                       double* F, double* J, std::int64_t* mode, double* D,
                       double* A) noexcept;

/// y_0 = y0, y_{k+1} = φ_k y_k + ψ_k (k < n) into y[0..n]: the blocked prefix scan of
/// the reference (_collocation._scan: Hillis–Steele inside blocks of 64, the blocks
/// chained in order), with its rounding.
void linear_scan(const double* phi, const double* psi, std::size_t n, double y0, double* y);

/// Parameters of the Newton solve of the 2-stage Gauss collocation equations.
struct NewtonOptions {
  std::size_t sweeps = 12;     // sweeps before giving up on the rest
  std::size_t min_span = 512;  // after two sweeps, a sweep covers at least this many ...
  double rtol = 1e-14;         // ... and its stages converge to this relative change
};

/// The solve of _collocation._newton on a grid of n intervals (widths h) from
/// y(s_0) = y0: `rows` holds the 2n stages' coefficients, `Y` (2n, the first guess)
/// is overwritten with the iterate, y (n + 1) the node values and F, mode, D, A (2n)
/// the field at the previous iterate. Returns the converged prefix: the number of
/// intervals (0 if not even the first converged). Each sweep linearises the field at
/// the current stages, solves each interval's 2×2 system and chains the intervals by
/// linear_scan (y_{k+1} = Φ_k y_k + ψ_k), exactly as the reference.
std::size_t gauss_newton(const StageRows& rows, bool constant, double level, const double* h,
                         double y0, const NewtonOptions& opt, double* Y, double* y, double* F,
                         std::int64_t* mode, double* D, double* A);

}  // namespace kinoreach
