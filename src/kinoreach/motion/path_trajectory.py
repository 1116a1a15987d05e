"""A motion along the path in time, :class:`PathTrajectory`: s(t), ṡ(t), s̈(t) at any
time, q, q̇, q̈ and τ from them, uniform samples and the ROS 2 JointTrajectory export
(:mod:`~kinoreach.motion.joint_trajectory`).

The fastest trajectory and one of a given duration (:mod:`~kinoreach.motion.profiles`)
and a closed-loop run (:meth:`~kinoreach.ClosedLoopTrajectory.path_trajectory`) are
all of this type.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.validation import as_scalar, as_vector
from ..errors import InvalidInputError
from ..xset.problem import Problem
from . import joint_trajectory as _jt

__all__ = ["PathTrajectory"]

Array = NDArray[np.float64]


def _frozen(a: ArrayLike) -> Array:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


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
class PathTrajectory(_jt.Exportable):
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

    def peak_joint_speeds(self) -> Array:
        """max |q̇_j| = |q'_j(s)| ṡ over the motion, per joint, at the profile's nodes
        (where s(t) is exact): work that depends on the path, not on the duration."""
        smp = self.problem.sample(self.s_nodes)
        return np.abs(smp.dq * self.sd_nodes[:, None]).max(axis=0)

    def exceeded_robot_limits(self) -> dict[str, tuple[float, float]]:
        """The robot's own joint velocity limits (its URDF's) that this motion's
        problem does not enforce and the motion exceeds: ``{joint: (peak, limit)}``
        (empty when every such limit holds or the problem enforces them)."""
        limit = self.problem.unenforced_velocity_limits()
        peak = self.peak_joint_speeds()
        return {name: (float(p), float(v)) for name, p, v
                in zip(self.problem.robot.joint_names, peak, limit) if p > v * (1 + 1e-9)}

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
