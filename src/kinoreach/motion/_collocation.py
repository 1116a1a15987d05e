"""The closed loop in s, vectorised: Gauss collocation on the controller's own knots.

With y = ṡ² the forward system (11) is dy/ds = F(s, y) = 2 (D + λ (A − D)). For the
Theorem 1 controller (:class:`~kinoreach.motion.control.ActuationController`) λ is smooth
between the knots of its table (Z_u², Z_l² are cubics there) and kinked at every knot;
D and A are smooth between the switches of their active rows. An adaptive time
stepper meets every knot as a kink and shrinks its step at each (tens of thousands of
steps on a planner path). Here the grid in s is fixed beforehand: the controller's
knots, the dynamics cache's panel ends and a largest spacing ``H_MAX``, so every
interval is smooth but for switches of the active rows and of λ's clipping. Those are
found after a solve (the mode, i.e. active rows and clipping, differs between
neighbouring stages), located by a 16-section search on the collocation polynomial and made
nodes of the grid; pieces where Z = √(cubic) is steep (Z_l leaving 0), y varies
fast, or the active D or A varies like a pole (next to a zero of a row's inertia,
D_i, A_i ~ 1/M_i) are split evenly (``KINK_SPLIT``, at most ``KINK_LEVELS`` times; y,
D and A on the first guess before the solve, then on the solution).

On each interval the 2-stage Gauss method (order 4, A-stable) is solved for the whole
grid at once by Newton's method: linearised at the current stage values, each interval
is y_{k+1} = Φ_k y_k + ψ_k with its stages Y = y_k p + q, so one sweep is a first-order
linear recurrence (a blocked prefix scan) and a few vectorised evaluations; D_i and A_i
are affine in y for constant limits, so the rows' coefficients are evaluated once per
stage and reused by every sweep. The problem is causal, so Newton converges from the
start of a window on; a window keeps its converged prefix and the next starts there
(first guess: the same solve on a grid thinned by ``COARSE``). Time is
t = ∫ ds / ṡ by the same Gauss rule; the state between nodes comes from the
collocation polynomial. Leaving X is checked at every stage (D ≤ A there, and
C_l, C_u exactly where that is close, a row lost its inertia, or the problem has
state limits) and located by bisection.

Only used where this is exact in form (constant torque limits with a dynamics cache,
an :class:`~kinoreach.motion.control.ActuationController` or
:class:`~kinoreach.motion.control.ConstantController`) and ṡ stays above ``SD_FLOOR``; the
caller (:func:`kinoreach.simulate`) integrates the rest in time.

The right-hand side F, its derivative and the modes are
:mod:`~kinoreach.motion._collocation_field`; the grid, its even splits and the rows of
a refined grid :mod:`~kinoreach.motion._collocation_grid`; here the Newton solve, the
switches of mode, the first guess, the ends of a phase and the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..flow import _exact as frozen
from ..tolerances import COLLOCATION_NEWTON_RTOL as NEWTON_RTOL
from . import _native
from ._collocation_field import _Field, _Rows
from ._collocation_grid import (
    _A,
    _C,
    KINK_LEVELS,
    _bounds_vary,
    _even_cuts,
    _fast,
    _grid,
    _insert,
    _split_bounds,
    _split_fast,
    _split_steep,
    _stages,
)

Array = NDArray[np.float64]

#: ṡ below which the run is integrated in time (in s, dt/ds = 1/ṡ and dF/dy ~ 1/ṡ
#: grow without bound); above 2 SD_FLOOR it is integrated in s
SD_FLOOR = 1e-2
#: bisections locating where the run leaves X inside an interval (to 2^-30 of it)
BISECTIONS = 30
#: a switch of mode is located by rounds of a search on this many points inside its
#: bracket (16-section: 8 rounds reach 2^-32 of the interval, as 32 bisections would;
#: the order-2 error of a kink off by that is ~1e-19 of the interval's)
SECTIONS = 15
SECTION_ROUNDS = 8
#: the first guess of a window comes from its grid thinned by this factor
COARSE = 16
#: sweeps per window before the window is halved
NEWTON_SWEEPS = 12
#: after two sweeps, a sweep covers at most this many intervals, or four times the
#: last advances of the converged prefix if more
MIN_SPAN = 512
#: intervals per window of the first Newton solve
WINDOW = 4096


def applies(problem, controller) -> bool:
    """Whether the vectorised s-integration is exact in form for this pair."""
    return getattr(controller, "tabulated", False) and frozen.applies(problem)


def _scan(phi: Array, psi: Array, y0: float) -> Array:
    """y_0 = y0, y_{k+1} = φ_k y_k + ψ_k for all k: a blocked prefix scan (Hillis–Steele
    inside blocks of 64, the blocks chained in order)."""
    n = phi.size
    B = 64
    nb = -(-n // B)
    flat_a = np.ones(nb * B)
    flat_b = np.zeros(nb * B)
    flat_a[:n], flat_b[:n] = phi, psi
    a, b = flat_a.reshape(nb, B), flat_b.reshape(nb, B)
    k = 1
    while k < B:  # (a, b)_i ∘ (a, b)_{i-k}: a_i a_{i-k}, a_i b_{i-k} + b_i
        b[:, k:] = a[:, k:] * b[:, :-k] + b[:, k:]
        a[:, k:] = a[:, k:] * a[:, :-k]
        k *= 2
    # block starts: y at the start of block j
    starts = np.empty(nb)
    y = y0
    A_end, B_end = a[:, -1].tolist(), b[:, -1].tolist()
    for j in range(nb):
        starts[j] = y
        y = A_end[j] * y + B_end[j]
    out = (a * starts[:, None] + b).ravel()[:n]
    return np.concatenate([[y0], out])


@dataclass
class _Solution:
    """Gauss stages of a grid: nodes ``s`` (n+1,), node values ``y`` (n+1,), stage
    values ``Y`` (n, 2) and slopes ``F`` (n, 2)."""

    s: Array
    y: Array
    Y: Array
    F: Array
    mode: NDArray[np.intp]
    D: Array
    A: Array


def _newton(field: _Field, s: Array, rows: _Rows, y0: float, guess: Array
            ) -> _Solution | None:
    """Solve the Gauss collocation equations on the grid ``s`` from y(s[0]) = y0;
    ``guess`` (n, 2) stage values. The run is causal, so Newton converges from the
    start on: the result covers the longest prefix of intervals that converged (all
    of them, or fewer after NEWTON_SWEEPS sweeps); None if not even the first did."""
    h_all = np.diff(s)
    if field.native:
        return _native_newton(field, s, h_all, rows, y0, guess)
    n = h_all.size
    Y = guess.copy()
    last = np.full(n, np.inf)
    y_all = np.empty(n + 1)
    y_all[0] = y0
    F_all, mode_all = np.empty((n, 2)), np.empty((n, 2), dtype=np.intp)
    D_all, A_all = np.empty((n, 2)), np.empty((n, 2))
    done = 0
    hi = n
    advances = [n, n]
    for sweep in range(NEWTON_SWEEPS):
        # the converged prefix stays: each sweep works on the intervals after it, and
        # once the front of convergence moves slowly (the guess is off ahead of it
        # until the front arrives) only on a few times its last advances ahead
        lo = done
        if sweep >= 2:
            hi = min(n, lo + max(MIN_SPAN, 4 * max(advances[-2:])))
        h = h_all[lo:hi]
        r = rows.slice(2 * lo, 2 * hi)
        Yw = Y[lo:hi]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            F, J, mode, D, A = field.evaluate(r, Yw.ravel())
            m = h.size
            F, J = F.reshape(m, 2), J.reshape(m, 2)
            F_all[lo:hi], mode_all[lo:hi] = F, mode.reshape(m, 2)
            D_all[lo:hi], A_all[lo:hi] = D.reshape(m, 2), A.reshape(m, 2)
            g = F - J * Yw
            # (I − h A diag J) Y = y_k e + h A g, a 2×2 system per interval
            m11 = 1.0 - h * _A[0, 0] * J[:, 0]
            m12 = -h * _A[0, 1] * J[:, 1]
            m21 = -h * _A[1, 0] * J[:, 0]
            m22 = 1.0 - h * _A[1, 1] * J[:, 1]
            det = m11 * m22 - m12 * m21
            r1 = h * (_A[0, 0] * g[:, 0] + _A[0, 1] * g[:, 1])
            r2 = h * (_A[1, 0] * g[:, 0] + _A[1, 1] * g[:, 1])
            p1, p2 = (m22 - m12) / det, (m11 - m21) / det
            q1, q2 = (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det
            phi = 1.0 + 0.5 * h * (J[:, 0] * p1 + J[:, 1] * p2)
            psi = 0.5 * h * (g[:, 0] + g[:, 1] + J[:, 0] * q1 + J[:, 1] * q2)
            y = _scan(phi, psi, float(y_all[lo]))
            new = np.stack([y[:-1] * p1 + q1, y[:-1] * p2 + q2], axis=1)
            d = np.abs(new - Yw)
            change = np.maximum(d[:, 0], d[:, 1])
            # the error left after this sweep: the change itself, or change² / last
            # once Newton converges fast (from the contraction of the last two)
            prev = last[lo:hi]
            rho = np.where((prev > 0) & (prev < np.inf), change / prev, 1.0)
            left = np.where(rho < 0.5, change * rho / (1.0 - rho), change)
            ok = left <= NEWTON_RTOL * np.maximum(np.abs(new[:, 0]), np.abs(new[:, 1]))  # nan: False
        y_all[lo + 1:hi + 1] = y[1:]
        bad = np.flatnonzero(~ok)
        done = hi if bad.size == 0 else lo + int(bad[0])
        advances.append(done - lo)
        # where the iterate is not finite or not positive, keep the last one
        Y[lo:hi] = np.where(np.isfinite(new) & (new > 0.0), new, Yw)
        last[lo:hi] = change
        if done == n:
            break
    if done == 0:
        return None
    # node values: the scan's (Newton's update of y_{k+1} = y_k + h (F1 + F2) / 2, off
    # by the square of the change); F, D, A, mode at the previous iterate (for the
    # dense output and the checks: off by J · change, not accumulated)
    k = done
    return _Solution(s[:k + 1], y_all[:k + 1], Y[:k], F_all[:k], mode_all[:k], D_all[:k],
                     A_all[:k])


def _native_newton(field: _Field, s: Array, h: Array, rows: _Rows, y0: float, guess: Array
                   ) -> _Solution | None:
    """:func:`_newton` by the compiled engine (closed_loop.hpp: the same operations)."""
    level = float(field.controller.level) if field.constant else None
    done, y, Y, F, mode, D, A = _native.newton(rows, h, y0, guess, level, NEWTON_SWEEPS,
                                               MIN_SPAN, NEWTON_RTOL)
    if done == 0:
        return None
    k = done
    return _Solution(s[:k + 1], y[:k + 1], Y[:k], F[:k], mode[:k], D[:k], A[:k])


def _collocation_y(sol: _Solution, k: NDArray[np.intp], theta: Array) -> Array:
    """The collocation polynomial of interval k at s_k + θ h_k."""
    h = sol.s[k + 1] - sol.s[k]
    F1, F2 = sol.F[k, 0], sol.F[k, 1]
    c1, c2 = _C
    return sol.y[k] + h * (F1 * theta + (F2 - F1) * (0.5 * theta * theta - c1 * theta) / (c2 - c1))


def _kinks(field: _Field, sol: _Solution, kink: NDArray[np.bool_]
           ) -> tuple[Array, NDArray[np.bool_]]:
    """Where the mode switches (the s of each) by a 16-section search on the
    collocation polynomial (one switch per interval and pass), and the intervals with
    y varying too fast (to be split evenly)."""
    m = sol.mode
    s = sol.s
    h = np.diff(s)
    inner = m[:, 0] != m[:, 1]
    across = (m[:-1, 1] != m[1:, 0]) & ~kink[1:-1]
    # the bracket of each switch: (interval, θ_lo, θ_hi, mode at θ_lo)
    k_in = np.flatnonzero(inner)
    k_ac = np.flatnonzero(across & ~inner[:-1] & ~inner[1:])
    ks, lo, hi, mlo = [k_in], [np.full(k_in.size, _C[0])], [np.full(k_in.size, _C[1])], \
        [m[k_in, 0]]
    if k_ac.size:  # which side of node k + 1: its own mode decides
        r = field.rows(s[k_ac + 1])
        node_mode = field.evaluate(r, sol.y[k_ac + 1])[2]
        left = node_mode != m[k_ac, 1]  # the switch is in interval k, after its stage 2
        kk = np.where(left, k_ac, k_ac + 1)
        ks.append(kk)
        lo.append(np.where(left, _C[1], 0.0))
        hi.append(np.where(left, 1.0, _C[0]))
        mlo.append(np.where(left, m[k_ac, 1], node_mode))
    k = np.concatenate(ks)
    th_lo, th_hi, mode_lo = np.concatenate(lo), np.concatenate(hi), np.concatenate(mlo)
    k, first = np.unique(k, return_index=True)
    th_lo, th_hi, mode_lo = th_lo[first], th_hi[first], mode_lo[first]
    if k.size:
        # (SECTIONS + 1)-section search: each round evaluates SECTIONS points of every
        # bracket at once and keeps the cell where the mode first differs
        frac = np.arange(1, SECTIONS + 1) / (SECTIONS + 1)
        kk = np.repeat(k, SECTIONS)
        rows_k = np.arange(k.size)
        for _ in range(SECTION_ROUNDS):
            th = th_lo[:, None] + (th_hi - th_lo)[:, None] * frac
            r = field.rows(s[kk] + h[kk] * th.ravel())
            mode = field.evaluate(r, _collocation_y(sol, kk, th.ravel()))[2]
            differs = mode.reshape(k.size, SECTIONS) != mode_lo[:, None]
            first = np.where(differs.any(axis=1), differs.argmax(axis=1), SECTIONS)
            th_lo, th_hi = (np.where(first > 0, th[rows_k, np.maximum(first - 1, 0)], th_lo),
                            np.where(first < SECTIONS, th[rows_k, np.minimum(first, SECTIONS - 1)],
                                     th_hi))
    cut = s[k] + h[k] * th_hi
    ok = (cut > s[k]) & (cut < s[k + 1])
    fast_y = _fast(h, np.column_stack([sol.Y, sol.y[:-1], sol.y[1:]]), sol.F)
    fast_y |= _bounds_vary(sol.mode, sol.D, sol.A)
    return cut[ok], fast_y


def _refine(field: _Field, sol: _Solution, rows: _Rows, kink: NDArray[np.bool_],
            y0: float) -> tuple[_Solution | None, _Rows, NDArray[np.bool_], bool]:
    """One pass: nodes at the switches of mode, even splits where y varies fast, and
    the solution again from the first changed interval on. Returns the solution, its
    rows and kink-node marks, and whether anything changed."""
    cuts, fast_y = _kinks(field, sol, kink)
    even = _even_cuts(sol.s, fast_y)
    if cuts.size + even.size == 0:
        return sol, rows, kink, False
    s_old = sol.s
    s, new_rows, changed, parent = _insert(s_old, rows, np.concatenate([cuts, even]), field)
    if not changed.any():  # every cut was a node already
        return sol, rows, kink, False
    rows = new_rows
    new_kink = np.isin(s, cuts) | np.isin(s, s_old[kink])
    f = int(np.argmax(changed))  # the first changed interval: the prefix is kept
    st = _stages(s).reshape(-1, 2)
    pk = parent[f:]
    theta = (st[f:] - s_old[pk][:, None]) / (s_old[pk + 1] - s_old[pk])[:, None]
    guess = np.stack([_collocation_y(sol, pk, theta[:, 0]),
                      _collocation_y(sol, pk, theta[:, 1])], axis=1)
    tail_rows = rows.slice(2 * f, 2 * (s.size - 1))
    tail = _newton(field, s[f:], tail_rows, y0 if f == 0 else float(sol.y[f]), guess)
    if tail is None:
        if f == 0:
            return None, rows, new_kink, True
        out = _truncate(sol, f)
    else:
        out = tail if f == 0 else _join([_truncate(sol, f), tail])
    n = out.s.size - 1
    return out, rows.slice(0, 2 * n), new_kink[:n + 1], True


def _band_guess(field: _Field, st: Array, s0: float, y0: float, slope: float) -> Array:
    """Stage values ``st`` (any shape) guessed ahead of (s0, y0): for the Theorem 1
    controller, the same relative place between its boundaries as at s0 (they carry
    the shape of R_ε, which the run follows); else the line of the last slope."""
    line = np.maximum(y0 + slope * (st - s0), 0.25 * y0)
    if field.constant:
        return line
    zu, zl = field.controller.inner_boundaries(np.concatenate([[s0], st.ravel()]))
    width = zl[0] - zu[0]
    if not width < 0.0:
        return line
    lam = min(max((math.sqrt(max(y0, 0.0)) - zu[0]) / width, 0.0), 1.0)  # y0 < 0: a coarse end
    sd = (zu[1:] + lam * (zl[1:] - zu[1:])).reshape(st.shape)
    return np.where(sd > 0.0, sd * sd, line)


def _predictor(field: _Field, s: Array, y0: float, slope: float) -> Callable[[Array], Array]:
    """A first guess of stage values on the grid ``s`` (and any refinement of it), as a
    function of the stage points: the collocation solution on every COARSE-th node
    (kinks and all: a guess); where that fails or the grid is short,
    :func:`_band_guess`."""
    s0 = float(s[0])
    if s.size < 8 * COARSE:
        return lambda st: _band_guess(field, st, s0, y0, slope)
    sc = np.append(s[:-1:COARSE], s[-1])
    st_c = _stages(sc)
    coarse = _newton(field, sc, field.rows(st_c), y0,
                     _band_guess(field, st_c.reshape(-1, 2), s0, y0, slope))
    if coarse is None:
        return lambda st: _band_guess(field, st, s0, y0, slope)
    sol = coarse  # perhaps a prefix of the coarse grid
    end = float(sol.s[-1])

    def guess(st: Array) -> Array:
        k = np.clip(np.searchsorted(sol.s, st, side="right") - 1, 0, sol.s.size - 2)
        theta = np.minimum((st - sol.s[k]) / (sol.s[k + 1] - sol.s[k]), 1.0)
        inside = _collocation_y(sol, k, theta)
        past = _band_guess(field, st, end, float(sol.y[-1]), float(sol.F[-1, 1]))
        return np.where(st <= end, inside, past)

    return guess


def _join(parts: list[_Solution]) -> _Solution:
    return _Solution(np.concatenate([parts[0].s] + [p.s[1:] for p in parts[1:]]),
                     np.concatenate([parts[0].y] + [p.y[1:] for p in parts[1:]]),
                     *(np.concatenate([getattr(p, f) for p in parts])
                       for f in ("Y", "F", "mode", "D", "A")))


@dataclass(frozen=True)
class SPhase:
    """A stretch of the run integrated in s: nodes s, y = ṡ², times t, and the
    collocation polynomial for the state between them."""

    sol: _Solution
    t: Array
    t_end: float

    def state(self, t: Array) -> tuple[Array, Array]:
        sol, tn = self.sol, self.t
        k = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, tn.size - 2)
        h = sol.s[k + 1] - sol.s[k]
        dt = tn[k + 1] - tn[k]
        theta = np.clip((t - tn[k]) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)
        target = t - tn[k]
        for _ in range(6):  # Newton on t(θ) = t_k + h ∫_0^θ dτ / √y
            g1 = _collocation_y(sol, k, theta * _C[0])
            g2 = _collocation_y(sol, k, theta * _C[1])
            tt = 0.5 * h * theta * (1.0 / np.sqrt(g1) + 1.0 / np.sqrt(g2))
            yt = _collocation_y(sol, k, theta)
            theta = np.clip(theta - (tt - target) * np.sqrt(yt) / h, 0.0, 1.0)
        y = _collocation_y(sol, k, theta)
        s = sol.s[k] + h * theta
        sd = np.sqrt(np.maximum(y, 0.0))
        end = t >= tn[-1]
        s[end], sd[end] = sol.s[-1], math.sqrt(max(sol.y[-1], 0.0))
        return s, sd


@dataclass(frozen=True)
class Outcome:
    """How an s-phase ended: ``"arc"`` (reached s_end), ``"slow"`` (ṡ fell below
    SD_FLOOR: continue in time), ``"left_upper"``, ``"left_lower"``, ``"timeout"``, or
    ``"failed"`` (Newton did not converge: continue in time); the end state."""

    reason: str
    t: float
    s: float
    sd: float


def run(problem, controller, loop, t0: float, s0: float, sd0: float, s_end: float,
        t_max: float, leave_tol: float, native: bool = False) -> tuple[SPhase | None, Outcome]:
    """Integrate from (s0, ṡ0) at t0 in s up to ``s_end`` (or an earlier end, see
    :class:`Outcome`). The phase is None if it ended before its first interval.
    ``native``: the right-hand side by the compiled engine (the same values)."""
    field = _Field(problem, controller, loop, native)
    grid = _grid(field, s0, s_end)
    parts: list[_Solution] = []
    y0 = sd0 * sd0
    at = s0
    window = WINDOW
    slope = 0.0
    outcome: Outcome | None = None
    while at < s_end:
        i = int(np.searchsorted(grid, at, side="right"))
        s = np.concatenate([[at], grid[i:i + window]])
        s = _split_steep(field, s)  # steep pieces of λ's boundaries: split first
        predict = _predictor(field, s, y0, slope)
        s = _split_fast(s, predict)
        rows = field.rows(_stages(s))
        s, rows, guess = _split_bounds(field, s, rows, predict)
        sol = _newton(field, s, rows, y0, guess)
        if sol is not None:
            rows = rows.slice(0, 2 * (sol.s.size - 1))
        kink = np.zeros(s.size if sol is None else sol.s.size, dtype=bool)
        for _ in range(KINK_LEVELS):
            if sol is None:
                break
            sol, rows, kink, changed = _refine(field, sol, rows, kink, y0)
            if not changed:
                break
        if sol is None:
            if window > 16:
                window //= 2
                continue
            outcome = Outcome("failed", 0.0, at, math.sqrt(max(y0, 0.0)))
            break
        # ends inside the window: ṡ below the floor, leaving X
        cut, reason = _first_end(field, sol, leave_tol)
        if cut is not None:
            sol = _truncate(sol, cut)
            if sol.s.size > 1:
                parts.append(sol)
            outcome = Outcome(reason, 0.0, float(sol.s[-1]), math.sqrt(max(sol.y[-1], 0.0)))
            if reason.startswith("left_") and sol.s.size > 1:
                cross = _crossing(field, sol, leave_tol)
                k_last = np.array([sol.s.size - 2])
                outcome = Outcome(reason, cross, float(sol.s[-2] + cross * (sol.s[-1] - sol.s[-2])),
                                  float(np.sqrt(max(_collocation_y(sol, k_last,
                                                                   np.array([cross]))[0], 0.0))))
            break
        parts.append(sol)
        full = sol.s[-1] == s[-1]
        at = float(sol.s[-1])
        y0 = float(sol.y[-1])
        slope = float(sol.F[-1, 1])
        window = min(2 * window, 65536) if full else max(16, window // 2)
    if not parts:  # ended before its first interval: at (t0, s0, ṡ0)
        reason = "failed" if outcome is None else outcome.reason
        return None, Outcome(reason, t0, s0, sd0)
    sol = _join(parts)
    h = np.diff(sol.s)
    t = t0 + np.concatenate([[0.0], np.cumsum(0.5 * h * (1.0 / np.sqrt(sol.Y[:, 0])
                                                            + 1.0 / np.sqrt(sol.Y[:, 1])))])
    if outcome is None:
        outcome = Outcome("arc", 0.0, float(sol.s[-1]), math.sqrt(max(sol.y[-1], 0.0)))
    t_end = float(t[-1])
    if outcome.reason.startswith("left_"):  # X was left inside the last interval, at θ
        last = np.array([sol.s.size - 2])
        theta = np.array([outcome.t])  # θ was passed in the time field
        h_last = float(sol.s[-1] - sol.s[-2])
        g1 = _collocation_y(sol, last, theta * _C[0])
        g2 = _collocation_y(sol, last, theta * _C[1])
        t_end = float(t[-2] + 0.5 * h_last * theta[0]
                      * (1.0 / np.sqrt(g1[0]) + 1.0 / np.sqrt(g2[0])))
    if t_end > t_max:
        k = int(np.searchsorted(t, t_max, side="right"))
        sol = _truncate(sol, k)
        t = t[:k + 1]
        phase = SPhase(sol, t, t_max)
        s_t, sd_t = phase.state(np.array([t_max]))
        return phase, Outcome("timeout", t_max, float(s_t[0]), float(sd_t[0]))
    return SPhase(sol, t, t_end), Outcome(outcome.reason, t_end, outcome.s, outcome.sd)


def _crossing(field: _Field, sol: _Solution, leave_tol: float) -> float:
    """θ in the last interval where the state leaves X (the criterion of the events
    of the time integration), by bisection on the collocation polynomial."""
    k = np.array([sol.s.size - 2])
    s_k, h = float(sol.s[-2]), float(sol.s[-1] - sol.s[-2])

    def outside(theta: float) -> bool:
        y = float(_collocation_y(sol, k, np.array([theta]))[0])
        c_l, c_u = field.problem.constraint_bounds([s_k + theta * h])
        sd = math.sqrt(max(y, 0.0))
        return bool(sd > c_u[0] * (1.0 + leave_tol)
                    or sd < c_l[0] - leave_tol * max(float(c_u[0]), 1.0))

    lo, hi = 0.0, 1.0
    if outside(lo):
        return 0.0
    if not outside(hi):  # the stage was outside, the end is not: bracket at the stages
        hi = float(_C[1]) if outside(float(_C[1])) else float(_C[0])
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if outside(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _truncate(sol: _Solution, k: int) -> _Solution:
    """The first k intervals."""
    return _Solution(sol.s[:k + 1], sol.y[:k + 1], sol.Y[:k], sol.F[:k], sol.mode[:k],
                     sol.D[:k], sol.A[:k])


def near_state_limits(problem, smp, y: Array) -> NDArray[np.bool_]:
    """States (``smp.s``, √y) within 1e-6 of one of the problem's state limits' own
    bounds on ṡ², or past it, or where such a bound is nan."""
    out = np.zeros(y.size, dtype=bool)
    model, data = problem.xset.candidates.model, problem.xset.candidates.data
    for lim in problem.limits:
        for bound, upper in ((lim.upper_sq(model, data, smp), True),
                             (lim.lower_sq(model, data, smp), False)):
            if bound.size:
                b = bound.reshape(y.size, -1)
                b = b.min(axis=1) if upper else b.max(axis=1)
                with np.errstate(invalid="ignore"):
                    near = y >= b * (1.0 - 1e-6) if upper else y <= b * (1.0 + 1e-6)
                out |= near | np.isnan(b)
    return out


def _first_end(field: _Field, sol: _Solution, leave_tol: float) -> tuple[int | None, str]:
    """The first interval whose end the phase stops at: a stage with ṡ below the floor
    (the interval before it), or a stage outside X (the interval containing it)."""
    Y = sol.Y
    slow = np.flatnonzero((Y < (SD_FLOOR ** 2)).any(axis=1))
    k_slow = int(slow[0]) if slow.size else None
    # X: D ≤ A at every stage (the torque rows), checked exactly against C_u, C_l
    # (with leave_tol) where D > A − slack, a row lost its inertia or the problem
    # has state limits
    D, A = sol.D, sol.A
    slack = 1e-6 * (np.abs(D) + np.abs(A) + 1.0)
    suspect = ((D > A - slack) | ~np.isfinite(D) | ~np.isfinite(A)).ravel()
    problem = field.problem
    if problem.limits:  # the state limits' own candidates, near or past their bound
        suspect |= near_state_limits(problem, problem.sample(_stages(sol.s)), Y.ravel())
    idx = np.flatnonzero(suspect)
    k_left, why = None, ""
    if idx.size:
        s_st = _stages(sol.s)[idx]
        sd_st = np.sqrt(np.maximum(Y.ravel()[idx], 0.0))
        c_l, c_u = field.problem.constraint_bounds(s_st)
        up = sd_st > c_u * (1.0 + leave_tol)
        low = sd_st < c_l - leave_tol * np.maximum(c_u, 1.0)
        out = np.flatnonzero(up | low)
        if out.size:
            j = int(out[0])
            k_left, why = int(idx[j]) // 2 + 1, "left_upper" if up[j] else "left_lower"
    if k_slow is not None and (k_left is None or k_slow < k_left):
        return k_slow, "slow"
    if k_left is not None:
        return k_left, why
    return None, ""

