// The tolerances the kernels share with the Python reference; each value and its reason
// live in kinoreach/tolerances.py, and tests/engine checks these copies against it
// (kinoreach._core exposes them).
#pragma once

namespace kinoreach::tol {

/// |M_i| <= ZERO_INERTIA_RTOL · max_j |M_j| (of the row's group): a zero-inertia row
inline constexpr double ZERO_INERTIA_RTOL = 1e-9;
/// |β_ij| below this fraction of max|C_i| · max|M_j| is round-off (speed-independent)
inline constexpr double BETA_SAMPLE_RTOL = 1e-14;
/// a speed-independent pair with α_ij below −ALPHA_RTOL · max|u0| · max|M| empties X
inline constexpr double ALPHA_RTOL = 1e-12;

/// two rows' candidates within this fraction of their size are tied (the mode probe)
inline constexpr double MODE_TIE_RTOL = 1e-10;
/// the step of the one-sided differences of a boundary's slope
inline constexpr double SLOPE_STEP = 1e-6;
/// candidates within this fraction of the boundary's value are tied at it (at least
/// TIE_FLOOR absolute)
inline constexpr double TIE_RTOL = 1e-9;
inline constexpr double TIE_FLOOR = 1e-12;
/// tied candidates whose slopes differ by more than this (relative) meet at a kink
inline constexpr double SLOPE_SPREAD_RTOL = 1e-9;

}  // namespace kinoreach::tol
