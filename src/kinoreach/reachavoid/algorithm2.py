"""Algorithm 2 of the paper, extend(V, [(x_end)_1, (x_start)_1], λ, ε).

It builds a boundary Z_u or Z_l of R_ε as a sequence of pieces
(:mod:`kinoreach.flow.pieces`), right to left from the target.

How the loop of Algorithm 2 is run (docs/paper_map.md, typo 7 and departure 4):
the paper visits the intervals I(1), ..., I(L) one at a time and restarts from
y = Q(Z) after each (line 25). Here consecutive intervals are visited in groups:

* while y is on V, every I_in met keeps Z on V (line 9); the run of such intervals
  down to the next I_out is one :class:`BoundaryStretch`;
* at the right end of an I_out, y steps off V by δ (line 21) and T_b(y, λ) is
  integrated once (line 22) across the I_out and the intervals after it until it
  meets V again (lines 12-16: x_int = Q(T_I ∩ V), and Z follows V from there) or
  leaves X through the other boundary or reaches (x_end)_1. Restarting T_b at each
  interval end, as the paper does (lines 11, 18, 25), gives the same curve: the
  backward flow with constant λ is unique (Lemma 3);
* where that trajectory meets V again within SAWTOOTH_LENGTH of s (a sawtooth of
  tiny ones: C steeper than the flow just inside it), the curve C ∓ δ is followed
  while it is viable, and T_b starts from its left end (docs/paper_map.md, departure 17:
  a fallback, as Definition 5 is split at path knots, where most sawtooths came from);
  where it is not, each following tooth starts SAWTOOTH_GROWTH times further below V
  than the one before (up to half the slice width), so a run of teeth takes a number of
  trajectories logarithmic in its length over ε, not proportional to 1/ε; each is a
  trajectory of the backward flow from inside X, lower than the paper's: R_ε only
  shrinks there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..engine.sets import NativeColumns, columns_for
from ..errors import IntegrationError
from ..flow.backward import integrate_backward
from ..flow.extreme import ExtremeTrajectory
from ..flow.options import IntegrationOptions
from ..flow.pieces import BoundaryStretch, Piece
from ..tolerances import (
    LEFT_LIMIT_DELTA_FRACTION,
    LEFT_LIMIT_STEP,
    OFFSET_SCAN_POINTS,
    ROOT_XTOL,
    SAWTOOTH_GROWTH,
    SAWTOOTH_GROWTH_MAX,
    SAWTOOTH_LENGTH,
)
from ..xset.candidates import inward
from ..xset.problem import Problem, Side
from .condition import BoundaryInterval, _condition, classify_boundary

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Sweep:
    """One boundary of R_ε (Z_u or Z_l), built right to left.

    ``pieces`` starts with ``first`` (T_u* or T_l*) followed by what Algorithm 2 added;
    ``intervals`` are the I_in / I_out of the stretch it extended along (empty if it
    did not run); ``end`` / ``s_end`` say where the last piece stops: ``"upper"``,
    ``"lower"`` (it meets V^u / V^l there), ``"start"`` (s = 0) or ``"stop"`` (the
    requested (x_end)_1 > 0).
    """

    side: Side
    pieces: tuple[Piece, ...]
    first: ExtremeTrajectory
    intervals: tuple[BoundaryInterval, ...]
    end: str
    s_end: float


def _next_out_right_end(intervals: Sequence[BoundaryInterval], cur: float) -> float | None:
    """Right end of the nearest I_out at or left of ``cur`` (cur itself if inside one)."""
    best: float | None = None
    for iv in intervals:
        if iv.kind != "out" or iv.s_lo >= cur - 1e-12:
            continue
        q = min(iv.s_hi, cur)
        if best is None or q > best:
            best = q
    return best


def unextended(first: ExtremeTrajectory, side: Side) -> Sweep:
    """Z = T* as it is: the boundary Algorithm 1 does not extend (lines 9, 12, 17, 21)."""
    return Sweep(side=side, pieces=(first,), first=first, intervals=(), end=first.end,
                 s_end=float(first.s_end))


def extend(problem: Problem, side: Side, first: ExtremeTrajectory, s_stop: float, eps: float,
           options: IntegrationOptions, n_scan: int, max_pieces: int = 10000) -> Sweep:
    """T* ∪ extend(V, [s_stop, (x_start)_1], λ, ε): Algorithm 2 after ``first``.

    Parameters
    ----------
    problem
        The planning problem.
    side
        ``"upper"`` (V = V^u, used with λ = 0) or ``"lower"`` (V = V^l, λ = 1).
    first
        T_u* or T_l*; its left end is x_start. Algorithm 2 runs only if that end is on
        V (``first.end == side``) right of ``s_stop``; otherwise Z = ``first``.
    s_stop
        (x_end)_1, where the extension stops.
    eps
        ε of Algorithm 2 (the offset δ = ∓ε, line 1), reduced to half the slice width
        where X is thinner than 2ε (docs/paper_map.md, departure 5).
    options
        Integrator tolerances.
    n_scan
        Density of the grid on which kinks and roots of S are looked for.
    max_pieces
        Safety bound on the number of pieces.

    Returns
    -------
    Sweep
        The boundary ``first`` ∪ Z.

    Raises
    ------
    IntegrationError
        A trajectory from an I_out makes no progress, or there are more than
        ``max_pieces`` pieces.
    """
    lam = first.lam  # λ of line 1: 0 on V^u, 1 on V^l (docs/paper_map.md, typo 1)
    if not (first.end == side and first.s_end > s_stop):
        return unextended(first, side)
    pieces: list[Piece] = [first]  # Alg. 2, l. 3 (Z = ∅, after T*)
    intervals = classify_boundary(problem, side, s_stop, first.s_end, n_scan)  # Def. 5
    tangents = np.unique([e for iv in intervals for e in (iv.s_lo, iv.s_hi)])
    cur = first.s_end  # Alg. 2, l. 5: y = x_start on V
    grow = 1.0  # δ of the next start in units of ε: > 1 on a run of teeth (SAWTOOTH_GROWTH)
    for _ in range(max_pieces):  # Alg. 2, l. 6
        # Alg. 2, l. 7-9: y on V and I(i) in I_in: Z follows V over the run of I_in
        # intervals down to the next I_out (or to (x_end)_1)
        q = _next_out_right_end(intervals, cur)
        stop_here = q is None or q <= s_stop
        q_eff = s_stop if q is None or stop_here else float(q)
        if cur > q_eff:
            pieces.append(BoundaryStretch(side, q_eff, cur))  # Alg. 2, l. 9 (l. 15)
            grow = 1.0
        if stop_here:  # Alg. 2, l. 6: out of intervals
            return Sweep(side=side, pieces=tuple(pieces), first=first,
                         intervals=tuple(intervals), end="start" if s_stop <= 0 else "stop",
                         s_end=float(s_stop))
        # Alg. 2, l. 19-21: I(i) in I_out with y on V: step off V by δ = ∓ε (l. 1)
        sd_start, delta = _start_off_boundary(problem, side, q_eff, grow * eps)  # l. 21
        # Alg. 2, l. 22 (and l. 11, 18 for the I_in it crosses): T_b(y, λ)
        traj = integrate_backward(problem, q_eff, sd_start, lam, s_stop, options, tangents)
        grow = 1.0
        if traj.end == side and q_eff - traj.s_end < SAWTOOTH_LENGTH:
            traj, offset = _tooth(problem, side, intervals, q_eff, delta, traj, lam, s_stop,
                                  options, tangents, n_scan)
            if offset is not None:
                pieces.append(offset)
            else:  # Γ is not viable: the next tooth starts further below V
                grow = min(delta / eps * SAWTOOTH_GROWTH, SAWTOOTH_GROWTH_MAX)
        pieces.append(traj)  # Alg. 2, l. 23 (l. 16: T_int, l. 18)
        if traj.end != side:  # left X through the other boundary, or reached s_stop
            return Sweep(side=side, pieces=tuple(pieces), first=first,
                         intervals=tuple(intervals), end=traj.end, s_end=float(traj.s_end))
        if traj.s_end >= q_eff - 1e-13:
            raise IntegrationError(f"extend on V^{side[0]}: no progress at s = {q_eff:.12g}")
        cur = traj.s_end  # Alg. 2, l. 12-13, 25: y = x_int = Q(T_I ∩ V), back on V
    raise IntegrationError(f"extend on V^{side[0]}: more than {max_pieces} pieces")


def _tooth(problem: Problem, side: Side, intervals: Sequence[BoundaryInterval], q: float,
           delta: float, traj: ExtremeTrajectory, lam: float, s_stop: float,
           options: IntegrationOptions, tangents: Array, n_scan: int
           ) -> tuple[ExtremeTrajectory, BoundaryStretch | None]:
    """A trajectory ``traj`` of line 22 from C(q) ∓ δ that met V again within
    SAWTOOTH_LENGTH (a tooth of a sawtooth): the offset stretch Γ = C ∓ δ where it is
    viable left of ``q`` and the trajectory from its left end (docs/paper_map.md,
    departure 17), or ``traj`` itself and None where Γ is not viable next to q."""
    s_off = _offset_extent(problem, side, _out_start(intervals, q), q, delta, n_scan)
    if not s_off < traj.s_end:
        return traj, None
    c_off = float(np.sqrt(max(float(problem.boundary_sq(side, [s_off])[0]), 0.0)))
    return (integrate_backward(problem, s_off, inward(c_off, side, delta), lam, s_stop,
                               options, tangents),
            BoundaryStretch(side, s_off, q, delta))


def _start_off_boundary(problem: Problem, side: Side, q: float, eps: float
                        ) -> tuple[float, float]:
    """ṡ of y − δ (Alg. 2, l. 21) at s = q, the right end of an I_out: C_u(q) − δ on
    V^u, C_l(q) + δ on V^l, with |δ| = ε, at most half the slice width (docs/paper_map.md,
    departure 5); and |δ|. The trajectory runs left from q, so where C has a step at q
    (a knot of a chord-knot spline) its left limit, taken :data:`LEFT_LIMIT_STEP` to the
    left, is used when it is inside by more than :data:`LEFT_LIMIT_DELTA_FRACTION` δ:
    otherwise the start would lie outside X just left of q and T_b make no progress.
    C(q) is the limit from the left where q is a path breakpoint (the end of an I_out
    there, Definition 5 being split at them)."""
    at = np.array([q, q - LEFT_LIMIT_STEP]) if q - LEFT_LIMIT_STEP >= 0.0 else np.array([q])
    nat = columns_for(problem.xset)
    if nat is not None and nat.covers(at):  # the same values, natively
        lo_sq, up_sq = nat.bounds_sq(at, "left")
        problem.check_nonempty(at, lo_sq, up_sq)
    else:
        lo_sq, up_sq = problem.bounds_sq_at(problem.xset.one_sided_sample(at, "left"))
    c_lo, c_up = np.sqrt(lo_sq), np.sqrt(up_sq)
    delta = min(eps, 0.5 * float(c_up[0] - c_lo[0]))  # |δ|, at most half the slice width
    if at.size > 1:
        left_lo, left_up = float(c_lo[1]), float(c_up[1])
        tol = LEFT_LIMIT_DELTA_FRACTION * delta
        if side == "upper" and left_up < c_up[0] - tol:
            return min(left_up - delta, float(c_up[0]) - delta), delta
        if side == "lower" and left_lo > c_lo[0] + tol:
            return max(left_lo + delta, float(c_lo[0]) + delta), delta
    return inward(float((c_up if side == "upper" else c_lo)[0]), side, delta), delta


def _out_start(intervals: Sequence[BoundaryInterval], q: float) -> float:
    """The left end of the I_out whose right end (or inside) is ``q``."""
    return min((iv.s_lo for iv in intervals
                if iv.kind == "out" and iv.s_lo < q <= iv.s_hi + 1e-12), default=q)


def _offset_viable(problem: Problem, side: Side, s: Array, delta: float) -> NDArray[np.bool_]:
    """Where the curve Γ = C_u − δ (C_l + δ) is viable: condition (21) for Γ, S ≤ 0 with
    Γ in place of C (on Z_u the full deceleration D then stays below Γ forward, D ≤
    Γ Γ'; on Z_l the full acceleration above it), and Γ inside the slice of X."""
    nat = columns_for(problem.xset)
    if nat is not None and nat.covers_slopes(s):  # the same values, natively
        return _offset_viable_native(problem, nat, side, s, delta)
    smp, c, m = problem.boundary_with_slope(side, s, "right")
    gamma = inward(c, side, delta)
    other = np.sqrt(np.maximum(problem.boundary_sq("lower" if side == "upper" else "upper",
                                                   s), 0.0))
    with np.errstate(invalid="ignore"):
        inside = gamma >= other if side == "upper" else gamma <= other
        return np.isfinite(c) & inside & (_condition(problem, side, smp, gamma, m) <= 0.0)


def _offset_viable_native(problem: Problem, nat: NativeColumns, side: Side, s: Array,
                          delta: float) -> NDArray[np.bool_]:
    """:func:`_offset_viable` from the native kernels (the same values)."""
    c, m = nat.boundary_slopes(s, side, "right")
    gamma = inward(c, side, delta)
    lo, up = nat.bounds_sq(s, "right")
    if np.isnan(lo).any() or np.isnan(up).any():  # as Problem.boundary_sq
        problem.check_nonempty(s, lo, up)
    other = np.sqrt(np.maximum(lo if side == "upper" else up, 0.0))
    with np.errstate(invalid="ignore"):
        inside = gamma >= other if side == "upper" else gamma <= other
        return np.isfinite(c) & inside & (nat.condition_curve(s, gamma, m, side) <= 0.0)


def _offset_extent(problem: Problem, side: Side, lo: float, hi: float, delta: float,
                   n_scan: int) -> float:
    """The left end s_off ≥ ``lo`` of the longest stretch [s_off, hi) of the I_out
    [lo, hi] on which Γ = C ∓ δ is viable (:func:`_offset_viable`), checked on a grid
    of at least OFFSET_SCAN_POINTS points and the scan grid's density, the last
    failure refined by bisection to ROOT_XTOL; ``hi`` if Γ is not viable next to hi."""
    n = max(OFFSET_SCAN_POINTS, int(np.ceil((hi - lo) * n_scan)))
    # Γ's slope from the right: up to hi, and next to it
    grid = np.append(np.linspace(lo, hi, n + 1)[:-1], hi - min(1e-9, 0.5 * (hi - lo) / n))
    n += 1
    ok = _offset_viable(problem, side, grid, delta)
    if ok.all():
        return lo
    j = int(np.flatnonzero(~ok)[-1])
    if j == n - 1:
        return hi
    a, b = float(grid[j]), float(grid[j + 1])  # a fails, b holds
    while b - a > ROOT_XTOL:
        mid = 0.5 * (a + b)
        if _offset_viable(problem, side, np.array([mid]), delta)[0]:
            b = mid
        else:
            a = mid
    return b
