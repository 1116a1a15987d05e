"""Extreme trajectories of the path dynamics (eqs. (10)–(14)).

The forward system (11) is ẋ1 = x2, ẋ2 = u(x, λ) with u = D + λ(A − D) (10); the
backward system (12) is its time reversal (NOTES item 4). Both are integrated with
the path coordinate s as the independent variable and y = ṡ² as the state:

    dy/ds = 2 u(s, √y).

Because ṡ > 0 in the interior of X the orbits are the same curves as those of (11)
and (12) in time, but they do not stall as ṡ → 0 (the lower boundary C_l = 0 is
crossed transversally), and a boundary of R_ε becomes a function of s with dense
output. The integrator is adaptive (DOP853 by default) and boundary hits are located
exactly by event root finding on the dense output; time along a trajectory, where
needed, is recovered as t = ∫ ds / ṡ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import OdeSolution, solve_ivp
from scipy.optimize import brentq

from .errors import IntegrationError
from .problem import Problem

Array = NDArray[np.float64]
EndReason = Literal["upper", "lower", "start", "stop"]


@dataclass(frozen=True)
class IntegrationOptions:
    """Tolerances of the trajectory integrator.

    ``rtol``/``atol`` apply to y = ṡ² (defaults 1e-10 / 1e-10: boundary values
    accurate to about 1e-9 relative); ``method`` is any explicit
    :func:`scipy.integrate.solve_ivp` method; ``max_step`` bounds the step in s.
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    method: str = "DOP853"
    max_step: float = 0.05


@dataclass(frozen=True)
class Trajectory:
    """A backward extreme trajectory T_b(x0, λ) (14), from s_start down to s_end.

    ``end`` says where it stopped: ``"upper"`` (hit V^u at its left end),
    ``"lower"`` (hit V^l), ``"start"`` (reached s = 0) or ``"stop"`` (reached the
    requested s_stop > 0).
    """

    lam: float
    s_start: float
    s_end: float
    sd_start: float
    sd_end: float
    end: EndReason
    solution: OdeSolution = field(repr=False)
    s_steps: Array = field(repr=False)

    @property
    def s_lo(self) -> float:
        return self.s_end

    @property
    def s_hi(self) -> float:
        return self.s_start

    def sd(self, s: Array) -> Array:
        """ṡ along the trajectory at ``s`` in [s_end, s_start]."""
        y = np.atleast_2d(self.solution(np.asarray(s, dtype=float)))[0]
        return np.sqrt(np.maximum(y, 0.0))

    def knots(self, per_step: int = 4) -> Array:
        """Integrator steps refined ``per_step`` times: points to tabulate at."""
        st = np.sort(self.s_steps)
        if st.size < 2:
            return st
        frac = np.linspace(0.0, 1.0, per_step + 1)[:-1]
        pts = (st[:-1, None] + np.diff(st)[:, None] * frac[None, :]).ravel()
        return np.append(pts, st[-1])


def _rhs(problem: Problem, lam: float):
    def fun(s: float, y: Array) -> Array:
        sd = math.sqrt(max(float(y[0]), 0.0))
        D, A = problem.accel_point(s, sd)
        u = D + lam * (A - D)
        if not np.isfinite(u):
            raise IntegrationError(f"non-finite acceleration at s = {s:.9g}, sd = {sd:.6g}")
        return np.array([2.0 * u])
    return fun


def _first_exit_on_grid(problem: Problem, sol: OdeSolution, s0: float, s_end: float,
                        end: EndReason) -> tuple[EndReason, float]:
    """Check the dense output against X on the problem's boundary table.

    The integrator tests events only at its steps, so a boundary feature narrower
    than a step (a bump of a lower curve, a dip of an upper one) can be stepped over.
    Returns the first exit, going left from s0, found on the table's grid and refined
    by Brent's method, or the integrator's own end if the grid finds none before it.
    """
    grid, lo_sq, up_sq = problem.boundary_table()
    inside = (grid > s_end) & (grid < s0)
    if not inside.any():
        return end, s_end
    g = grid[inside][::-1]
    y = sol(g)[0]
    up = up_sq[inside][::-1]
    lo = lo_sq[inside][::-1]
    tol = 1e-10 * np.maximum(np.where(np.isfinite(up), up, 1.0), 1.0)
    above = y > up + tol
    below = y < lo - tol
    bad = above | below
    if not bad.any():
        return end, s_end
    k = int(np.argmax(bad))
    side: EndReason = "upper" if above[k] else "lower"
    right = s0 if k == 0 else float(g[k - 1])
    f = (lambda s: float(sol(s)[0]) - problem.boundary_sq_point("upper", s)) if side == "upper" \
        else (lambda s: float(sol(s)[0]) - problem.boundary_sq_point("lower", s))
    a, b = float(g[k]), right
    fa, fb = f(a), f(b)
    if fa * fb < 0:
        root = float(brentq(f, a, b, xtol=1e-14))
    else:  # starts on the boundary: keep the outside grid point's neighbour
        root = b
    return side, root


def integrate_backward(problem: Problem, s0: float, sd0: float, lam: float,
                       s_stop: float = 0.0,
                       options: IntegrationOptions = IntegrationOptions()) -> Trajectory:
    """Integrate T_b((s0, sd0), λ) towards smaller s until it leaves X or s = s_stop.

    The trajectory ends where it first meets V^u (ṡ = C_u(s)) or V^l (ṡ = C_l(s))
    from inside X, located by root finding on the integrator's dense output.
    """
    if not s0 > s_stop:
        raise IntegrationError(f"backward trajectory needs s0 > s_stop, got {s0} <= {s_stop}")

    def hit_upper(s: float, y: Array) -> float:
        return float(y[0] - problem.boundary_sq_point("upper", s))

    def hit_lower(s: float, y: Array) -> float:
        return float(y[0] - problem.boundary_sq_point("lower", s))

    hit_upper.terminal = True  # type: ignore[attr-defined]
    hit_upper.direction = 1.0  # type: ignore[attr-defined]
    hit_lower.terminal = True  # type: ignore[attr-defined]
    hit_lower.direction = -1.0  # type: ignore[attr-defined]
    sol = solve_ivp(_rhs(problem, lam), (s0, s_stop), [sd0 * sd0], method=options.method,
                    rtol=options.rtol, atol=options.atol, max_step=options.max_step,
                    events=(hit_upper, hit_lower), dense_output=True)
    if sol.status < 0:
        raise IntegrationError(f"integration from s = {s0:.9g} failed: {sol.message}")
    end: EndReason
    if sol.status == 1 and sol.t_events[0].size:
        end, s_end = "upper", float(sol.t_events[0][0])
    elif sol.status == 1 and sol.t_events[1].size:
        end, s_end = "lower", float(sol.t_events[1][0])
    else:
        end, s_end = ("start" if s_stop <= 0.0 else "stop"), float(s_stop)
    end, s_end = _first_exit_on_grid(problem, sol.sol, s0, s_end, end)
    y_end = float(sol.sol(s_end)[0])
    return Trajectory(lam=lam, s_start=s0, s_end=s_end, sd_start=sd0,
                      sd_end=float(np.sqrt(max(y_end, 0.0))), end=end,
                      solution=sol.sol, s_steps=np.asarray(sol.t, dtype=float))
