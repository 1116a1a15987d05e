// Acceleration bounds D(x) <= s̈ <= A(x) and the maximum-velocity curve of constant limits
// (eqs. (1)-(4) and (7) of the paper), as kinoreach.xset.candidates computes them.
//
// The rows: K = nv (1 + n_blocks) affine rows lo_k <= M_k s̈ + C_k ṡ² + g_k <= hi_k (1).
// Rows 0 .. nv-1 are the torque rows (M, C, g of the path dynamics); each joint
// acceleration block adds nv rows (q', q'', 0) with the bounds [a_min, a_max]
// (q̈ = q' s̈ + q'' ṡ²). Zero inertia is judged within each group of nv rows.
//
// Batches: as in path_dynamics.hpp, each state is independent and a batch is a loop over
// [0, n) of the caller's arrays, so a long batch can run in chunks and poll for Ctrl-C
// between them.
#pragma once

#include <cstddef>
#include <vector>

#include "kinoreach/path_dynamics.hpp"

namespace kinoreach {

/// Constant bounds of the K rows: torque limits first, then each acceleration block.
struct ConstantRows {
  /// Throws InvalidInput ("tau_min", "tau_max", "n_blocks") unless lo and hi have
  /// nv (1 + n_blocks) finite values with lo_k < hi_k.
  ConstantRows(std::size_t nv, std::size_t n_blocks, std::vector<double> lo,
               std::vector<double> hi);
  std::size_t rows() const noexcept { return lo.size(); }

  std::size_t nv, n_blocks;
  std::vector<double> lo, hi;
};

/// M, C, g of the K rows at one s, from the stacked cache values [q', q'', M, C, g]
/// (the columns nv .. 6 nv of PathDynamics::values): M = [M, q', ...],
/// C = [C, q'', ...], g = [g, 0, ...].
struct RowValues {
  explicit RowValues(std::size_t k) : M(k), C(k), g(k) {}
  void fill(const double* dq_to_g, std::size_t nv, std::size_t n_blocks) noexcept;
  std::vector<double> M, C, g;
};

/// Per-row candidates at y = ṡ², eqs. (2)-(3), as affine_coefficients writes them:
/// D_i = (τ_lo − g_i)/M_i + (−C_i/M_i) y and A_i = (τ_hi − g_i)/M_i + (−C_i/M_i) y,
/// τ_lo = lo_i, τ_hi = hi_i where M_i >= 0, swapped where M_i < 0. A row with
/// |M_i| <= ZERO_INERTIA_RTOL · max_j |M_j| over its group of nv rows is a
/// zero-inertia row: D_i = −inf, A_i = inf (its constraint acts on the state only).
void accel_candidates(const ConstantRows& rows, const RowValues& v, double y, double* D,
                      double* A) noexcept;

/// D = max_i D_i (3) and A = min_i A_i (2) at y = ṡ²; D > A outside X' (4).
void accel_bounds(const ConstantRows& rows, const RowValues& v, double y, double& D,
                  double& A) noexcept;

/// Scratch space of torque_sq_envelope (K values each): no allocation per state.
struct EnvelopeWork {
  explicit EnvelopeWork(std::size_t k) : absM(k), u0(k), l0(k), u1(k) {}
  std::vector<double> absM, u0, l0, u1;
};

/// (y_lo, y_hi) = (C_l², C_u²) of the rows alone at one s, eq. (7) in closed form, as
/// torque_sq_envelope computes it: with σ_i = sign M_i (+1 at 0), u0 = σ(τ^σ − g),
/// l0 = σ(τ^−σ − g), u1 = −σ C, every pair i < j has
/// G_ij = α_ij + β_ij ṡ² with β_ij = u1_i |M_j| − |M_i| u1_j and
/// α_ij = u0_i |M_j| − |M_i| l0_j (α_ji likewise, β_ji = −β_ij); β < −tiny bounds ṡ²
/// from above by −α_ij/β and from below by α_ji/β, β > tiny the other way round, and a
/// speed-independent pair (|β| <= tiny) with α < −alpha_tol empties the slice
/// (y_lo = inf). tiny = max(BETA_SAMPLE_RTOL (max|u1| max|M| + 1e-300), beta_floor),
/// alpha_tol = ALPHA_RTOL max|u0| max|M|; y_lo >= 0; the diagonal pairs only test
/// u0_i |M_i| − |M_i| l0_i < −alpha_tol.
void torque_sq_envelope(const ConstantRows& rows, const RowValues& v, double beta_floor,
                        EnvelopeWork& work, double& y_lo, double& y_hi) noexcept;

/// Joint velocity limits |q'_i| ṡ <= v_i: the candidate ṡ² <= (v_i / |q'_i|)², inf where
/// q'_i = 0 (or v_i = inf), one per joint.
void joint_velocity_sq(const double* dq, const double* v_max, std::size_t nv,
                       double* out) noexcept;

// ---------------------------------------------------------------- batches on a cache
// Preconditions (checked by the callers that take user data, see bindings.cpp): s in
// the cache's range, ṡ finite with ṡ² finite, rows.nv == dyn.nv().

/// D and A (each n) at the states (s_i, sd_i).
void accel_bounds_batch(const PathDynamics& dyn, const ConstantRows& rows, const double* s,
                        const double* sd, std::size_t n, Side side, double* D, double* A);

/// The per-row D_i and A_i, each (n, K) in C order, at the states (s_i, sd_i).
void accel_candidates_batch(const PathDynamics& dyn, const ConstantRows& rows,
                            const double* s, const double* sd, std::size_t n, Side side,
                            double* D, double* A);

/// y_lo and y_hi (each n) of the rows at s_i.
void torque_sq_envelope_batch(const PathDynamics& dyn, const ConstantRows& rows,
                              const double* s, std::size_t n, Side side, double beta_floor,
                              double* y_lo, double* y_hi);

/// The joint velocity candidates (n, nv) at s_i.
void joint_velocity_sq_batch(const PathDynamics& dyn, const double* v_max, const double* s,
                             std::size_t n, Side side, double* out);

}  // namespace kinoreach
