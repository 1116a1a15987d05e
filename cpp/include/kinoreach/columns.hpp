// The candidate columns of the boundary of X for constant limits (eq. (7)), as
// kinoreach.xset.candidates.Candidates.columns computes them on a certified cache, and
// the active candidate of C_u and C_l (the kinks of the boundary are where it changes).
//
// Upper side, (K² + L nv) columns: the ordered pairs i·K + j of the K rows of eq. (1),
// each the candidate ṡ² <= −α_ij / β_ij where β_ij < −tiny (inf otherwise; α, β, tiny
// as in candidates.hpp), then each of the L joint velocity limits' nv columns
// (v_i / |q'_i|)² (inf where q'_i = 0). Lower side, 2 columns: "rest" (0) and "torque",
// y_lo of the pairs (inf where a speed-independent pair cannot be met).
//
// The same operations in the same order as the NumPy reference (the build forbids fused
// multiply-adds), so the columns agree bit for bit and the active candidate (the first
// minimum / maximum, as argmin / argmax) is the same index.
#pragma once

#include <cstddef>
#include <vector>

#include "kinoreach/closed_form.hpp"

namespace kinoreach {

class SetColumns {
 public:
  /// `velocity`: L blocks of nv joint velocity limits (> 0, inf: none for that joint),
  /// one per JointVelocityLimit of the problem, in order. Throws InvalidInput
  /// ("v_blocks") unless it has a multiple of nv values, all > 0.
  SetColumns(ClosedFormSet x, std::vector<double> velocity);

  const ClosedFormSet& xset() const noexcept { return x_; }
  std::size_t n_rows() const noexcept { return x_.n_rows(); }
  std::size_t n_upper() const noexcept { return x_.n_rows() * x_.n_rows() + velocity_.size(); }
  static constexpr std::size_t n_lower() noexcept { return 2; }

  /// Scratch space of one evaluation (a Point and the pair terms of eq. (7)).
  struct Work {
    explicit Work(const SetColumns& c);
    ClosedFormSet::Point p;
    std::vector<double> absM, u0, l0, u1;
  };

  /// Moves w to s (panel of s on `side`).
  void at(double s, Side side, Work& w) const noexcept;
  /// Moves w to the point whose cache values [q, q', q'', M, C, g] (6 nv) are `values`.
  void at_values(double s, const double* values, Work& w) const noexcept;
  /// The upper columns (n_upper) and lower columns (2) at w's point.
  void columns(Work& w, double* upper, double* lower) const noexcept;
  /// The pair candidate of column k = i·K + j as torque_pair_candidates gives it:
  /// −α_ij / β_ij with σ held at the point's signs, NaN where β_ij = 0 (eq. (7)).
  double pair_value(const Work& w, std::size_t k) const noexcept;
  /// M of row r (torque rows: M_r; acceleration rows: q'_r) at w's point.
  double row_inertia(const Work& w, std::size_t r) const noexcept { return w.p.v.M[r]; }

 private:
  void signed_terms(Work& w) const noexcept;
  ClosedFormSet x_;
  std::vector<double> velocity_;
};

/// Index of the first smallest (upper) or largest (lower) of x[0..n), as NumPy's
/// argmin / argmax give it (the first NaN, if any); n > 0.
std::size_t first_min(const double* x, std::size_t n) noexcept;
std::size_t first_max(const double* x, std::size_t n) noexcept;

}  // namespace kinoreach
