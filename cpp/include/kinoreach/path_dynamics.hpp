// The path dynamics M(s) s̈ + C(s) ṡ² + g(s) = τ (Sec. II of the paper) as the certified
// cache kinoreach.dynamics.DynamicsCache builds with Pinocchio's RNEA: per panel
// [start_k, start_k + 2 half_k] of s, one polynomial of degree p in the local coordinate
// u = (s − centre_k) / half_k for each of the 6 nv stacked columns [q, q', q'', M, C, g].
//
// The engine reads the cache's arrays and evaluates them exactly as the NumPy reference
// does — the same panel (a binary search of the starts), the same Horner scheme, the same
// operations in the same order (the build forbids fused multiply-adds), so values agree
// bit for bit — and never calls back into Python.
//
// Batches: every evaluation works on one s at a time and keeps no state between points,
// so a batch is a plain loop over [begin, end) of the caller's arrays. A long loop can
// therefore run in chunks (a few thousand points) and poll for Ctrl-C between chunks
// (PyErr_CheckSignals, with the GIL reacquired for that poll only), without the kernels
// knowing about Python.
#pragma once

#include <cstddef>
#include <vector>

namespace kinoreach {

/// Which panel a point on the boundary of two panels belongs to: the one right of it
/// (its right-sided values and derivatives, NumPy's searchsorted side "right") or the
/// one left of it (u = 1, side "left").
enum class Side { right, left };

/// The stacked columns of one panel polynomial: q, q', q'', M, C, g, each nv wide.
enum Column : std::size_t { kQ = 0, kDq = 1, kDdq = 2, kM = 3, kC = 4, kG = 5 };

class PathDynamics {
 public:
  /// The cache's arrays: `coef` (degree + 1, n_panels, 6 nv) highest power first,
  /// C order; `starts`, `half`, `centres` (n_panels) and the covered range
  /// [s_lo, s_hi]. Throws InvalidInput (fields "cache.coef", "cache.starts", ...)
  /// unless the sizes agree, every value is finite, the starts increase strictly,
  /// every half width is positive, each centre lies inside its panel and
  /// s_lo = starts[0] <= starts[last] < s_hi.
  PathDynamics(std::vector<double> coef, std::vector<double> starts,
               std::vector<double> half, std::vector<double> centres, std::size_t degree,
               std::size_t width, double s_lo, double s_hi);

  std::size_t nv() const noexcept { return nv_; }
  std::size_t width() const noexcept { return width_; }
  std::size_t degree() const noexcept { return degree_; }
  std::size_t n_panels() const noexcept { return n_panels_; }
  double s_lo() const noexcept { return s_lo_; }
  double s_hi() const noexcept { return s_hi_; }

  /// Throws InvalidInput for `field` unless every s[0..n) is finite and inside
  /// [s_lo, s_hi] (the reference extrapolates the end panels; the engine refuses).
  void check_points(const double* s, std::size_t n, const char* field) const;

  /// Panel of s: searchsorted(starts, s, side) − 1 clamped to [0, n_panels − 1].
  std::size_t panel(double s, Side side) const noexcept;

  /// Columns [first, last) of [q, q', q'', M, C, g] at s (out has last − first values).
  void values(double s, Side side, std::size_t first, std::size_t last,
              double* out) const noexcept {
    values_in(panel(s, side), s, first, last, out);
  }

  /// The same from the polynomials of panel k (k < n_panels), wherever s is: an
  /// integrator step inside one panel evaluates that panel's polynomials at both of its
  /// ends, so the right-hand side is smooth over the step.
  void values_in(std::size_t k, double s, std::size_t first, std::size_t last,
                 double* out) const noexcept;

  /// Left end of panel k (k < n_panels).
  double start(std::size_t k) const noexcept { return starts_[k]; }

  /// d/ds of M, C and g at s (3 nv values: the exact derivatives of the panel
  /// polynomials, one-sided at a panel boundary as `side` says).
  void derivatives(double s, Side side, double* out) const noexcept;

  /// q‴ at s: d/ds of q'' (nv values, one-sided at a panel boundary as `side` says),
  /// the slope of the C of a joint acceleration row.
  void third(double s, Side side, double* out) const noexcept;

 private:
  std::size_t nv_, width_, degree_, n_panels_;
  double s_lo_, s_hi_;
  std::vector<double> starts_, half_, centres_;
  /// Columns [first, last) of d/ds of [q'', M, C, g] at s.
  void slopes(double s, Side side, std::size_t first, std::size_t last,
              double* out) const noexcept;

  // panel-major copies of the polynomials: (n_panels, degree + 1, width) for the values,
  // (n_panels, degree, 4 nv) for d/ds of q'', M, C, g with coefficient (c · power) /
  // half, computed once as the reference computes it
  std::vector<double> coef_, dcoef_;
};

}  // namespace kinoreach
