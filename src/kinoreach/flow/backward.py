"""Extreme trajectories of the path dynamics (eqs. (10)–(14)).

The forward system (11) is ẋ1 = x2, ẋ2 = u(x, λ) with u = D + λ(A − D) (10); the
backward system (12) is its time reversal (docs/paper_map.md, typo 4). Both are
integrated with the path coordinate s as the independent variable and y = ṡ² as the
state (docs/paper_map.md, departure 1):

    dy/ds = 2 u(s, √y).

Because ṡ > 0 in the interior of X the orbits are the same curves as those of (11)
and (12) in time, but they do not stall as ṡ → 0 (the lower boundary C_l = 0 is
crossed transversally; with constant torque limits u is affine in y and is continued
below y = 0, so the crossing step is smooth), and a boundary of R_ε becomes a
function of s with dense output. The integrator is adaptive (DOP853 by default) and
boundary hits are located exactly by event root finding on the dense output; time
along a trajectory, where needed, is recovered as t = ∫ ds / ṡ.

u is only piecewise smooth: D = max_i D_i and A = min_i A_i have kinks where the
active joint changes, and an adaptive step across a kink shrinks to ~1e-6 of s at
rtol = 1e-10. A trajectory is therefore integrated in segments with the active joints
frozen (each segment's right-hand side is smooth) and restarted where an event finds
that another joint takes over; the segments' dense outputs are joined into one.
With constant limits and a converged dynamics cache a frozen segment is a linear
equation in y and is integrated exactly per cache panel instead
(:mod:`kinoreach.flow._exact`); the adaptive integrator is kept for the unfrozen max/min
formula, other limits, and the stretches next to a zero-inertia point that the exact
integration hands back.

:func:`integrate_backward` is also the seam to the compiled engine
(:mod:`kinoreach.engine.extreme`, the same trajectory integrated in C++): which of the
two runs is chosen once, at its top, by ``options.engine``; the NumPy code of this
module is the reference.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..engine import extreme as native
from ..errors import IntegrationError, InvalidInputError
from ..tolerances import MODE_TIE_RTOL
from ..xset.blend import blend
from ..xset.problem import Problem, Side
from . import _exact as frozen
from ._exact import switch_margin
from .extreme import EndReason, ExtremeTrajectory
from .options import IntegrationOptions

if TYPE_CHECKING:  # scipy.integrate is imported where it is used (start-up time)
    from scipy.integrate import OdeSolution

Array = NDArray[np.float64]

#: most restarts of one trajectory at switches of the active joint
MAX_SEGMENTS = 10000

#: relative steps (times max(1, |s|)) by which :func:`_mode` probes left of a segment
#: start, smallest first: the first that separates the two leading joints is used
MODE_PROBE_STEPS = (1e-12, 1e-11, 1e-10, 1e-9, 1e-8)


def _argmax(v: list[float]) -> int:
    return max(range(len(v)), key=v.__getitem__)


def _argmin(v: list[float]) -> int:
    return min(range(len(v)), key=v.__getitem__)


def _mode(problem: Problem, lam: float, s: float, y: float) -> tuple[int, int]:
    """The joints attaining D = max D_i and A = min A_i just left of (s, y), where the
    backward trajectory goes next (at a switch two joints are tied at (s, y)).

    The probe goes left by the smallest of :data:`MODE_PROBE_STEPS` that separates the
    leading candidates beyond rounding (:data:`MODE_TIE_RTOL`), not by a fixed step: a
    step can jump over a whole stretch of another joint. Next to a zero-inertia point
    s* of joint i (M_i(s*) = 0; on a near-stop of a planner path q' ≈ 0, so M_i' ≈ C_i
    and D_i ≈ (τ − C_i y)/(C_i (s − s*)) sweeps decades per 1e-8 of s) a fixed probe
    can land where joint i leads only within less than the probe of s*, freeze a D_i
    decades larger than the true D at s*, and make the first step underflow (issue #10,
    item 6).
    """
    D, A = problem.xset.accel_candidates_point(s, y)
    u = blend(lam, max(D), min(A))
    for rel in MODE_PROBE_STEPS:
        delta = rel * max(1.0, abs(s))
        D, A = problem.xset.accel_candidates_point(s - delta, y - delta * 2.0 * u)
        if _separated(D, lam < 1.0, -1.0) and _separated(A, lam > 0.0, 1.0):
            break
    return _argmax(D), _argmin(A)


def _separated(v: list[float], used: bool, sign: float) -> bool:
    """Whether the best two of ``v`` (the largest for ``sign = -1``, the smallest for
    ``sign = 1``) differ by more than :data:`MODE_TIE_RTOL` of their size; an unused
    bound, a single joint or an infinite leader count as separated."""
    if not used or len(v) < 2:
        return True
    a, b = sorted(v, key=lambda x: sign * x)[:2]
    if not (math.isfinite(a) and math.isfinite(b)):
        return a != b
    return abs(b - a) > MODE_TIE_RTOL * (abs(a) + abs(b))


def _segment(problem: Problem, lam: float, mode: tuple[int, int] | None):
    """Right-hand side dy/ds = 2u(s, y) (10) and the switch event of one segment.

    With ``mode = (kD, kA)`` the segment uses D = D_kD and A = A_kA: each is smooth,
    so the integrator keeps large steps up to a switch of the active joint (where the
    true u only has a kink), which the switch event locates and where the caller
    restarts with the new mode. ``mode=None`` uses max D_i and min A_i throughout.
    """
    last: list = [None, None, None]

    def candidates(s: float, y: float) -> tuple[list[float], list[float]]:
        if last[0] != s or last[1] != y:
            last[:] = [s, y, problem.xset.accel_candidates_point(s, y)]
        return last[2]

    def frozen(s: float, y: float) -> float:
        assert mode is not None
        d = a = math.nan
        if lam < 1.0:
            d = problem.xset.joint_accel_point(s, y, mode[0])[0]
        if lam > 0.0:
            a = problem.xset.joint_accel_point(s, y, mode[1])[1]
        return blend(lam, d, a)

    def fun(s: float, yv: Array) -> Array:
        y = float(yv[0])
        u = frozen(s, y) if mode is not None else math.nan
        if not math.isfinite(u):  # unfrozen, or a frozen joint lost its inertia here
            D, A = candidates(s, y)
            u = blend(lam, max(D), min(A))
        if not math.isfinite(u):
            raise IntegrationError(f"non-finite acceleration at s = {s:.9g}, sd^2 = {yv[0]:.6g}")
        return np.array([2.0 * u])

    def switch(s: float, yv: Array) -> float:
        """≥ 0 while the frozen joints are still the active ones (eqs. (2)–(3))."""
        assert mode is not None
        return switch_margin(candidates(s, float(yv[0])), lam, mode)

    switch.terminal = True  # type: ignore[attr-defined]
    switch.direction = -1.0  # type: ignore[attr-defined]
    return fun, switch


def _leaves_at_start(problem: Problem, lam: float, s: float, y: float) -> EndReason | None:
    """``"upper"``/``"lower"`` if (s, ṡ² = y) is on V^u/V^l and the backward flow
    leaves X there at once (going left, y falls slower than C_u² or faster than
    C_l²: S < 0 in condition (21), the forward flow enters X there), else None."""
    lo_sq, up_sq = (problem.xset.boundary_sq_point(side, s) for side in ("lower", "upper"))
    D, A = problem.xset.accel_candidates_point(s, y)
    u = blend(lam, max(D), min(A))
    if math.isfinite(up_sq) and y >= up_sq * (1.0 - 1e-12):
        _, c, m = problem.boundary_with_slope("upper", np.array([s]), "left")
        if u < c[0] * m[0]:
            return "upper"
    if y <= lo_sq * (1.0 + 1e-12) + 1e-300:
        _, c, m = problem.boundary_with_slope("lower", np.array([s]), "left")
        if u > c[0] * m[0]:
            return "lower"
    return None


def _on_grid(problem: Problem, sol: OdeSolution, s_lo: float, s_hi: float
             ) -> tuple[NDArray[np.intp], Array]:
    """Rows of the boundary table strictly inside (s_lo, s_hi), right to left, and the
    dense output y there: what the grid checks of one segment look at."""
    s = problem.table().sample.s  # ascending: the rows in (s_lo, s_hi) are a run
    idx = np.arange(np.searchsorted(s, s_lo, "right"), np.searchsorted(s, s_hi, "left"))[::-1]
    return idx, (sol(s[idx])[0] if idx.size else np.empty(0))


def _frozen_violation(problem: Problem, lam: float, mode: tuple[int, int],
                      sol: OdeSolution, s_hi: float, on_grid: tuple[NDArray[np.intp], Array],
                      switch) -> float | None:
    """First s, going left from ``s_hi``, where the frozen joints of a segment are not
    the active ones, looked for at the table rows ``on_grid`` (see :func:`_on_grid`).

    The switch event is tested only at the integrator's steps, so another joint can
    take over and hand back inside one step (next to a zero-inertia point D_i rises
    from −inf within a fraction of a step). Returns the switch, refined by Brent's
    method on the dense output, or None if the frozen joints are active at every
    grid point.
    """
    smp = problem.table().sample
    idx, y = on_grid
    if not idx.size:
        return None
    # idx is a descending run of rows: evaluate on the (ascending) view, then reverse
    view = smp.take(slice(int(idx[-1]), int(idx[0]) + 1))
    D, A = problem.accel_candidates_at(view, np.sqrt(np.maximum(y[::-1], 0.0)))  # all rows
    bad = frozen.lost_active(D[::-1], A[::-1], lam, mode)
    if not bad.any():
        return None
    return _refine_first(lambda s: switch(s, sol(s)), smp.s[idx], bad, s_hi)


def _frozen_violation_at_end(problem: Problem, mode: tuple[int, int], sol: OdeSolution,
                             s_end: float, s_right: float, switch) -> float | None:
    """The switch of :func:`_frozen_violation` between ``s_end``, where the segment
    ends, and ``s_right``, the nearest point right of it checked already, or None if
    the frozen joints are still active at ``s_end``. A step cut short by an exit event
    (or a grid exit) ends where the switch event was never evaluated, so a joint that
    took over inside that last step is seen only here."""
    y = float(sol(s_end)[0])
    d = problem.xset.accel_candidates_point(s_end, y)[0][mode[0]]
    if switch(s_end, np.array([y])) >= -frozen.SWITCH_RTOL * (abs(d) if math.isfinite(d)
                                                              else 0.0):
        return None
    return _refine_first(lambda s: switch(s, sol(s)), np.array([s_end]), np.array([True]),
                         s_right)


def _refine_first(f: Callable[[float], float], s_desc: Array, bad: NDArray[np.bool_],
                  s_hi: float) -> float:
    """The first grid point flagged ``bad`` going left (``s_desc`` descending), refined:
    the root of ``f`` between it and its right neighbour (or ``s_hi``) by Brent's
    method, or that neighbour when ``f`` does not change sign there (the segment
    starts on the switch or boundary)."""
    k = int(np.argmax(bad))
    a, b = float(s_desc[k]), (s_hi if k == 0 else float(s_desc[k - 1]))
    fa, fb = f(a), f(b)
    if fa * fb < 0:
        from scipy.optimize import brentq  # here: scipy.optimize costs ~0.4 s of start-up
        return float(brentq(f, a, b, xtol=1e-14))
    return b


def _first_exit_on_grid(problem: Problem, sol: OdeSolution, s0: float, s_end: float,
                        end: str, on_grid: tuple[NDArray[np.intp], Array]) -> tuple[str, float]:
    """Check the dense output against X on the problem's boundary table.

    The integrator tests events only at its steps, so a boundary feature narrower
    than a step (a bump of a lower curve, a dip of an upper one) can be stepped over.
    Returns the first exit, going left from s0, found at the table rows ``on_grid``
    in (s_end, s0) (see :func:`_on_grid`) and refined by Brent's method, or the
    integrator's own end if the grid finds none before it.
    """
    grid, lo_sq, up_sq = problem.table().envelopes()
    idx, y = on_grid
    if not idx.size:
        return end, s_end
    g, up, lo = grid[idx], up_sq[idx], lo_sq[idx]
    tol = 1e-10 * np.maximum(np.where(np.isfinite(up), up, 1.0), 1.0)
    above = y > up + tol
    below = y < lo - tol
    bad = above | below
    if not bad.any():
        return end, s_end
    side: Side = "upper" if above[int(np.argmax(bad))] else "lower"
    return side, _refine_first(
        lambda s: float(sol(s)[0]) - problem.xset.boundary_sq_point(side, s), g, bad, s0)


def _singular_exit(problem: Problem, sol: OdeSolution, s0: float, s_end: float,
                   steps: Array, check_end: bool, tangents: Array | None = None
                   ) -> tuple[str, float] | None:
    """First exit from X, going left from ``s0``, at a zero-inertia point between the
    segment's steps or (``check_end``) at its end ``s_end``: the side and the s where
    the dense output y meets that boundary (Brent's method), or None.

    Where M_m(s*) = 0 the constraint of joint m acts on the state alone, so C_u (or C_l)
    has a V-shaped dip (bump) with its vertex at s*; on a near-stop of a planner path
    (‖q'‖ ~ 3e-4, M_m' ≈ C_m) its walls rise ~3e5 in ṡ² per unit s, so the dip is
    narrower than an integration step and than the boundary table's spacing, and
    neither the events nor :func:`_first_exit_on_grid` see it (issue #10, item 6). The
    integrator's steps bracket each sign change of some M_m; the state is checked at
    its root s* (the vertex) and at ``s_end``, where a switch of the active joint into
    a dip is found; and at the ``tangents`` inside the segment (see
    :func:`integrate_backward`).
    """
    pts = np.unique(np.concatenate([steps[(steps > s_end) & (steps < s0)], [s_end, s0]]))[::-1]
    checks: list[tuple[float, float]] = []  # (point to check, an inside point right of it)
    if pts.size >= 2:
        M = problem.xset.inertia(pts)
        k_idx, m_idx = np.nonzero(M[:-1] * M[1:] < 0.0)
        for k, m in zip(k_idx.tolist(), m_idx.tolist()):
            a, b = float(pts[k + 1]), float(pts[k])
            from scipy.optimize import brentq  # here: scipy.optimize costs ~0.4 s of start-up
            root = brentq(problem.xset.inertia_point, a, b, args=(m,), xtol=1e-14)
            checks.append((root, b))
    if check_end:
        checks.append((s_end, s0))
    if tangents is not None:  # a crossing of V and back contains one (see integrate_backward)
        inner = tangents[(tangents > s_end) & (tangents < s0)]
        inner = inner[::-1]
        right = np.concatenate([[s0], inner[:-1]])
        checks += list(zip(inner.tolist(), right.tolist()))
    for s_chk, s_right in sorted(checks, key=lambda c: -c[0]):
        y = float(sol(s_chk)[0])
        sides: tuple[Side, Side] = ("upper", "lower")
        for side in sides:
            bound = problem.xset.boundary_sq_point(side, s_chk)
            tol = 1e-10 * max(bound if math.isfinite(bound) else 1.0, 1.0)
            out = y > bound + tol if side == "upper" else y < bound - tol
            if out:
                def f(s: float, side: Side = side) -> float:
                    return float(sol(s)[0]) - problem.xset.boundary_sq_point(side, s)
                return side, _refine_first(f, np.array([s_chk]), np.array([True]), s_right)
    return None


def _stall_message(problem: Problem, s0: float, s_seg: float, s: float, y: float) -> str:
    """The message of a trajectory whose step size underflowed at (s, ṡ² = y): where,
    and the joint of least inertia there (the usual cause: a zero-inertia point)."""
    M = problem.xset.sample_point(s).M[0]
    m = int(np.argmin(np.abs(M)))
    return (f"s0: the extreme trajectory from s = {s0:.9g} stalled at s = {s:.12g}, "
            f"sd = {math.sqrt(max(y, 0.0)):.9g} (segment from s = {s_seg:.9g}): the path "
            f"dynamics are singular there (|M_{m}| = {abs(M[m]):.3g}, max |M_i| = "
            f"{np.abs(M).max():.3g}); please report this path")


def _knots_between(problem: Problem, s_lo: float, s_hi: float) -> list[float]:
    """Breakpoints of the path (spline knots) in (s_lo, s_hi), ascending. The path
    dynamics are less smooth there (q''' jumps), so a step across one is rejected
    and shrunk by the error control: a segment ends at each one and the next starts
    there instead."""
    b = np.asarray(problem.path.breakpoints(), dtype=float)
    return np.sort(b[(b > s_lo) & (b < s_hi)]).tolist()


def _boundary_events(problem: Problem) -> tuple[Callable[[float, Array], float], ...]:
    """The terminal events of a segment meeting V^u (y rising through C_u²) and V^l
    (y falling through C_l²), going left."""
    def hit_upper(s: float, y: Array) -> float:
        return float(y[0] - problem.xset.boundary_sq_point("upper", s))

    def hit_lower(s: float, y: Array) -> float:
        return float(y[0] - problem.xset.boundary_sq_point("lower", s))

    hit_upper.terminal = True  # type: ignore[attr-defined]
    hit_upper.direction = 1.0  # type: ignore[attr-defined]
    hit_lower.terminal = True  # type: ignore[attr-defined]
    hit_lower.direction = -1.0  # type: ignore[attr-defined]
    return hit_upper, hit_lower


def _leaving_trajectory(problem: Problem, lam: float, s0: float, sd0: float, y0: float,
                        leaving: EndReason, options: IntegrationOptions) -> ExtremeTrajectory:
    """The trajectory of a start on V^u or V^l where the flow points out of X: it ends
    where it starts, with a dense output 1e-9 (relative) long for its callers."""
    from scipy.integrate import solve_ivp

    s_cur = float(s0)
    span = 1e-9 * max(1.0, abs(s_cur))
    sol = solve_ivp(_segment(problem, lam, None)[0], (s_cur, s_cur - span), [y0],
                    method=options.method, rtol=options.rtol, atol=options.atol,
                    dense_output=True)
    return ExtremeTrajectory(lam=lam, s_start=s0, s_end=s0, sd_start=sd0, sd_end=sd0,
                             end=leaving, solution=sol.sol, s_steps=np.array([s_cur]))


def _adaptive(fun, events, s_cur: float, s_to: float, y_cur: float,
              options: IntegrationOptions, first_step: float | None):
    """One segment by the adaptive integrator of ``options``, with dense output."""
    from scipy.integrate import solve_ivp

    return solve_ivp(fun, (s_cur, s_to), [y_cur], method=options.method, rtol=options.rtol,
                     atol=options.atol, max_step=options.max_step, events=events,
                     dense_output=True, first_step=first_step)


def _end_at_stop(s_stop: float) -> str:
    """The end reason of a trajectory that reaches ``s_stop``: ``"start"`` at s = 0."""
    return "start" if s_stop <= 0.0 else "stop"


def _integrator_reason(sol, fast: bool, s_to: float, s_stop: float) -> str:
    """Why the integrator stopped a segment at ``sol.t[-1]``: a knot at ``s_to``, the
    end, an event (upper, lower, switch) or, for the exact integrator, a hand-back."""
    if sol.status == 1:
        return next(r for r, te in zip(("upper", "lower", "switch"), sol.t_events) if te.size)
    if fast and float(sol.t[-1]) > s_to:  # handed back before s_to
        return "handback"
    return "knot" if s_to > s_stop else _end_at_stop(s_stop)


def _switch_on_grid(problem: Problem, lam: float, mode: tuple[int, int], sol,
                    s_cur: float, on_grid: tuple[NDArray[np.intp], Array], switch,
                    reason: str, s_seg: float) -> tuple[str, float]:
    """``(reason, s_seg)``, or a switch of the active joints the events missed: at the
    grid rows of the segment right of ``s_seg``, else at the end ``s_seg`` itself."""
    s_v = _frozen_violation(problem, lam, mode, sol.sol, s_cur, on_grid, switch)
    if s_v is not None and s_v > s_seg:
        return "switch", s_v
    g_s = problem.table().sample.s[on_grid[0]]
    s_v = _frozen_violation_at_end(problem, mode, sol.sol, s_seg,
                                   float(g_s[g_s > s_seg].min(initial=s_cur)), switch)
    return ("switch", s_v) if s_v is not None else (reason, s_seg)


def _segment_end(problem: Problem, lam: float, mode: tuple[int, int] | None, sol,
                 fast: bool, s_cur: float, s_to: float, s_stop: float, switch,
                 tangents: Array | None) -> tuple[str, float]:
    """Where and why one segment from ``s_cur`` ends: the integrator's end, unless the
    grid checks find an exit from X, a switch of the frozen joints or a dip at a
    zero-inertia point before it (a switch at ``s_stop`` is the end)."""
    s_last = float(sol.sol.ts[-1])
    on_grid = _on_grid(problem, sol.sol, s_last, s_cur)
    reason, s_seg = _first_exit_on_grid(problem, sol.sol, s_cur, s_last,
                                        _integrator_reason(sol, fast, s_to, s_stop), on_grid)
    if mode is not None:
        reason, s_seg = _switch_on_grid(problem, lam, mode, sol, s_cur, on_grid, switch,
                                        reason, s_seg)
    # a dip of C_u at a zero-inertia point stepped over, or a switch into one
    exit_ = _singular_exit(problem, sol.sol, s_cur, s_seg,
                           sol.nodes if fast else np.asarray(sol.t, float),
                           check_end=reason not in ("upper", "lower"), tangents=tangents)
    if exit_ is not None:
        reason, s_seg = exit_
    if reason == "switch" and s_seg <= s_stop:  # a switch at the end is no switch
        reason = _end_at_stop(s_stop)
    return reason, s_seg


def _kept(sol, reason: str, s_seg: float) -> tuple[Array, list, Array]:
    """The segment's interpolant ends, interpolants and steps, cut at ``s_seg`` where
    it ends at a switch found after the integrator passed it."""
    seg_ts, seg_interp, seg_t = sol.sol.ts, sol.sol.interpolants, sol.t
    if reason == "switch":
        keep = int(np.sum(seg_ts > s_seg))
        seg_ts, seg_interp = np.append(seg_ts[:keep], s_seg), seg_interp[:keep]
        seg_t = np.append(seg_t[seg_t > s_seg], s_seg)
    return seg_ts, seg_interp, seg_t


def _segment_target(fast: bool, knots: list[float], s_stop: float, slow: bool,
                    resume: float) -> float:
    """Where the next segment is integrated to: a knot of the path ends an adaptive
    segment (the exact one runs through it: its sub-panels are the cache's, which end
    at every knot), and adaptive steps after a hand-back stop where the exact
    integrator may try again."""
    s_to = s_stop if fast or not knots else knots[-1]
    if slow and resume > s_to:
        s_to = resume
    return s_to


def _native_trajectory(problem: Problem, s0: float, sd0: float, lam: float, s_stop: float,
                       options: IntegrationOptions, tangents: Array | None
                       ) -> ExtremeTrajectory | None:
    """T_b by the compiled engine as ``options.engine`` asks, or None where the reference
    is to integrate it: ``"python"``, or ``"auto"`` on a documented limit of the compiled
    engine (:func:`kinoreach.engine.extreme.refusal`; a step size that underflows, which
    the reference's exact frozen segments can pass). Every other native failure is
    raised, never hidden by a second attempt."""
    if options.engine == "python":
        return None
    why = native.refusal(problem, s0, s_stop, options.method)
    if why is not None:
        if options.engine == "native":
            raise InvalidInputError(f"options.engine: 'native' cannot integrate from s0 = "
                                    f"{s0!r}: {why}", field="options.engine")
        return None
    try:
        r = native.backward_extreme(problem, s0, sd0, lam, s_stop, options, tangents)
    except native.NativeStalled:
        if options.engine == "native":
            raise
        return None
    return ExtremeTrajectory(**r.fields())


def integrate_backward(problem: Problem, s0: float, sd0: float, lam: float,
                       s_stop: float = 0.0,
                       options: IntegrationOptions = IntegrationOptions(),
                       tangents: Array | None = None) -> ExtremeTrajectory:
    """Integrate T_b((s0, sd0), λ) towards smaller s until it leaves X or s = s_stop.

    The trajectory ends where it first meets V^u (ṡ = C_u(s)) or V^l (ṡ = C_l(s))
    from inside X, located by root finding on the integrator's dense output.
    ``tangents`` (sorted s-values: the roots of S and the kinks of Definition 5 on
    the boundary, the ends of its I_in / I_out) are checked exactly: where the
    trajectory (λ = 0 along V^u, λ = 1 along V^l) crosses that boundary and comes
    back, the flow's slope 2u and the boundary's d(C²)/ds swap order between the two
    crossings, so S of condition (21) changes sign (or C kinks) between them, however
    narrow the excursion (it can be narrower than the spacing of any check grid).

    ``options.engine`` chooses the integrator (:class:`IntegrationOptions`): the
    compiled one returns the same trajectory to the integration tolerance (its dense
    output is DOP853's, called as an :class:`scipy.integrate.OdeSolution` is).
    """
    if not s0 > s_stop:
        raise IntegrationError(f"backward trajectory needs s0 > s_stop, got {s0} <= {s_stop}")
    if not (math.isfinite(sd0) and sd0 >= 0.0):
        raise InvalidInputError(f"sd0: expected a finite path velocity >= 0, got {sd0}")
    fast_path = _native_trajectory(problem, s0, sd0, lam, s_stop, options, tangents)
    if fast_path is not None:
        return fast_path
    from scipy.integrate import OdeSolution  # the reference's only (start-up time)

    s_cur, y_cur = float(s0), float(sd0) * float(sd0)
    leaving = _leaves_at_start(problem, lam, s_cur, y_cur)
    if leaving is not None:  # on V^u or V^l with the flow pointing out of X
        return _leaving_trajectory(problem, lam, s0, sd0, y_cur, leaving, options)
    hits = _boundary_events(problem)
    ts: list[float] = [float(s0)]
    interpolants: list = []
    steps: list[Array] = [np.array([float(s0)])]
    mode: tuple[int, int] | None = _mode(problem, lam, s_cur, y_cur)
    knots = _knots_between(problem, s_stop, s_cur)
    first: float | None = None  # after a knot: the last full step of the segment before
    exact = frozen.applies(problem)
    slow = False  # after a hand-back of the exact integrator: adaptive steps to a knot
    resume = math.nan  # ... or to where the exact one may try again
    sol: Any  # a solve_ivp result or a FrozenSegment, which has the fields used here
    for _ in range(MAX_SEGMENTS):
        while knots and knots[-1] >= s_cur:
            knots.pop()
        fun, switch = _segment(problem, lam, mode)
        fast = exact and mode is not None and not slow
        s_to = _segment_target(fast, knots, s_stop, slow, resume)
        if fast:
            assert mode is not None
            sol = frozen.integrate_frozen(problem, lam, mode, s_cur, s_to, y_cur, options.rtol)
            if sol.t.size < 2:  # not resolved at the start: adaptive steps from here
                slow, resume = True, sol.resume
                continue
        else:
            sol = _adaptive(fun, hits if mode is None else (*hits, switch), s_cur, s_to, y_cur,
                            options, None if first is None else min(first, s_cur - s_to))
            slow = False
        first = None
        if sol.status < 0 and mode is not None:  # a frozen joint that is not the active
            mode = None                          # one: retry with max D_i / min A_i
            fun, switch = _segment(problem, lam, mode)
            sol = _adaptive(fun, hits, s_cur, s_to, y_cur, options, None)
        if sol.status < 0:
            raise IntegrationError(_stall_message(problem, s0, s_cur, float(sol.t[-1]),
                                                  float(sol.y[0, -1])))
        reason, s_seg = _segment_end(problem, lam, mode, sol, fast, s_cur, s_to, s_stop,
                                     switch, tangents)
        seg_ts, seg_interp, seg_t = _kept(sol, reason, s_seg)
        ts += seg_ts[1:].tolist()
        interpolants += seg_interp
        steps.append(np.asarray(seg_t[1:], dtype=float))
        if reason == "knot":  # the same joints on, from the knot
            if sol.t.size >= 3:
                first = float(sol.t[-3] - sol.t[-2])
            s_cur, y_cur = s_to, float(sol.y[0, -1])
            continue
        if reason == "handback":  # the same joints on, adaptive steps from there
            s_cur, y_cur, slow, resume = float(seg_t[-1]), float(sol.y[0, -1]), True, sol.resume
            continue
        if reason != "switch":
            break
        y_sw = float(sol.sol(s_seg)[0])
        # a switch without progress (a tangency, or a tie rounding cannot separate):
        # finish with the max/min formula, whose only cost is smaller steps
        mode = _mode(problem, lam, s_seg, y_sw) if s_seg < s_cur - 1e-12 else None
        s_cur, y_cur = s_seg, y_sw
    else:
        raise IntegrationError(f"integration from s = {s0:.9g}: more than {MAX_SEGMENTS} "
                               "switches of the active joint")
    solution = OdeSolution(np.array(ts), interpolants)
    end: EndReason = reason  # type: ignore[assignment]
    y_end = float(solution(s_seg)[0])
    return ExtremeTrajectory(lam=lam, s_start=s0, s_end=s_seg, sd_start=sd0,
                             sd_end=float(np.sqrt(max(y_end, 0.0))), end=end,
                             solution=solution, s_steps=np.concatenate(steps))
