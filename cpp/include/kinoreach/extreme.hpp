// The backward extreme trajectory T_b(x0, λ) (eqs. (12)-(14)) of a problem with constant
// limits, in one call: the semantics of kinoreach.flow.backward.integrate_backward.
//
// State y = ṡ², s decreasing from s0: dy/ds = 2u, u = D + λ(A − D) (10), D = max_i D_i
// (3), A = min_i A_i (2). u has kinks where another row takes over, so the trajectory is
// integrated with the active rows (kD, kA) frozen (a smooth right-hand side; with constant
// limits a linear equation y' = a(s) y + b(s)) and restarted at each switch of the active
// rows, located on the dense output; the rows are those attaining D and A just left of the
// switch (the probe of MODE_PROBE_STEPS). A step never crosses a panel of the dynamics
// cache (the panels end at every knot of the path, where q''' jumps), so each step's
// right-hand side is one panel's polynomials.
//
// The trajectory ends where it leaves X: y above C_u² ("upper") or below C_l² ("lower"),
// located by Brent's method on the dense output to ~1e-14 in s, at s = 0 ("start") or at
// s_stop > 0 ("stop"). Exits and switches are looked for, in each step, at its end, at
// three interior points, at the points of the problem's boundary table ("grid"), at the
// caller's tangent points and at the zeros of each row group's inertia (M_i, or q'_i of the
// acceleration rows), where C_u dips (the row's constraint acts on the state alone): a
// feature of X narrower than a step is not stepped over. A start on V^u or V^l with the
// flow pointing out of X ends there at once (condition (21), S < 0).
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "kinoreach/closed_form.hpp"
#include "kinoreach/dopri.hpp"

namespace kinoreach {

/// Where a trajectory ends (ExtremeTrajectory.end).
enum class End { upper, lower, start, stop };

/// The backward trajectory's options: the integrator's tolerances, a budget of steps and
/// of switches of the active rows (IntegrationFailure beyond them).
struct ExtremeOptions {
  dopri::Tolerances tol;
  std::size_t max_steps = 200000;
  std::size_t max_segments = 10000;
  /// the poll is called every this many steps (the binding checks for Ctrl-C there)
  std::size_t poll_every = 512;
};

/// The trajectory: its step points from s0 down to s_end and the dense output of each
/// step (DenseStep's fields, F 7 per step, step i spans [s[i+1], s[i]]).
struct Extreme {
  End end = End::start;
  double s_end = 0.0, y_end = 0.0;
  std::vector<double> s, y, dy;  // step points, y = ṡ² and dy/ds = 2u there
  std::vector<double> s_old, h, y_old, F;
  std::size_t n_rhs = 0, n_segments = 0;
};

/// T_b((s0, sd0), λ) until it leaves X or reaches s_stop (0 <= s_stop < s0 <= 1, inside
/// the cache's range). `grid` (ascending) and `tangents`: points where X is checked
/// besides the integrator's (the boundary table's, and the roots of S and kinks of
/// Definition 5 the caller knows). `poll` is called every few hundred steps (it may throw
/// Interrupted). Throws InvalidInput for a bad argument (fields "s0", "sd0", "lam",
/// "s_stop", "options.*", "grid", "tangents") and IntegrationFailure where the trajectory
/// stalls (Stalled) or exceeds its budget.
Extreme backward_extreme(const ClosedFormSet& x, double s0, double sd0, double lam,
                         double s_stop, const ExtremeOptions& options,
                         const std::vector<double>& grid, const std::vector<double>& tangents,
                         const std::function<void()>& poll);

/// The same, with C_l² and C_u² at the grid's points given (the boundary table's
/// envelopes, each empty or one value per grid point): a grid point then costs the dense
/// output and the switch check, not the envelope of eq. (7). Fields "grid_lo_sq" and
/// "grid_up_sq" for a bad size or a NaN.
Extreme backward_extreme(const ClosedFormSet& x, double s0, double sd0, double lam,
                         double s_stop, const ExtremeOptions& options,
                         const std::vector<double>& grid, const std::vector<double>& grid_lo_sq,
                         const std::vector<double>& grid_up_sq,
                         const std::vector<double>& tangents,
                         const std::function<void()>& poll);

}  // namespace kinoreach
