"""Trajectories from a reach-avoid set: the fastest one, one of a given duration, and
:class:`PathTrajectory`, the time-parameterised result with its ROS export.

A trajectory along the path is a profile ṡ(s) on [s0, c] (phase plane) that is
turned into time by t(s) = ∫ ds / ṡ. Profiles are built from arcs in s: forward
extreme trajectories (λ = 1 or λ = 0 of eq. (10), integrated in s with y = ṡ² as
the state like :mod:`kinoreach.flow.backward`), the pieces of Z_u / Z_l of the set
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
:meth:`~kinoreach.ReachAvoidSet.duration_range` call these functions.

Times come from Gauss-Legendre quadrature of ∫ ds / ṡ between knots with the
substitution s = a + h (3w² − 2w³), which makes the ∫ ds / √(s − a) ends (ṡ → 0 at
rest) smooth in w.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .._util.files import atomic_write, json_text
from .._util.validation import as_scalar, as_vector
from ..errors import InfeasibleError, IntegrationError, InvalidInputError
from ..flow.extreme import ExtremeTrajectory
from ..flow.options import IntegrationOptions
from ..tolerances import DURATION_RTOL, FOLLOW_RTOL, ON_BOUNDARY_RTOL, TRAJECTORY_TORQUE_RTOL
from ..xset.blend import blend
from ..xset.candidates import inward
from ..xset.problem import Problem

if TYPE_CHECKING:
    from .view import SetView

__all__ = ["PathTrajectory", "duration_range", "fastest", "read_joint_trajectory",
           "trajectory", "verify"]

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


def _frozen(a: ArrayLike) -> Array:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


# =================================================================== PathTrajectory
def _quintic(t: Array, s: Array, sd: Array, sdd: Array) -> tuple[Array, Array, Array]:
    """Per-interval quintic Hermite coefficients of s(t) (C² at the nodes) on the
    intervals of positive length: (interval starts, lengths, coefficients (m, 6))."""
    h = np.diff(t)
    k = np.flatnonzero(h > 0)
    hk = h[k]
    c0, c1, c2 = s[k], hk * sd[k], 0.5 * hk * hk * sdd[k]
    P = s[k + 1] - (c0 + c1 + c2)
    V = hk * sd[k + 1] - (c1 + 2.0 * c2)
    Acc = hk * hk * sdd[k + 1] - 2.0 * c2
    c3 = 10.0 * P - 4.0 * V + 0.5 * Acc
    c4 = -15.0 * P + 7.0 * V - Acc
    c5 = 6.0 * P - 3.0 * V + 0.5 * Acc
    return t[k], hk, np.stack([c0, c1, c2, c3, c4, c5], axis=1)


@dataclass(frozen=True)
class PathTrajectory:
    """A motion along a path in time: s(t), ṡ(t), s̈(t) on [0, duration].

    Built from nodes ``t`` (non-decreasing from 0; a repeated time marks a jump of s̈,
    e.g. a switch of a bang-bang profile) with ``s``, ``sd``, ``sdd`` there, which
    a C² piecewise quintic Hermite s(t) interpolates (:meth:`from_samples`, the form
    a closed-loop run can take), optionally with ``exact``: s ↦ (ṡ, s̈), the phase
    plane profile the trajectory was built from; ṡ and s̈ are then taken from it at
    s(t), so every state is on the profile exactly.

    Joint values follow the path: q = q(s), q̇ = q' ṡ, q̈ = q' s̈ + q'' ṡ², and the
    torque τ = M(s) s̈ + C(s) ṡ² + g(s) (the projected dynamics, Section II).
    """

    problem: Problem = field(repr=False, compare=False)
    t: Array = field(repr=False)
    s_nodes: Array = field(repr=False)
    sd_nodes: Array = field(repr=False)
    sdd_nodes: Array = field(repr=False)
    exact: Callable[[Array], tuple[Array, Array]] | None = field(
        default=None, repr=False, compare=False)
    joint_names: tuple[str, ...] = ()
    _spline: tuple[Array, Array, Array] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("t", "s_nodes", "sd_nodes", "sdd_nodes"):
            a = as_vector(getattr(self, name), name)
            arrays[name] = a
        n = arrays["t"].size
        if n < 2 or any(a.size != n for a in arrays.values()):
            raise InvalidInputError(
                f"t: expected t, s, sd, sdd of one length >= 2, got "
                f"{[a.size for a in arrays.values()]}", field="t")
        t = arrays["t"]
        if t[0] != 0.0 or np.any(np.diff(t) < 0) or not t[-1] > 0:
            raise InvalidInputError(
                f"t: must start at 0 and not decrease to a positive duration, got "
                f"t[0] = {t[0]}, t[-1] = {t[-1]}", field="t")
        if np.any(np.diff(arrays["s_nodes"]) < 0):
            raise InvalidInputError("s: must not decrease along the trajectory", field="s")
        for name, a in arrays.items():
            object.__setattr__(self, name, _frozen(a))
        spline = _quintic(self.t, self.s_nodes, self.sd_nodes, self.sdd_nodes)
        for a in spline:
            a.setflags(write=False)
        object.__setattr__(self, "_spline", spline)
        if not self.joint_names:
            object.__setattr__(self, "joint_names", tuple(self.problem.robot.joint_names))

    # ------------------------------------------------------------- construction
    @classmethod
    def from_samples(cls, problem: Problem, t: ArrayLike, s: ArrayLike, sd: ArrayLike,
                     sdd: ArrayLike, *, exact: Callable[[Array], tuple[Array, Array]]
                     | None = None) -> PathTrajectory:
        """From dense samples (t, s, ṡ, s̈), e.g. a closed-loop run of
        :func:`~kinoreach.motion.closed_loop`; ``t`` must start at 0."""
        return cls(problem=problem, t=np.asarray(t, float), s_nodes=np.asarray(s, float),
                   sd_nodes=np.asarray(sd, float), sdd_nodes=np.asarray(sdd, float),
                   exact=exact)

    @classmethod
    def from_callable(cls, problem: Problem, duration: float,
                      fn: Callable[[Array], tuple[Array, Array, Array]],
                      n: int = 2001) -> PathTrajectory:
        """From a vectorised ``fn(t) -> (s, sd, sdd)`` on [0, duration], sampled at
        ``n`` uniform times."""
        duration = as_scalar(duration, "duration", positive=True)
        t = np.linspace(0.0, duration, int(n))
        s, sd, sdd = (np.asarray(v, dtype=float) for v in fn(t))
        return cls.from_samples(problem, t, s, sd, sdd)

    # ------------------------------------------------------------- evaluation
    @property
    def duration(self) -> float:
        """Time from the first to the last state (s)."""
        return float(self.t[-1])

    @property
    def nv(self) -> int:
        return int(self.problem.robot.nv)

    def _times(self, t: ArrayLike) -> Array:
        arr = np.atleast_1d(np.asarray(t, dtype=float))
        if arr.ndim != 1 or not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"t: expected finite times, got shape {arr.shape}",
                                    field="t")
        tol = 1e-12 * max(1.0, self.duration)
        if np.any(arr < -tol) or np.any(arr > self.duration + tol):
            bad = arr[(arr < -tol) | (arr > self.duration + tol)][0]
            raise InvalidInputError(
                f"t: {bad} is outside [0, duration = {self.duration:.12g}]", field="t")
        return np.clip(arr, 0.0, self.duration)

    def _phase(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        tt = self._times(t)
        starts, h, coef = self._spline
        k = np.clip(np.searchsorted(starts, tt, "right") - 1, 0, starts.size - 1)
        tau = np.clip((tt - starts[k]) / h[k], 0.0, 1.0)
        c = coef[k]
        s = c[:, 0] + tau * (c[:, 1] + tau * (c[:, 2] + tau * (c[:, 3] + tau * (
            c[:, 4] + tau * c[:, 5]))))
        s = np.clip(s, self.s_nodes[0], self.s_nodes[-1])
        if self.exact is not None:
            sd, sdd = self.exact(s)
            return s, np.asarray(sd, float), np.asarray(sdd, float)
        hk = h[k]
        sd = (c[:, 1] + tau * (2 * c[:, 2] + tau * (3 * c[:, 3] + tau * (
            4 * c[:, 4] + tau * 5 * c[:, 5])))) / hk
        sdd = (2 * c[:, 2] + tau * (6 * c[:, 3] + tau * (12 * c[:, 4] + tau * 20 * c[:, 5]))
               ) / (hk * hk)
        return s, sd, sdd

    def s(self, t: ArrayLike) -> Array:
        """Path coordinate s(t)."""
        return self._phase(t)[0]

    def sd(self, t: ArrayLike) -> Array:
        """Path velocity ṡ(t)."""
        return self._phase(t)[1]

    def sdd(self, t: ArrayLike) -> Array:
        """Path acceleration s̈(t)."""
        return self._phase(t)[2]

    def __call__(self, t: ArrayLike, order: int = 0) -> Array:
        """q (``order=0``), q̇ (1) or q̈ (2) at the times ``t``, shape ``(len(t), nv)``."""
        if order not in (0, 1, 2):
            raise InvalidInputError(f"order: expected 0, 1 or 2, got {order!r}", field="order")
        s, sd, sdd = self._phase(t)
        q, dq, ddq = self.problem.path.evaluate(s)
        if order == 0:
            return q
        if order == 1:
            return dq * sd[:, None]
        return dq * sdd[:, None] + ddq * (sd * sd)[:, None]

    def torque(self, t: ArrayLike) -> Array:
        """τ = M(s) s̈ + C(s) ṡ² + g(s) at the times ``t``, ``(len(t), nv)``."""
        s, sd, sdd = self._phase(t)
        return self.problem.torques(self.problem.sample(s), sd, sdd)

    def sample(self, dt: float) -> dict[str, Array]:
        """Uniform samples every ``dt`` seconds plus the final time: ``t``, ``s``,
        ``sd``, ``sdd``, ``lam`` (n,), ``q``, ``qd``, ``qdd``, ``tau`` (n, nv).

        ``lam`` is the actuation level λ = (s̈ − D)/(A − D) of eq. (10), clipped to
        [0, 1] (0 where A = D or a bound is infinite): the λ a controller would have
        applied.
        """
        dt = as_scalar(dt, "dt", positive=True)
        t = np.arange(0.0, self.duration, dt)
        if self.duration - t[-1] > 1e-9:  # no two points within a nanosecond
            t = np.append(t, self.duration)
        else:
            t[-1] = self.duration
        s, sd, sdd = self._phase(t)
        smp = self.problem.sample(s)
        D, A = self.problem.accel_bounds_at(smp, sd)
        width = A - D
        ok = np.isfinite(width) & (width > 0)
        lam = np.where(ok, (sdd - np.where(ok, D, 0.0)) / np.where(ok, width, 1.0), 0.0)  # (10)
        return {"t": t, "s": s, "sd": sd, "sdd": sdd, "lam": np.clip(lam, 0.0, 1.0),
                "q": smp.q, "qd": smp.dq * sd[:, None],
                "qdd": smp.dq * sdd[:, None] + smp.ddq * (sd * sd)[:, None],
                "tau": self.problem.torques(smp, sd, sdd)}

    # ------------------------------------------------------------- export
    def to_joint_trajectory(self, dt: float = 0.01) -> dict[str, Any]:
        """A ROS 2 ``trajectory_msgs/JointTrajectory`` as a dict (sampled every ``dt``
        seconds and at the end): ``joint_names`` and ``points``, each with
        ``positions``, ``velocities``, ``accelerations``, ``effort`` and
        ``time_from_start: {sec, nanosec}``."""
        rows, times = self._joint_trajectory_rows(dt)
        m = rows.shape[1] // 4
        return {"joint_names": list(self.joint_names), "points": [
            {"positions": r[:m], "velocities": r[m:2 * m], "accelerations": r[2 * m:3 * m],
             "effort": r[3 * m:], "time_from_start": {"sec": sec, "nanosec": nanosec}}
            for r, (sec, nanosec) in zip(rows.tolist(), times)]}

    def _joint_trajectory_rows(self, dt: float = 0.01) -> tuple[NDArray[np.float64],
                                                               list[tuple[int, int]]]:
        """The points of :meth:`to_joint_trajectory` as arrays: one row per point of
        positions, velocities, accelerations and effort (4 nv values), and each
        point's ``time_from_start`` as (sec, nanosec)."""
        smp = self.sample(dt)
        times = []
        for t in smp["t"].tolist():
            ns = round(t * 1e9)
            times.append((ns // 1_000_000_000, ns % 1_000_000_000))
        return np.hstack([smp["q"], smp["qd"], smp["qdd"], smp["tau"]]), times

    def write_json(self, path: str | FsPath, dt: float = 0.01) -> FsPath:
        """Write :meth:`to_joint_trajectory` as JSON (atomically)."""
        path = FsPath(path)
        atomic_write(path, json_text(self.to_joint_trajectory(dt)))
        return path

    def write_yaml(self, path: str | FsPath, dt: float = 0.01) -> FsPath:
        """Write :meth:`to_joint_trajectory` as YAML (atomically; needs PyYAML)."""
        import yaml

        path = FsPath(path)
        atomic_write(path, yaml.safe_dump(self.to_joint_trajectory(dt), sort_keys=False))
        return path


def read_joint_trajectory(path: str | FsPath) -> dict[str, Any]:
    """Read a JointTrajectory file written by :meth:`PathTrajectory.write_json` or
    :meth:`~PathTrajectory.write_yaml` (by its suffix: ``.yaml``/``.yml`` or JSON).

    Returns ``joint_names`` (tuple), ``t`` (n,) in seconds and ``positions``,
    ``velocities``, ``accelerations``, ``effort`` (n, nv).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidInputError(f"path: expected a file name, got {path!r:.60}", field="path")
    path = FsPath(path)
    try:
        text = path.read_text()
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name, not UTF-8
        raise InvalidInputError(f"path: cannot read {str(path)!r}: {exc}", field="path") from exc
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise InvalidInputError(f"path: {str(path)!r} is not YAML: {exc}", field="path") from exc
    else:
        try:
            doc = json.loads(text)
        except ValueError as exc:
            raise InvalidInputError(f"path: {str(path)!r} is not JSON: {exc}", field="path") from exc
    try:
        names = tuple(str(n) for n in doc["joint_names"])
        pts = doc["points"]
        out: dict[str, Any] = {"joint_names": names, "t": np.array(
            [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts],
            dtype=float)}
        for key in ("positions", "velocities", "accelerations", "effort"):
            out[key] = np.array([p[key] for p in pts], dtype=float).reshape(len(pts), len(names))
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"path: {str(path)!r} is not a JointTrajectory document "
                                f"({type(exc).__name__}: {exc})", field="path") from exc
    return out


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


def _ode_arc(problem: Problem, sol, lam: float, s_lo: float, s_hi: float, steps: Array,
             kind: str) -> _Arc:
    def y(s: Array) -> Array:
        return np.atleast_2d(sol(s))[0]

    def u(s: Array) -> Array:
        sd = np.sqrt(np.maximum(y(s), 0.0))
        D, A = problem.accel_bounds(s, sd)
        return blend(lam, D, A)

    return _Arc(s_lo, s_hi, kind, y, u, np.asarray(steps, float))


def _piece_arc(problem: Problem, piece: ExtremeTrajectory, s_lo: float, s_hi: float) -> _Arc:
    """A λ-trajectory piece of Z_u / Z_l run forward: u = D + λ(A − D) (10)."""
    lam = piece.lam

    def y(s: Array) -> Array:
        return np.atleast_2d(piece.solution(s))[0]

    def u(s: Array) -> Array:
        D, A = problem.accel_bounds(s, np.sqrt(np.maximum(y(s), 0.0)))
        return blend(lam, D, A)

    k = piece.knots()
    return _Arc(s_lo, s_hi, f"piece(lambda={lam:g})", y, u, k[(k > s_lo) & (k < s_hi)], lam)


def _boundary_arc(problem: Problem, side: Side, s_lo: float, s_hi: float,
                  offset: float = 0.0) -> _Arc:
    """A stretch of V^u / V^l (or of the curve Γ = C ∓ δ inside it, ``offset`` δ)
    followed with u = Γ dΓ/ds = d(Γ²/2)/ds."""
    def y(s: Array) -> Array:
        if not offset:
            return np.maximum(problem.boundary_sq(side, s), 0.0)
        return inward(np.sqrt(np.maximum(problem.boundary_sq(side, s), 0.0)), side, offset) ** 2

    def u(s: Array) -> Array:
        _, c, m = problem.boundary_with_slope(side, s, "right")
        return inward(c, side, offset) * m

    kind = f"boundary({side})" if not offset else f"boundary({side}, offset={offset:g})"
    return _Arc(s_lo, s_hi, kind, y, u, offset=offset)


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
        for k in np.unique(idx):
            m = idx == k
            arc = self.arcs[int(k)]
            x = np.clip(s[m], arc.s_lo, arc.s_hi)
            y[m], u[m] = arc.y(x), arc.u(x)
        return y, u


# =================================================================== forward sweeps
def _set_arcs(ras: SetView, side: Side) -> list[_Arc]:
    """Z_u (``"upper"``) or Z_l as arcs left to right, clipped to [s_min, c]."""
    problem = ras.problem
    out = []
    for p in ras.pieces(side):
        lo, hi = max(p.s_lo, ras.s_min), min(p.s_hi, ras.target.s)
        if hi - lo <= 1e-13:
            continue
        out.append(_piece_arc(problem, p, lo, hi) if isinstance(p, ExtremeTrajectory)
                   else _boundary_arc(problem, side, lo, hi, p.offset))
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
    grid = np.linspace(s, arc.s_hi, n + 1)
    v = viol(grid)
    bad = np.flatnonzero(v > 0)
    if not bad.size:
        return arc.s_hi
    k = int(bad[0])
    if k == 0:
        return s
    def f(x: float) -> float:
        return float(viol(np.array([x]))[0])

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
    own, other = _set_arcs(ras, side), _set_arcs(ras, other_side)
    lam = 1.0 if side == "upper" else 0.0
    sign = 1.0 if side == "upper" else -1.0  # + : above Z_u is out, − : below Z_l
    s, y = float(x0[0]), float(x0[1]) ** 2
    arcs: list[_Arc] = []

    def rhs(x: float, yv: Array) -> Array:
        D, A = problem.accel_candidates_point(x, float(yv[0]))
        u = max(D) if lam == 0.0 else min(A)
        if not math.isfinite(u):
            raise IntegrationError(f"non-finite acceleration at s = {x:.9g}, sd^2 = {yv[0]:.6g}")
        return np.array([2.0 * u])

    def follow(z: _Arc, end: float) -> tuple[float, float]:
        arcs.append(_Arc(s, end, z.kind, z.y, z.u, z.knots[(z.knots > s) & (z.knots < end)],
                         z.lam, z.offset))
        return end, float(z.y(np.array([end]))[0])

    for _ in range(_MAX_ARCS):
        if s >= c - 1e-13:
            break
        z, oz = _arc_at(own, s), _arc_at(other, s)
        zy, oy = float(z.y(np.array([s]))[0]), float(oz.y(np.array([s]))[0])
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

        def meet(x: float, yv: Array, z: _Arc = z) -> float:
            return sign * (float(yv[0]) - float(z.y(np.array([x]))[0]))

        def cross(x: float, yv: Array, oz: _Arc = oz) -> float:
            return sign * (float(oz.y(np.array([x]))[0]) - float(yv[0]))

        meet.terminal = cross.terminal = True  # type: ignore[attr-defined]
        meet.direction = cross.direction = 1.0  # type: ignore[attr-defined]
        sol = solve_ivp(rhs, (s, s_to), [y], method=options.method, rtol=options.rtol,
                        atol=options.atol, max_step=options.max_step, events=(meet, cross),
                        dense_output=True)
        if sol.status < 0:
            raise IntegrationError(f"forward trajectory from s = {s:.9g} failed: {sol.message}")
        hit = None if sol.status != 1 else (0 if sol.t_events[0].size else 1)
        s_end = s_to if hit is None else float(sol.t_events[hit][0])
        if s_end <= s + 1e-14:  # crosses Z at once: the state was on Z, not followed
            raise IntegrationError(
                f"sweep along Z_{side[0]}: the extreme trajectory leaves R_eps at once at "
                f"s = {s:.12g} (sd^2 = {y:.12g}, Z_u^2, Z_l^2 = {zy:.12g}, {oy:.12g})")
        kind = "accel" if lam == 1.0 else "decel"
        arcs.append(_ode_arc(problem, sol.sol, lam, s, s_end, sol.t[(sol.t > s) & (sol.t < s_end)],
                             kind))
        y = float(sol.sol(s_end)[0])
        if hit is not None:  # on Z_u or Z_l (the event's root)
            y = float((z if hit == 0 else oz).y(np.array([s_end]))[0])
        s = s_end
    else:
        raise IntegrationError(f"sweep along Z_{side[0]}: more than {_MAX_ARCS} arcs")
    return _Profile(tuple(arcs))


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
        yq.append(p.evaluate(sq.ravel(), np.repeat(idx, GAUSS_POINTS))[0].reshape(sq.shape))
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
    # every knot from the interval on each side: merge where both agree (inside an arc)
    sd0, sd1 = np.sqrt(np.maximum(y0, 0.0)), np.sqrt(np.maximum(y1, 0.0))
    jump = np.concatenate([[False], u1[:-1] != u0[1:], [False]])
    rows_t, rows_s, rows_sd, rows_sdd = [], [], [], []
    for k in range(n):
        left = (sd1[k - 1], u1[k - 1]) if k > 0 else None
        right = (sd0[k], u0[k]) if k < n - 1 else None
        vals = [v for v in ((left, right) if jump[k] else (right or left,)) if v is not None]
        for sd_k, u_k in vals:
            rows_t.append(t[k])
            rows_s.append(tab.s[k])
            rows_sd.append(sd_k)
            rows_sdd.append(u_k)
    return PathTrajectory.from_samples(problem, rows_t, rows_s, rows_sd, rows_sdd, exact=exact)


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
    every state in R_ε (:meth:`~kinoreach.ReachAvoidSet.contains`) and every torque
    within its limits (relative :data:`~kinoreach.tolerances.TRAJECTORY_TORQUE_RTOL`).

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
    tau = problem.torques(smp, sd, sdd)
    lo, hi = problem.torque.bounds(smp.q, smp.dq * sd[:, None])
    scale = np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-12)
    excess = np.maximum(tau - hi, lo - tau) / scale
    worst = float(excess.max())
    if worst > TRAJECTORY_TORQUE_RTOL:
        k = int(np.argmax(excess.max(axis=1)))
        raise IntegrationError(
            f"trajectory: torque beyond its limit by {worst:.3g} (relative) at t = {t[k]:.9g}")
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
        alpha = float(brentq(f, lo, 1.0, xtol=1e-300, rtol=DURATION_RTOL * 1e-3,
                             maxiter=200)) if f(lo) > 0 else lo
    coef = np.array([1.0 - alpha, alpha])
    traj = _build(ras.problem, tab, coef, _exact([slow, fast], coef))
    if check:
        verify(ras, traj)
    return traj
