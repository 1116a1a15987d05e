// The constraint set X of constant limits at one point of the path, as
// kinoreach.xset.closed_form.ClosedForm / ClosedFormRows evaluate it for the integrators:
// the per-row candidates D_i, A_i (eqs. (2)-(3)) in the form of
// candidates.accel_candidates_point, the bounds C_l², C_u² of the rows (eq. (7)) and the
// joint velocity limits, and the inertia of each row group (where a row's constraint acts
// on the state alone).
//
// A ClosedFormSet is built once per problem and only read afterwards, so threads share
// it; each evaluation works in a caller's Point (its scratch space).
#pragma once

#include <cstddef>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "kinoreach/path_dynamics.hpp"

namespace kinoreach {

/// The path dynamics, the rows and the state limits of one problem.
class ClosedFormSet {
 public:
  /// `v_max`: empty (no joint velocity limit) or nv positive values (inf: none for that
  /// joint). `beta_floor`: the problem's floor on |β_ij| (eq. (7)). Throws InvalidInput
  /// ("rows", "v_max", "beta_floor") unless they fit the dynamics.
  ClosedFormSet(PathDynamics dyn, ConstantRows rows, double beta_floor,
                std::vector<double> v_max);

  const PathDynamics& dyn() const noexcept { return dyn_; }
  const ConstantRows& rows() const noexcept { return rows_; }
  std::size_t nv() const noexcept { return rows_.nv; }
  std::size_t n_rows() const noexcept { return rows_.rows(); }
  double beta_floor() const noexcept { return beta_floor_; }
  /// number of row groups whose "inertia" can vanish: M (torque) and q' (acceleration)
  std::size_t n_groups() const noexcept { return rows_.n_blocks > 0 ? 2 : 1; }

  /// The values at one s of one panel and the scratch space of the evaluations.
  struct Point {
    explicit Point(const ClosedFormSet& x);
    double s = 0.0;
    std::vector<double> raw;  // [q', q'', M, C, g] of the cache (5 nv)
    RowValues v;              // M, C, g of the K rows
    EnvelopeWork work;
    std::vector<double> D, A;  // per-row candidates (K each)
  };

  /// The cache's values at s from panel k (PathDynamics::values_in) into p.
  void at(double s, std::size_t k, Point& p) const noexcept;

  /// D_i and A_i of every row at y = ṡ² into p.D, p.A: ZERO_INERTIA_RTOL within each
  /// group of nv rows, (τ − (g + C y)) / M otherwise (the reference's point form).
  void candidates(Point& p, double y) const noexcept;

  /// (D_k, A_k) of row k alone at y, with its group's zero-inertia test.
  void row_candidates(const Point& p, std::size_t k, double y, double& D,
                      double& A) const noexcept;

  /// (C_l², C_u²) at the point: the rows' envelope (7) (y_lo >= 0) and the joint
  /// velocity limits (v_i / |q'_i|)².
  void bounds_sq(Point& p, double& lo, double& up) const noexcept;

  /// The "inertia" of group g (0: M_i, 1: q'_i of the acceleration rows) of joint j.
  double inertia(const Point& p, std::size_t g, std::size_t j) const noexcept {
    return p.v.M[g * rows_.nv + j];
  }
  /// The cache column holding it (for root finding on one column).
  std::size_t inertia_column(std::size_t g, std::size_t j) const noexcept {
    return (g == 0 ? 3 : 1) * rows_.nv + j;
  }

 private:
  PathDynamics dyn_;
  ConstantRows rows_;
  double beta_floor_;
  std::vector<double> v_max_;
};

}  // namespace kinoreach
