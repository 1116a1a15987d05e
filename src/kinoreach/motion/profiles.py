"""Trajectories through a reach-avoid set: the fastest one (:func:`fastest`), one of a
given duration (:func:`trajectory`), the range of durations (:func:`duration_range`)
and the check of a result against the set (:func:`verify`).

A trajectory along the path is a profile ṡ(s) on [s0, c] (phase plane) that is
turned into time by t(s) = ∫ ds / ṡ. Profiles are built from arcs in s: forward
extreme trajectories (λ = 1 or λ = 0 of eq. (10), integrated in s with y = ṡ² as
the state: by scipy's DOP853 on floats, :mod:`kinoreach.motion._dop853`, with (D, A)
and C² one point at a time from :mod:`kinoreach.motion._point`; by
:func:`kinoreach.flow.forward.integrate_forward` for other methods and for
``IntegrationOptions(engine="python")``), the pieces of Z_u / Z_l of the set
(:meth:`~kinoreach.ReachAvoidSet.pieces`) and stretches of V^u / V^l followed with
u = d(C²/2)/ds.

* :func:`fastest` - from x0 in R_ε, λ = 1 until Z_u is met, then along Z_u (its
  λ = 0 trajectories with u = D and the stretches of C_u where u = d(C_u²/2)/ds is
  admissible), λ = 1 again below every upward jump of Z_u (the ε offsets of
  Algorithm 2), into X_T.
* :func:`trajectory` - the blend y_α = y_L + α (y_F − y_L) of the slowest (λ = 0
  down to Z_l, then along Z_l) and the fastest profile, with α found by root finding
  on the duration. Torques τ = M u + C y + g are affine in (u, y) at each s, so a
  convex combination of two admissible profiles is admissible for constant torque
  limits and every limit that is an upper bound on y; it stays between Z_l and Z_u,
  i.e. in R_ε. Every result is checked (states in R_ε, torques within limits).
* :func:`kinoreach.time_optimal` (:mod:`kinoreach.plan.retime`, a later layer: it builds
  the set) - rest to rest (or between given speeds) in one call.

The set's methods :meth:`~kinoreach.ReachAvoidSet.fastest`,
:meth:`~kinoreach.ReachAvoidSet.trajectory` and
:meth:`~kinoreach.ReachAvoidSet.duration_range` call these functions. The result is a
:class:`~kinoreach.PathTrajectory`.

Times come from Gauss-Legendre quadrature of ∫ ds / ṡ between knots with the
substitution s = a + h (3w² − 2w³), which makes the ∫ ds / √(s − a) ends (ṡ → 0 at
rest) smooth in w.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.validation import as_scalar, as_vector
from ..errors import InfeasibleError, IntegrationError, InvalidInputError
from ..flow.extreme import ExtremeTrajectory
from ..flow.forward import Event, integrate_forward, terminal_event
from ..flow.options import IntegrationOptions
from ..tolerances import DURATION_RTOL, FOLLOW_RTOL, ON_BOUNDARY_RTOL, TRAJECTORY_TORQUE_RTOL
from ..xset.blend import blend
from ..xset.candidates import inward
from ..xset.problem import Problem
from ..xset.rows import row_name, row_values
from . import _dop853
from ._dop853 import DenseSteps, ScalarRun
from ._point import PointEval, point_eval
from .path_trajectory import PathTrajectory

if TYPE_CHECKING:
    from .view import SetView

__all__ = ["duration_range", "fastest", "trajectory", "verify"]

Array = NDArray[np.float64]
Side = Literal["upper", "lower"]

#: knots per unit of s of a profile (besides its arcs' ends and integrator steps)
KNOTS_PER_UNIT = 1000
#: knots halving the distance to each end of a profile (see :func:`_knots`)
GRADING_LEVELS = 20
#: Gauss-Legendre points per knot interval of the time quadrature
GAUSS_POINTS = 8
_GL_W, _GL_WT = np.polynomial.legendre.leggauss(GAUSS_POINTS)
_GL_W = 0.5 * (_GL_W + 1.0)  # nodes on (0, 1)
_GL_WT = 0.5 * _GL_WT
#: s = a + h φ(w), φ(w) = 3w² − 2w³: dφ/dw vanishes like w at both ends
_PHI = 3.0 * _GL_W ** 2 - 2.0 * _GL_W ** 3
_DPHI = 6.0 * _GL_W * (1.0 - _GL_W) * _GL_WT
_MAX_ARCS = 100000


# =================================================================== profiles in s
@dataclass(frozen=True)
class _Arc:
    """One smooth stretch [s_lo, s_hi] of a profile: y(s) = ṡ², u(s) = s̈ and the
    knots (integrator steps) to tabulate at."""

    s_lo: float
    s_hi: float
    kind: str
    y: Callable[[Array], Array] = field(repr=False)
    u: Callable[[Array], Array] = field(repr=False)
    knots: Array = field(repr=False, default_factory=lambda: np.empty(0))
    #: λ of a trajectory piece of Z_u / Z_l (None for other arcs)
    lam: float | None = None
    #: δ of a stretch of V^u / V^l followed δ inside it (C_u − δ, C_l + δ)
    offset: float = 0.0
    #: y at one s (the sweeps' event functions), when cheaper than ``y`` on one point
    y_point: Callable[[float], float] | None = field(repr=False, default=None)

    def y_at(self, s: float) -> float:
        """y at one s."""
        if self.y_point is not None:
            return self.y_point(s)
        return float(self.y(np.array([s]))[0])


def _scipy_dense(sol) -> DenseSteps:
    """The dense output of a forward :func:`scipy.integrate.solve_ivp` run (DOP853's
    interpolants in an ascending :class:`scipy.integrate.OdeSolution`) as
    :class:`~kinoreach.motion._dop853.DenseSteps`: all points evaluated at once, with
    scipy's segment choice and arithmetic."""
    # a run of zero length has one constant interpolant (no steps): no dense output
    parts = [p for p in sol.interpolants if hasattr(p, "F")]
    if not parts:
        empty = np.empty(0)
        return DenseSteps(np.asarray(sol.ts, dtype=float), empty, empty, empty,
                          np.empty((0, 7)))
    return DenseSteps(np.asarray(sol.ts, dtype=float),
                      np.array([p.t_old for p in parts], dtype=float),
                      np.array([p.h for p in parts], dtype=float),
                      np.array([p.y_old[0] for p in parts], dtype=float),
                      np.array([p.F[::-1, 0] for p in parts], dtype=float))


def _ode_arc(problem: Problem, dense: DenseSteps, lam: float, s_lo: float, s_hi: float,
             steps: Array, kind: str) -> _Arc:

    def y(s: Array) -> Array:
        return dense(np.asarray(s, dtype=float).reshape(-1))

    def u(s: Array) -> Array:
        sd = np.sqrt(np.maximum(y(s), 0.0))
        D, A = problem.accel_bounds(s, sd)
        return blend(lam, D, A)

    return _Arc(s_lo, s_hi, kind, y, u, np.asarray(steps, float))


def _piece_arc(problem: Problem, piece: ExtremeTrajectory, s_lo: float, s_hi: float) -> _Arc:
    """A λ-trajectory piece of Z_u / Z_l run forward: u = D + λ(A − D) (10)."""
    lam = piece.lam
    solution = piece.solution

    def y_point(s: float) -> float:
        return float(np.asarray(solution(s)).reshape(-1)[0])

    def y(s: Array) -> Array:
        return np.atleast_2d(piece.solution(s))[0]

    def u(s: Array) -> Array:
        D, A = problem.accel_bounds(s, np.sqrt(np.maximum(y(s), 0.0)))
        return blend(lam, D, A)

    k = piece.knots()
    return _Arc(s_lo, s_hi, f"piece(lambda={lam:g})", y, u, k[(k > s_lo) & (k < s_hi)], lam,
                y_point=y_point)


def _boundary_arc(problem: Problem, side: Side, s_lo: float, s_hi: float,
                  offset: float = 0.0, points: PointEval | None = None) -> _Arc:
    """A stretch of V^u / V^l (or of the curve Γ = C ∓ δ inside it, ``offset`` δ)
    followed with u = Γ dΓ/ds = d(Γ²/2)/ds."""
    def c_sq(s: Array) -> Array:
        if points is None:
            return problem.boundary_sq(side, s)
        return points.boundary_sq_many(side, np.asarray(s, dtype=float))

    def y(s: Array) -> Array:
        if not offset:
            return np.maximum(c_sq(s), 0.0)
        return inward(np.sqrt(np.maximum(c_sq(s), 0.0)), side, offset) ** 2

    def slope_u(s: Array) -> Array:
        _, c, m = problem.boundary_with_slope(side, s, "right")
        return inward(c, side, offset) * m

    def u(s: Array) -> Array:
        rest = None
        if points is not None and side == "lower" and not offset:
            rest = points.lower_zero(np.asarray(s, dtype=float))
        if rest is None or not rest.any():
            return slope_u(s)
        out = np.zeros(np.shape(s))  # C_l = 0 there: u = C_l dC_l/ds = 0 (a finite slope)
        moving = ~rest
        if moving.any():
            out[moving] = slope_u(np.asarray(s, dtype=float)[moving])
        return out

    def y_point(s: float) -> float:
        assert points is not None
        c2 = max(points.boundary_sq(side, s), 0.0)
        return c2 if not offset else inward(math.sqrt(c2), side, offset) ** 2

    kind = f"boundary({side})" if not offset else f"boundary({side}, offset={offset:g})"
    return _Arc(s_lo, s_hi, kind, y, u, offset=offset,
                y_point=None if points is None else y_point)


@dataclass(frozen=True)
class _Profile:
    """ṡ(s) on [s0, c] as consecutive arcs."""

    arcs: tuple[_Arc, ...]

    @property
    def s0(self) -> float:
        return self.arcs[0].s_lo

    @property
    def s1(self) -> float:
        return self.arcs[-1].s_hi

    def ends(self) -> Array:
        return np.array([a.s_lo for a in self.arcs] + [self.s1])

    def knots(self) -> Array:
        return np.concatenate([self.ends()] + [a.knots for a in self.arcs])

    def arc_index(self, s: Array) -> NDArray[np.intp]:
        """The arc at each s (right-continuous; the last arc at s1)."""
        starts = np.array([a.s_lo for a in self.arcs])
        return np.clip(np.searchsorted(starts, s, "right") - 1, 0, len(self.arcs) - 1)

    def evaluate(self, s: Array, idx: NDArray[np.intp]) -> tuple[Array, Array]:
        """(y, u) at ``s`` on the arcs ``idx``."""
        y, u = np.empty(s.shape), np.empty(s.shape)
        for k, m in _groups(idx):
            arc = self.arcs[k]
            x = np.clip(s[m], arc.s_lo, arc.s_hi)
            y[m], u[m] = arc.y(x), arc.u(x)
        return y, u

    def evaluate_y(self, s: Array, idx: NDArray[np.intp]) -> Array:
        """y alone at ``s`` on the arcs ``idx`` (the time quadrature needs no u)."""
        y = np.empty(s.shape)
        for k, m in _groups(idx):
            arc = self.arcs[k]
            y[m] = arc.y(np.clip(s[m], arc.s_lo, arc.s_hi))
        return y


def _groups(idx: NDArray[np.intp]) -> list[tuple[int, NDArray[np.intp]]]:
    """The distinct values of ``idx`` with the positions holding each (one sort, not a
    boolean mask per value)."""
    order = np.argsort(idx, kind="stable")
    vals, starts = np.unique(idx[order], return_index=True)
    ends = np.append(starts[1:], order.size)
    return [(int(v), order[a:b]) for v, a, b in zip(vals, starts, ends)]


# =================================================================== forward sweeps
def _set_arcs(ras: SetView, side: Side, points: PointEval | None = None) -> list[_Arc]:
    """Z_u (``"upper"``) or Z_l as arcs left to right, clipped to [s_min, c] (``points``:
    how their stretches of V^u / V^l are evaluated at one s)."""
    problem = ras.problem
    out = []
    for p in ras.pieces(side):
        lo, hi = max(p.s_lo, ras.s_min), min(p.s_hi, ras.target.s)
        if hi - lo <= 1e-13:
            continue
        out.append(_piece_arc(problem, p, lo, hi) if isinstance(p, ExtremeTrajectory)
                   else _boundary_arc(problem, side, lo, hi, p.offset, points))
    out.sort(key=lambda a: a.s_lo)
    return out


def _follow_end(problem: Problem, side: Side, arc: _Arc, s: float) -> float:
    """How far V^u / V^l (or Γ = C ∓ δ, an offset stretch) can be followed from s along
    the stretch ``arc``: the first s where u = d(Γ²/2)/ds leaves [D, A] (eqs. (2)-(3)),
    refined by Brent's method."""
    def viol(x: Array) -> Array:
        smp, c, m = problem.boundary_with_slope(side, x, "right")
        c = inward(c, side, arc.offset)
        D, A = problem.accel_bounds_at(smp, c)
        u = c * m
        scale = np.maximum(np.maximum(np.abs(D), np.abs(A)), 1.0)
        return np.maximum(D - u, u - A) / scale - FOLLOW_RTOL

    n = max(int((arc.s_hi - s) * 2000), 2)
    # and the path's breakpoints: A kinks there (q''' jumps) and can dip below u on a
    # stretch around one narrower than the grid's step
    knots = np.asarray(problem.path.breakpoints(), dtype=float)
    grid = np.union1d(np.linspace(s, arc.s_hi, n + 1),
                      knots[(knots > s) & (knots < arc.s_hi)])
    v = viol(grid)
    bad = np.flatnonzero(v > 0)
    if not bad.size:
        return arc.s_hi
    k = int(bad[0])
    if k == 0:
        return s
    def f(x: float) -> float:
        return float(viol(np.array([x]))[0])

    from scipy.optimize import brentq  # here: scipy.optimize costs ~0.4 s of start-up
    return float(brentq(f, grid[k - 1], grid[k], xtol=1e-14))


def _sweep(ras: SetView, side: Side, x0: Array,
           options: IntegrationOptions) -> _Profile:
    """The extreme profile from x0 inside R_ε: with ``side="upper"`` λ = 1 below Z_u
    and along Z_u where it is met (the fastest); with ``"lower"`` λ = 0 above Z_l and
    along Z_l (the slowest).

    Where the free flight runs along a piece of the other boundary that is a
    trajectory of the same λ (e.g. the slowest profile from a state on a λ = 0 piece
    of Z_u), that piece is followed instead: the forward flow near zero-inertia
    points is unstable, and a second integration of the same orbit would drift out
    of R_ε.
    """
    problem = ras.problem
    c = ras.target.s
    other_side: Side = "lower" if side == "upper" else "upper"
    points = point_eval(problem, options.engine)
    own, other = _set_arcs(ras, side, points), _set_arcs(ras, other_side, points)
    lam = 1.0 if side == "upper" else 0.0
    sign = 1.0 if side == "upper" else -1.0  # + : above Z_u is out, − : below Z_l
    s, y = float(x0[0]), float(x0[1]) ** 2
    arcs: list[_Arc] = []

    upper = side == "upper"

    def accel(x: float, y: float) -> float:
        D, A = points.accel(x, float(y))
        u = A if upper else D  # (10) at λ = 1 or λ = 0: blend(lam, D, A) exactly
        if not math.isfinite(u):
            raise IntegrationError(f"non-finite acceleration at s = {x:.9g}, sd^2 = {y:.6g}")
        return u

    def follow(z: _Arc, end: float) -> tuple[float, float]:
        arcs.append(_Arc(s, end, z.kind, z.y, z.u, z.knots[(z.knots > s) & (z.knots < end)],
                         z.lam, z.offset, z.y_point))
        return end, float(z.y(np.array([end]))[0])

    for _ in range(_MAX_ARCS):
        if s >= c - 1e-13:
            break
        z, oz = _arc_at(own, s), _arc_at(other, s)
        zy, oy = z.y_at(s), oz.y_at(s)
        if sign * (y - zy) >= -ON_BOUNDARY_RTOL * max(zy, 1.0):  # on Z: follow it
            end = z.s_hi if z.lam is not None else _follow_end(problem, side, z, s)
            if end > s + 1e-13:  # a trajectory piece, or V^u / V^l where admissible
                s, y = follow(z, end)
                continue
            if z.lam is not None:
                raise IntegrationError(f"sweep along Z_{side[0]}: no progress at s = {s:.12g}")
            y = min(y, zy) if side == "upper" else max(y, zy)
        elif (oz.lam == lam and abs(y - oy) <= ON_BOUNDARY_RTOL * max(oy, 1.0)):
            s, y = follow(oz, oz.s_hi)  # the same orbit as the free flight
            continue
        # free flight to the end of these arcs of Z_u and Z_l, or where it meets one
        s_to = min(z.s_hi, oz.s_hi, c)
        # leaving Z where it can no longer be followed (it turns away faster than the
        # flow), the flight starts tangent to Z: rounding puts its first step a hair
        # beyond Z, so there it meets Z only once ON_BOUNDARY_RTOL beyond it
        margin = (ON_BOUNDARY_RTOL * max(zy, 1.0)
                  if sign * (y - zy) >= -ON_BOUNDARY_RTOL * max(zy, 1.0) else 0.0)

        def meet(x: float, yv: Sequence[float], z: _Arc = z, margin: float = margin) -> float:
            return sign * (float(yv[0]) - z.y_at(x)) - margin

        def cross(x: float, yv: Sequence[float], oz: _Arc = oz) -> float:
            return sign * (oz.y_at(x) - float(yv[0]))

        run = _forward(accel, y, (s, s_to), (meet, cross), options)
        if run.reason == "failed":
            raise IntegrationError(f"forward trajectory from s = {s:.9g} failed: {run.message}")
        hit = run.event
        s_end = s_to if hit is None else run.s_end
        if s_end <= s + 1e-14:  # crosses Z at once: the state was on Z, not followed
            raise IntegrationError(
                f"sweep along Z_{side[0]}: the extreme trajectory leaves R_eps at once at "
                f"s = {s:.12g} (sd^2 = {y:.12g}, Z_u^2, Z_l^2 = {zy:.12g}, {oy:.12g})")
        kind = "accel" if lam == 1.0 else "decel"
        steps = run.steps
        arcs.append(_ode_arc(problem, run.dense, lam, s, s_end,
                             steps[(steps > s) & (steps < s_end)], kind))
        y = float(run.dense(np.array([s_end]))[0])
        if hit is not None:  # on Z_u or Z_l (the event's root)
            y = float((z if hit == 0 else oz).y(np.array([s_end]))[0])
        s = s_end
    else:
        raise IntegrationError(f"sweep along Z_{side[0]}: more than {_MAX_ARCS} arcs")
    return _Profile(tuple(arcs))


def _forward(accel: Callable[[float, float], float], y0: float, span: tuple[float, float],
             events: tuple[Callable[[float, Sequence[float]], float], ...],
             options: IntegrationOptions) -> ScalarRun:
    """The forward flow dy/ds = 2u (y = ṡ²) from y0 over ``span`` to the first rising
    root of ``events``: by :mod:`~kinoreach.motion._dop853` for DOP853 (scipy's method
    on floats), by :func:`~kinoreach.flow.forward.integrate_forward` for the other
    methods and for the reference engine (``options.engine="python"``)."""
    if options.method == "DOP853" and options.engine != "python":
        def rhs(x: float, y: float) -> float:
            return 2.0 * accel(x, y)

        return _dop853.integrate(rhs, y0, span, events=events, rtol=options.rtol,
                                 atol=options.atol, max_step=options.max_step)
    run = integrate_forward(accel, y0, span, independent="s",
                            events=tuple(terminal_event(cast(Event, e), 1.0) for e in events),
                            rtol=options.rtol, atol=options.atol, method=options.method,
                            max_step=options.max_step)
    sol = run.sol
    if run.reason == "failed":
        empty = np.empty(0)
        return ScalarRun("failed", float(sol.t[-1]),
                         DenseSteps(empty, empty, empty, empty, np.empty((0, 7))),
                         message=sol.message)
    s_end = float(sol.t_events[run.event][0]) if run.event is not None else float(sol.t[-1])
    return ScalarRun(run.reason, s_end, _scipy_dense(sol.sol), run.event)


def _arc_at(arcs: Sequence[_Arc], s: float) -> _Arc:
    """The arc of a boundary at s (the one starting at s at a junction)."""
    starts = np.array([a.s_lo for a in arcs])
    return arcs[int(np.clip(np.searchsorted(starts, s + 1e-13, "right") - 1, 0, len(arcs) - 1))]


# =================================================================== time along a profile
def _knots(profiles: Sequence[_Profile], s0: float, s1: float,
           extra: Sequence[Array] = ()) -> Array:
    """Knots of the time quadrature: a uniform grid, the profiles' arc ends and
    integrator steps, and a geometric grading (ratio 2) towards both ends, where
    ṡ may vanish like √(s − s0) (rest): Gauss-Legendre on [a, 2a] next to such a
    singularity is then accurate, and the first interval is made smooth by the
    substitution of :func:`_tabulate`. ``extra``: more knots (the path's breakpoints
    and the ends of the set's boundary intervals, where ṡ(s) has kinks)."""
    n = max(int((s1 - s0) * KNOTS_PER_UNIT), 2)
    h = (s1 - s0) / n
    grade = h * 0.5 ** np.arange(1, GRADING_LEVELS + 1)
    pts = [np.linspace(s0, s1, n + 1), s0 + grade, s1 - grade, *extra] + \
        [p.knots() for p in profiles]
    s = np.unique(np.clip(np.concatenate(pts), s0, s1))
    keep = np.concatenate([[True], np.diff(s) > 1e-13])  # drop near-duplicates ...
    keep[-1] = True
    keep[-2] &= s1 - s[-2] > 1e-13  # ... but keep both ends
    return s[keep]


def _set_knots(ras: SetView) -> list[Array]:
    """Where a profile along the set may have kinks: the path's breakpoints (a
    spline's knots) and the ends of the I_in / I_out intervals (kinks of C_u, C_l)."""
    ends = [np.array([iv.s_lo, iv.s_hi]) for ivs in ras.intervals.values() for iv in ivs]
    return [np.asarray(ras.problem.path.breakpoints(), dtype=float), *ends]


@dataclass(frozen=True)
class _Tabulated:
    """y and u of one or two profiles at the knots (one-sided at arc ends) and at the
    quadrature points of each knot interval."""

    s: Array            # knots (n,)
    y_left: Array       # (k, n-1): at each interval's left end, per profile
    y_right: Array
    u_left: Array
    u_right: Array
    y_quad: Array       # (k, n-1, GAUSS_POINTS)
    weights: Array      # (n-1, GAUSS_POINTS): ds = h φ'(w) dw


def _tabulate(profiles: Sequence[_Profile], s: Array) -> _Tabulated:
    a, b = s[:-1], s[1:]
    h = b - a
    mid = 0.5 * (a + b)
    sq = a[:, None] + h[:, None] * _PHI[None, :]
    yl, yr, ul, ur, yq = [], [], [], [], []
    for p in profiles:
        idx = p.arc_index(mid)
        y0, u0 = p.evaluate(a, idx)
        y1, u1 = p.evaluate(b, idx)
        yl.append(y0)
        yr.append(y1)
        ul.append(u0)
        ur.append(u1)
        yq.append(p.evaluate_y(sq.ravel(), np.repeat(idx, GAUSS_POINTS)).reshape(sq.shape))
    return _Tabulated(s, np.array(yl), np.array(yr), np.array(ul), np.array(ur), np.array(yq),
                      h[:, None] * _DPHI[None, :])


def _interval_times(y_quad: Array, weights: Array) -> Array:
    """Δt of each knot interval, ∫ ds / √y (Gauss-Legendre in w)."""
    with np.errstate(divide="ignore"):
        return (weights / np.sqrt(np.maximum(y_quad, 0.0))).sum(axis=1)


def _build(problem: Problem, tab: _Tabulated, coef: Array,
           exact: Callable[[Array], tuple[Array, Array]]) -> PathTrajectory:
    """A PathTrajectory of the profile Σ coef_k y_k (u likewise) tabulated in ``tab``."""
    y0 = np.tensordot(coef, tab.y_left, 1)
    y1 = np.tensordot(coef, tab.y_right, 1)
    u0 = np.tensordot(coef, tab.u_left, 1)
    u1 = np.tensordot(coef, tab.u_right, 1)
    dt = _interval_times(np.tensordot(coef, tab.y_quad, 1), tab.weights)
    if not np.all(np.isfinite(dt)):
        raise IntegrationError("trajectory: the profile stops (sd = 0) inside the path")
    t = np.concatenate([[0.0], np.cumsum(dt)])
    n = tab.s.size
    # every knot from the interval on each side: one node where both agree (inside an
    # arc), else two at the same time, the left interval's value first (a jump of s̈);
    # a single node is the right interval's value, the last knot's the left one's
    sd0, sd1 = np.sqrt(np.maximum(y0, 0.0)), np.sqrt(np.maximum(y1, 0.0))
    jump = np.concatenate([[False], u1[:-1] != u0[1:], [False]])
    counts = 1 + jump.astype(np.intp)
    knot = np.repeat(np.arange(n), counts)
    rows_sd = np.append(sd0, sd1[-1])[knot]
    rows_sdd = np.append(u0, u1[-1])[knot]
    k = np.flatnonzero(jump)
    first = (np.cumsum(counts) - counts)[k]
    rows_sd[first], rows_sdd[first] = sd1[k - 1], u1[k - 1]
    return PathTrajectory.from_samples(problem, t[knot], tab.s[knot], rows_sd, rows_sdd,
                                       exact=exact)


def _exact(profiles: Sequence[_Profile], coef: Array) -> Callable[[Array], tuple[Array, Array]]:
    def f(s: Array) -> tuple[Array, Array]:
        y, u = np.zeros(s.shape), np.zeros(s.shape)
        for p, w in zip(profiles, coef):
            if w == 0.0:
                continue
            yp, up = p.evaluate(s, p.arc_index(s))
            y, u = y + w * yp, u + w * up
        return np.sqrt(np.maximum(y, 0.0)), u
    return f


# =================================================================== checks
def _check_x0(ras: SetView, x0: ArrayLike) -> Array:
    # a reach-avoid set by what is used of it (the module sits below reachavoid/)
    if not all(hasattr(ras, a) for a in ("contains", "upper", "lower", "pieces", "s_min",
                                          "target", "problem")):
        raise InvalidInputError(f"ras: expected a kinoreach.ReachAvoidSet, got "
                                f"{type(ras).__name__}", field="ras")
    x = as_vector(x0, "x0", 2)
    if not ras.s_min <= x[0] < ras.target.s or x[1] < 0:
        raise InvalidInputError(
            f"x0: {x.tolist()} must have s in [s_min = {ras.s_min:.9g}, c = {ras.target.s:.9g})"
            " and sd >= 0", field="x0")
    if not bool(ras.contains(x[0], x[1])[0]):
        raise InfeasibleError(
            f"x0: {x.tolist()} is not in R_eps (Z_l = {float(ras.lower(x[0])[0]):.9g}, "
            f"Z_u = {float(ras.upper(x[0])[0]):.9g} at s = {x[0]:.9g})")
    return x


def verify(ras: SetView, traj: PathTrajectory, n: int = 4001) -> dict[str, float]:
    """Check a trajectory against the set at ``n`` uniform times and at its nodes:
    every state in R_ε (:meth:`~kinoreach.ReachAvoidSet.contains`) and every row of eq.
    (1) within its limits (torques, at both ends of a payload mass range, and joint
    accelerations; relative :data:`~kinoreach.tolerances.TRAJECTORY_TORQUE_RTOL`).

    Returns the largest torque excess (relative to the limit's size) and the number of
    states checked; raises :class:`~kinoreach.errors.IntegrationError` on a failure.
    """
    t = np.unique(np.concatenate([np.linspace(0.0, traj.duration, n), traj.t]))
    s, sd, sdd = traj._phase(t)
    inside = ras.contains(s, sd)
    if not inside.all():
        k = int(np.argmin(inside))
        raise IntegrationError(
            f"trajectory: state (s, sd) = ({s[k]:.12g}, {sd[k]:.12g}) at t = {t[k]:.9g} is not "
            f"in R_eps (Z_u = {float(ras.upper(s[k])[0]):.12g}, Z_l = "
            f"{float(ras.lower(s[k])[0]):.12g})")
    problem = ras.problem
    smp = problem.sample(s)
    # every row of eq. (1): the torques (at both ends of a payload mass range) and the
    # joint accelerations
    value, lo, hi = row_values(problem.rows, smp, sd, sdd)
    scale = np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-12)
    excess = np.maximum(value - hi, lo - value) / scale
    worst = float(excess.max())
    if worst > TRAJECTORY_TORQUE_RTOL:
        k, row = (int(i) for i in np.unravel_index(int(np.argmax(excess)), excess.shape))
        pl = problem.robot.payload
        what = row_name(problem.rows, row, problem.robot.joint_names,
                        None if pl is None else pl.labels())
        raise IntegrationError(
            f"trajectory: {what} beyond its limit by {worst:.3g} (relative) at t = {t[k]:.9g}")
    return {"max_torque_excess": max(worst, 0.0), "n_checked": float(t.size)}


# =================================================================== public functions
def fastest(ras: SetView, x0: ArrayLike, *,
            options: IntegrationOptions | None = None, check: bool = True) -> PathTrajectory:
    """The time-optimal trajectory from ``x0 = (s0, sd0)`` in R_ε into X_T inside R_ε.

    λ = 1 (u = A) forward until Z_u is met, then along Z_u: its extreme trajectories
    (λ = 0, u = D) and its stretches of V^u where u = d(C_u²/2)/ds is admissible; λ = 1
    again below each upward jump of Z_u (the ε offsets of Algorithm 2).

    Raises
    ------
    InfeasibleError
        x0 is not in R_ε.
    IntegrationError
        The integrator failed, or (``check``) the result failed :func:`verify`.
    """
    x = _check_x0(ras, x0)
    options = options or IntegrationOptions()
    prof = _sweep(ras, "upper", x, options)
    tab = _tabulate([prof], _knots([prof], float(x[0]), ras.target.s, _set_knots(ras)))
    coef = np.array([1.0])
    traj = _build(ras.problem, tab, coef, _exact([prof], coef))
    if check:
        verify(ras, traj)
    return traj


def duration_range(ras: SetView, x0: ArrayLike, *,
                   options: IntegrationOptions | None = None) -> tuple[float, float]:
    """(shortest, longest) duration of a trajectory from x0 to X_T inside R_ε; the
    longest is ``inf`` when the slowest profile stops (ṡ = 0) before the target."""
    x = _check_x0(ras, x0)
    options = options or IntegrationOptions()
    fast, slow = (_sweep(ras, side, x, options) for side in ("upper", "lower"))
    tab = _tabulate([slow, fast], _knots([slow, fast], float(x[0]), ras.target.s,
                                         _set_knots(ras)))
    return _duration(tab, 1.0), _duration(tab, 0.0)


def _duration(tab: _Tabulated, alpha: float) -> float:
    yq = tab.y_quad[0] + alpha * (tab.y_quad[1] - tab.y_quad[0])
    if alpha == 0.0 and np.any(tab.y_left[0][1:] <= 0.0):  # stops at an inner knot
        return math.inf
    return float(_interval_times(yq, tab.weights).sum())


def trajectory(ras: SetView, x0: ArrayLike, *, duration: float,
               options: IntegrationOptions | None = None, check: bool = True
               ) -> PathTrajectory:
    """A trajectory from x0 into X_T inside R_ε that takes ``duration`` seconds.

    The profile is y_α = y_L + α (y_F − y_L) (y = ṡ²) between the slowest profile L
    (λ = 0 down to Z_l, then along Z_l) and the fastest F (:func:`fastest`); α in
    [0, 1] is found by Brent's method on the duration (to
    :data:`~kinoreach.tolerances.DURATION_RTOL`). Torque is affine in (s̈, ṡ²), so the
    blend of two admissible profiles is admissible (checked, see :func:`verify`).

    Raises
    ------
    InfeasibleError
        ``duration`` is outside [fastest, longest] (the message names the range; the
        longest is unbounded when the set lets the motion stop), or x0 is not in R_ε.
    """
    x = _check_x0(ras, x0)
    T = as_scalar(duration, "duration", positive=True)
    options = options or IntegrationOptions()
    fast, slow = (_sweep(ras, side, x, options) for side in ("upper", "lower"))
    tab = _tabulate([slow, fast], _knots([slow, fast], float(x[0]), ras.target.s,
                                         _set_knots(ras)))
    t_fast, t_slow = _duration(tab, 1.0), _duration(tab, 0.0)
    if not t_fast * (1.0 - DURATION_RTOL) <= T <= t_slow * (1.0 + DURATION_RTOL):
        raise InfeasibleError(
            f"duration: {T:.9g} s is outside the range the set allows from x0 = "
            f"{x.tolist()}: [{t_fast:.9g}, {t_slow:.9g}] s")
    if T <= t_fast:
        alpha = 1.0
    elif T >= t_slow:
        alpha = 0.0
    else:
        def f(a: float) -> float:
            return _duration(tab, a) / T - 1.0

        lo = 0.5 * (t_fast / T) ** 2  # T(α) ≤ T_F / √α: T(lo) > T unless L is faster
        while math.isfinite(_duration(tab, lo)) and f(lo) < 0 and lo > 1e-300:
            lo *= 0.25
        lo = lo if f(lo) >= 0 else 0.0
        from scipy.optimize import brentq  # here: scipy.optimize costs ~0.4 s of start-up
        alpha = float(brentq(f, lo, 1.0, xtol=1e-300, rtol=DURATION_RTOL * 1e-3,
                             maxiter=200)) if f(lo) > 0 else lo
    coef = np.array([1.0 - alpha, alpha])
    traj = _build(ras.problem, tab, coef, _exact([slow, fast], coef))
    if check:
        verify(ras, traj)
    return traj
