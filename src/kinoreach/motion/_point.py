"""(D, A) and C_u², C_l² for the forward sweeps of :mod:`kinoreach.motion.profiles`: at
one point per call (an integrator's right-hand side and event functions ask for one
point at a time, thousands of times per trajectory), and C² along a stretch of V^u /
V^l at many points (the time quadrature of a profile that follows it).

Where the native engine integrates the problem's extreme trajectories
(:func:`kinoreach.engine.extreme.supports`: constant limits on a certified dynamics
cache, joint velocity limits at most), one native call answers each point, with
preallocated one-element arrays; otherwise the problem's own closed-form or numeric
point evaluation does (:meth:`accel_candidates_point`, :meth:`boundary_sq_point` of
its X). Both evaluate eqs. (2)–(3) and (7) on the same cache: the native values agree
with the reference's to rounding (the engine's differential tests).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..engine import available, native
from ..engine.extreme import native_set, supports
from ..model.limits import JointVelocityLimit
from ..xset.problem import Problem

__all__ = ["PointEval", "point_eval"]

Array = NDArray[np.float64]
Side = Literal["upper", "lower"]


class PointEval:
    """(D, A) and C², one point per call, by the problem's own point functions."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self._xset = problem.xset

    def accel(self, s: float, y: float) -> tuple[float, float]:
        """(D, A) = (max D_i, min A_i) at (s, ṡ² = y) (eqs. (2)–(3))."""
        D, A = self._xset.accel_candidates_point(s, y)
        return max(D), min(A)

    def boundary_sq(self, side: Side, s: float) -> float:
        """C_u(s)² (``side="upper"``) or C_l(s)²."""
        return float(self._xset.boundary_sq_point(side, s))

    def boundary_sq_many(self, side: Side, s: Array) -> Array:
        """C_u² or C_l² at the points ``s`` (:meth:`kinoreach.Problem.boundary_sq`)."""
        return self.problem.boundary_sq(side, s)

    def lower_zero(self, s: Array) -> NDArray[np.bool_] | None:
        """Where C_l(s) = 0 exactly (then u = C_l dC_l/ds = 0 on V^l, whatever the finite
        slope), or None where that is not known cheaply."""
        return None


class NativePointEval(PointEval):
    """The same by the native engine, for a problem it :func:`supports`."""

    def __init__(self, problem: Problem) -> None:
        super().__init__(problem)
        core = native()
        ns = native_set(problem)
        rows = problem.rows
        self._handle = ns.dynamics.handle
        self._lo, self._hi = ns.dynamics.s_lo, ns.dynamics.s_hi
        self._tau = (np.ascontiguousarray(rows.tau_min, dtype=float),
                     np.ascontiguousarray(rows.tau_max, dtype=float), int(rows.n_blocks))
        self._beta = float(problem.beta_floor)
        # supports() admits joint velocity limits alone
        v_max = [np.asarray(lim.v_max, dtype=np.float64) for lim in problem.limits
                 if isinstance(lim, JointVelocityLimit)]
        self._v = np.ascontiguousarray(np.minimum.reduce(v_max)) if v_max else None
        self._accel_bounds = core.accel_bounds
        self._envelope = core.torque_sq_envelope
        self._joint_sq = core.joint_velocity_sq
        self._s, self._sd = np.zeros(1), np.zeros(1)
        self._last: tuple[float, float, float] | None = None

    def accel(self, s: float, y: float) -> tuple[float, float]:
        if y < 0.0 or not self._lo <= s <= self._hi:
            # the engine evaluates inside the cache only, and at ṡ = √y (the reference
            # continues D and A affinely in y below 0, where a trial stage may go)
            return super().accel(s, y)
        self._s[0] = s
        self._sd[0] = math.sqrt(y)
        D, A = self._accel_bounds(self._handle, self._s, self._sd, *self._tau, "right")
        return D.item(), A.item()

    def boundary_sq(self, side: Side, s: float) -> float:
        if not self._lo <= s <= self._hi:
            return super().boundary_sq(side, s)
        last = self._last
        if last is None or last[0] != s:  # both sides of one s in one call
            self._s[0] = s
            lo, up = self._envelope(self._handle, self._s, *self._tau, self._beta, "right")
            lo_v, up_v = max(float(lo[0]), 0.0), float(up[0])
            if self._v is not None:
                up_v = min(up_v, float(self._joint_sq(self._handle, self._s, self._v,
                                                      "right").min()))
            last = self._last = (s, lo_v, up_v)
        return last[2] if side == "upper" else last[1]


    def boundary_sq_many(self, side: Side, s: Array) -> Array:
        s = np.ascontiguousarray(s, dtype=np.float64)
        if not s.size or s.min() < self._lo or s.max() > self._hi:
            return super().boundary_sq_many(side, s)
        lo, up = self._envelope(self._handle, s, *self._tau, self._beta, "right")
        if side == "upper":
            if self._v is not None:
                up = np.minimum(up, self._joint_sq(self._handle, s, self._v, "right").min(axis=1))
            out = up
        else:
            out = np.maximum(lo, 0.0)
        if np.isnan(out).any():  # no admissible speed: the problem's own error
            return super().boundary_sq_many(side, s)
        return out


    def lower_zero(self, s: Array) -> NDArray[np.bool_] | None:
        s = np.ascontiguousarray(s, dtype=np.float64)
        if not s.size or s.min() < self._lo or s.max() > self._hi:
            return None
        return np.asarray(self.boundary_sq_many("lower", s) == 0.0)


def point_eval(problem: Problem, engine: str = "auto") -> PointEval:
    """The point evaluation of ``problem``: the native one where ``engine`` (of
    :class:`~kinoreach.flow.options.IntegrationOptions`) is not ``"python"`` and the
    native engine supports the problem, the problem's own otherwise."""
    if engine != "python" and available() and supports(problem):
        return NativePointEval(problem)
    return PointEval(problem)
