// The one-sided slope of the boundary curves C_u and C_l of X (what condition (21)
// needs of them), as kinoreach.xset.closed_form.ClosedForm.boundary_with_slope and
// table_slopes compute it on a certified cache: C = sqrt of the envelope of the
// candidate columns (columns.hpp); the candidates tied at it (TIE_RTOL) give their
// slopes, exact for the torque pairs (d(−α/β)/ds from the derivatives of the cache),
// one-sided differences for the joint velocity columns; the envelope's right slope is
// the smallest of the tied ones on C_u (the largest on C_l; swapped for the left slope);
// where tied slopes differ (a kink), the one of the candidate active just beside s, or
// a one-sided difference of the envelope itself.
#pragma once

#include <cstddef>
#include <vector>

#include "kinoreach/condition.hpp"

namespace kinoreach {

/// Scratch space of boundary_slope.
struct SlopeWork {
  explicit SlopeWork(const SetColumns& c);
  ConditionWork cw;           // the point at s, its rows' slopes
  SetColumns::Work next;      // points at s + h, s + 2 h
  std::vector<double> up, lo, up1, lo1, up2, lo2, c0, slope, roots;
  std::vector<unsigned char> used;
};

/// (C, one-sided dC/ds) of C_u (`upper`) or C_l at s, the cache's panel on the side
/// `direction` of a panel boundary (the right slope for Side::right). Points s + h and
/// s + 2 h (h = ±SLOPE_STEP) must lie in the cache's range.
void boundary_slope(const SetColumns& c, SlopeWork& work, bool upper, double s,
                    Side direction, double& value, double& slope) noexcept;

/// S of condition (21) at (s, C(s)) on V^u (`upper`) or V^l, C and its one-sided slope
/// m from boundary_slope: D(s, C) − m C on V^u, m C − A(s, C) on V^l, −inf where C is
/// not finite (kinoreach.reachavoid.condition.condition_s).
double condition_s(const SetColumns& c, SlopeWork& work, bool upper, double s,
                   Side direction) noexcept;

/// S with a curve Γ(s) = x2 of slope m in place of C at s (the cache's panel right of a
/// panel boundary): D(s, x2) − m x2 on V^u, m x2 − A(s, x2) on V^l, −inf where x2 is
/// not finite.
double condition_with(const SetColumns& c, ClosedFormSet::Point& p, bool upper, double s,
                      double x2, double m) noexcept;

}  // namespace kinoreach
