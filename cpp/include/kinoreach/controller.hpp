// The Theorem 1 controller on tabulated boundaries of R_ε (kinoreach.motion.control,
// ActuationController; docs/paper_map.md, typo 6 and departure 13):
//
//   λ(x) = (ṡ − Z_u(s)) / (Z_l(s) − Z_u(s)), clipped to [0, 1],   u = D + λ (A − D) (10)
//
// with Z_u = max(√(Z_u²) − band, 0) and Z_l = √(Z_l²) + band, Z_u² and Z_l² cubic
// Hermite pieces and the band a line on each interval of the table's knots. The table
// arrives as the reference builds it (its knots, each interval's ten coefficients and
// 1 / h), and every evaluation repeats the reference's operations in its order (the
// build forbids fused multiply-adds), so λ agrees bit for bit, NaN and ±inf included.
#pragma once

#include <cstddef>
#include <vector>

namespace kinoreach {

/// Coefficients per interval: the cubics of Z_u² and Z_l² in t = (s − s_k) / h_k
/// (c0 + t (c1 + t (c2 + t c3))) and the band's line (b0 + t b1).
inline constexpr std::size_t kControllerColumns = 10;

class ControllerTable {
 public:
  /// `knots` (n >= 2, finite, non-decreasing), `coef` ((n − 1) × 10, C order, finite)
  /// and `inv_h` (n − 1, finite, >= 0: 0 on zero-width intervals). Throws InvalidInput
  /// ("controller.s", "controller.coefficients", "controller.inv_h") otherwise.
  ControllerTable(std::vector<double> knots, std::vector<double> coef,
                  std::vector<double> inv_h);

  std::size_t size() const noexcept { return knots_.size(); }

  /// Interval of s: searchsorted(knots, s, "right") − 1 clamped to [0, n − 2] (NaN:
  /// the last, as NumPy sorts it). `hint`: an interval to try first (a run in s asks
  /// for neighbouring points), any value.
  std::size_t interval(double s, std::size_t hint) const noexcept;

  /// (Z_u − band, Z_l + band) at s (ActuationController.inner_boundaries).
  void inner(double s, std::size_t k, double& zu, double& zl) const noexcept;

  /// λ(s, ṡ) from interval k (the law of Theorem 1 with the width capped at −1e-12).
  double lambda(double s, double sd, std::size_t k) const noexcept;
  double lambda(double s, double sd) const noexcept { return lambda(s, sd, interval(s, 0)); }

  /// Batches over [0, n) of the caller's arrays (any s, sd: nothing to check).
  void lambda_batch(const double* s, const double* sd, std::size_t n, double* out) const noexcept;
  void inner_batch(const double* s, std::size_t n, double* zu, double* zl) const noexcept;

 private:
  /// t = (s − s_k) / h_k clamped to [0, 1]: the place of s in interval k.
  double local(double s, std::size_t k) const noexcept;
  void inner_at(std::size_t k, double t, double& zu, double& zl) const noexcept;
  double lambda_at(std::size_t k, double t, double sd) const noexcept;

  std::vector<double> knots_, coef_, inv_h_;
};

}  // namespace kinoreach
