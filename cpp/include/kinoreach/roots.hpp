// Bracketing root finding, the Illinois variant of regula falsi, as
// kinoreach._util.roots.illinois runs it, one bracket at a time: the reference's
// vectorised loop treats every bracket on its own (its window of widths is per
// bracket), so with the same function values this gives the same roots bit for bit.
// Used for the kinks of the boundary (the difference of two candidates, the inertia of
// a row) and the roots of S of condition (21).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <string>

#include "kinoreach/errors.hpp"

namespace kinoreach {

namespace roots {

/// iterations after which a bracket that has not halved is bisected ...
inline constexpr int kSlowIterations = 3;
/// ... and from then on once that happened this often (a jump of f: the secant crawls)
inline constexpr int kSlowTimes = 10;

/// NumPy's sign (NaN for NaN) and maximum (NaN if either is).
inline double np_sign(double x) noexcept {
  if (std::isnan(x)) return x;
  return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}
inline double np_max(double a, double b) noexcept {
  if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<double>::quiet_NaN();
  return a > b ? a : b;
}
inline double np_min(double a, double b) noexcept {
  if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<double>::quiet_NaN();
  return a < b ? a : b;
}

}  // namespace roots

/// The root of f in [a, b] (fa · fb < 0; fa, fb may be one-sided limits: f is
/// evaluated only strictly inside), within xtol of a sign change. Secant steps, with
/// bisection where a step would leave the bracket, where the bracket has not halved in
/// kSlowIterations iterations, and for good after kSlowTimes such times, at a pole
/// (|f| above both ends' values) or an infinite end value. Throws IntegrationFailure
/// when the bracket is still open after max_iter iterations.
template <class F>
double illinois(F&& f, double a, double b, double fa, double fb, double xtol,
                int max_iter = 200) {
  using roots::np_max;
  using roots::np_sign;
  bool nudged = false, bisect = false;
  int slow_count = 0;
  double fa_full = fa;
  double widths[roots::kSlowIterations + 1];
  int n_widths = 1;
  widths[0] = std::fabs(b - a);
  for (int it = 0; it < max_iter; ++it) {
    if (!(std::fabs(b - a) > xtol && fb != 0.0)) break;
    double c = b - fb * (b - a) / (fb - fa);
    const double lo = a < b ? a : b, hi = a < b ? b : a;
    const bool inside = std::isfinite(c) && c > lo && c < hi;
    const bool near_b = std::fabs(c - b) < 0.5 * xtol && !nudged;
    const bool near_a = std::fabs(c - a) < 0.5 * xtol && !nudged && !near_b;
    bool slow = n_widths > roots::kSlowIterations && std::fabs(b - a) > 0.5 * widths[0];
    slow_count += slow ? 1 : 0;
    bisect = bisect || slow_count >= roots::kSlowTimes ||
             !(std::isfinite(fa) && std::isfinite(fb));
    slow = slow || bisect;
    c = inside && !slow ? c : 0.5 * (a + b);
    if (near_b && !slow) c = b + 0.9 * xtol * np_sign(a - b);
    if (near_a && !slow) c = a + 0.9 * xtol * np_sign(b - a);
    nudged = (near_a || near_b) && !slow;
    if (slow) {
      for (int w = 0; w < n_widths; ++w) widths[w] = std::fabs(b - a);
    }
    const double fc = f(c);
    // larger than at both ends (the unhalved values): a pole of f, no root
    if (std::fabs(fc) > np_max(std::fabs(fa_full), std::fabs(fb))) bisect = true;
    const bool same = np_sign(fc) == np_sign(fb);
    if (same) {
      fa = 0.5 * fa;
    } else {
      a = b;
      fa = fb;
      fa_full = fb;
    }
    b = c;
    fb = fc;
    if (n_widths == roots::kSlowIterations + 1) {  // keep the newest kSlowIterations + 1
      for (int w = 0; w + 1 < n_widths; ++w) widths[w] = widths[w + 1];
      widths[n_widths - 1] = std::fabs(b - a);
    } else {
      widths[n_widths++] = std::fabs(b - a);
    }
  }
  if (std::fabs(b - a) > xtol && fb != 0.0) {
    char msg[160];
    std::snprintf(msg, sizeof msg, "root finding: bracket [%.15g, %.15g] still open after %d "
                  "iterations", a < b ? a : b, a < b ? b : a, max_iter);
    throw IntegrationFailure(msg);
  }
  return b;
}

}  // namespace kinoreach
