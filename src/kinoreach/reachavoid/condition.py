"""Condition (21) on the boundary of X, S(x), and the intervals I_in / I_out (Definition 5).

Condition (21), B_v(x) ∩ F(x, u(x)) ≠ ∅ (the tangent cone (19) of X meets the velocity
set (20)), says whether the extreme input keeps a state x on V^u or V^l inside X. It
is checked algebraically through S(x) of the proof of Theorem 1 (docs/paper_map.md,
typo 5): on V^u, S = D(x) − m_u(x1) x2 with the maximum deceleration D; on V^l,
S = m_l(x1) x2 − A(x) with the maximum acceleration A; m is the one-sided slope of the
boundary curve. S ≤ 0: (21) holds (I_in); S > 0: it fails (I_out).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.roots import illinois
from .._util.validation import as_s_array
from ..engine.sets import columns_for
from ..model.dynamics import PathSample
from ..tolerances import END_PROBE, ROOT_XTOL, ZERO_INERTIA_RTOL
from ..xset.candidates import accel_bound, active, inertia_scale
from ..xset.problem import SCAN_POINTS, Problem, Side

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BoundaryInterval:
    """A stretch [s_lo, s_hi] of V^u or V^l where condition (21) holds ("in") or
    fails ("out"). ``s_lo``/``s_hi`` are roots of S or kinks of the boundary."""

    side: Side
    s_lo: float
    s_hi: float
    kind: Literal["in", "out"]


def condition_s(problem: Problem, side: Side, s: ArrayLike, direction: str = "right") -> Array:
    """S(x) at the points x = (s, C(s)) of V^u or V^l: S ≤ 0 iff condition (21) holds.

    Parameters
    ----------
    problem
        The planning problem.
    side
        ``"upper"`` (V^u, S = D(x) − m_u(s) x2) or ``"lower"`` (V^l, S = m_l(s) x2 − A(x)).
    s
        Path coordinates.
    direction
        Which one-sided derivative m of the boundary curve: ``"right"`` (the paper's
        right-derivative) or ``"left"`` (at the right end of a piece that ends at a kink).

    Returns
    -------
    numpy.ndarray
        S at each s; ``-inf`` where the boundary is unbounded (never reached: I_in).

    Notes
    -----
    The paper defines S in the proof of Theorem 1 (i); docs/paper_map.md, typo 5.
    """
    s_arr, _ = as_s_array(s)
    nat = columns_for(problem.xset)
    if nat is not None and side in ("upper", "lower") and direction in ("right", "left") \
            and nat.covers_slopes(s_arr, direction):  # the same values, natively
        return nat.condition_s(s_arr, side, direction)
    return _condition(problem, side, *problem.boundary_with_slope(side, s_arr, direction))


def _condition(problem: Problem, side: Side, smp: PathSample, x2: Array, m: Array) -> Array:
    """S at the boundary states (smp.s, x2) whose boundary slope is m."""
    rows = problem.rows
    bound = accel_bound(rows.sample(smp), x2, rows, "D" if side == "upper" else "A")
    with np.errstate(invalid="ignore"):
        S = bound - m * x2 if side == "upper" else m * x2 - bound  # condition (21) via S(x)
    # an unbounded stretch of C_u is never reached: count it as I_in
    return np.where(np.isfinite(x2), S, -np.inf)


def classify_boundary(problem: Problem, side: Side, s_lo: float, s_hi: float,
                      n_scan: int = SCAN_POINTS, *, at_breakpoints: bool = True
                      ) -> list[BoundaryInterval]:
    """Partition [s_lo, s_hi] of V^u or V^l into I_in / I_out (Definition 5).

    Parameters
    ----------
    problem
        The planning problem.
    side
        ``"upper"`` (V^u) or ``"lower"`` (V^l).
    s_lo, s_hi
        The stretch [(x_end)_1, (x_start)_1] handed to Algorithm 2.
    n_scan
        Density of the scan grid (points per unit of s).
    at_breakpoints
        Split at the path's breakpoints too (the default). False splits at kinks only,
        the labels without that split; the tests of the fallback of docs/paper_map.md,
        departure 17, use it.

    Returns
    -------
    list of BoundaryInterval
        Left to right. Adjacent intervals of the same kind are separate only at kinks
        and path breakpoints; intervals narrower than 1e-13 are dropped.

    Notes
    -----
    The stretch is split where C is not smooth, so that its left and right derivatives
    may differ (docs/paper_map.md, typo 5 and departure 8): at the kinks of the
    boundary (the active candidate changes) and at the path's breakpoints
    (:meth:`kinoreach.Path.breakpoints`: the knots of a spline, where q''' and with it
    the slopes of M, C, g jump, so C has a kink and S a jump). On each smooth piece S is
    continuous, its sign is sampled on the problem's scan grid
    (:meth:`kinoreach.xset.table.BoundaryTable.scan_points`; values on the boundary
    table are computed once per problem) and at the piece's ends (one-sided values at
    kinks and breakpoints), and every sign change is refined to 1e-13 in s by a
    vectorised Illinois iteration that evaluates S only inside the piece. The finite
    number of roots of S is what makes L finite in the proof of Theorem 1 (i).
    """
    if not s_hi > s_lo:
        return []
    breaks = problem.kinks(side, (s_lo, s_hi), n_scan)
    if at_breakpoints:
        breaks = np.union1d(breaks, np.asarray(problem.path.breakpoints(), dtype=float))
    edges = np.concatenate([[s_lo], breaks[(breaks > s_lo) & (breaks < s_hi)], [s_hi]])
    segs = [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b - a > 1e-13]
    if not segs:
        return []
    table = problem.table(n_scan + 1)
    inner = [table.scan_points(a, b) for a, b in segs]
    grids = [np.concatenate([[a], pts, [b]]) for (a, b), (pts, _) in zip(segs, inner)]
    # S on the table rows of the stretch (one contiguous run)
    used = np.concatenate([rows[rows >= 0] for _, rows in inner])
    r0 = int(used.min()) if used.size else 0
    run = slice(r0, int(used.max()) + 1 if used.size else 0)
    smp_t, c_t, m_t = table.with_slope(side)
    S_table = np.empty(0) if not used.size else \
        _condition(problem, side, smp_t.take(run), c_t[run], m_t[run])
    # a piece's active candidate is the one of its first / last table row or, on a
    # piece narrower than the grid, scan point; with it the one-sided values of S at
    # the piece's ends are taken just inside them (:func:`_inside`)
    act_t = table.active(side)
    ref_a = np.array([pts[0] for pts, _ in inner])
    ref_b = np.array([pts[-1] for pts, _ in inner])
    first = np.array([act_t[rows[0]] if rows[0] >= 0 else -1 for _, rows in inner])
    last = np.array([act_t[rows[-1]] if rows[-1] >= 0 else -1 for _, rows in inner])
    narrow = first < 0
    if narrow.any():
        ends = np.concatenate([ref_a[narrow], ref_b[narrow]])
        at_ends = active(problem.xset.candidates.side(side, problem.sample(ends)), side)
        first[narrow], last[narrow] = np.split(at_ends, 2)
    a_s, b_s = np.array([a for a, _ in segs]), np.array([b for _, b in segs])
    S_a = _condition_with(problem, side, _inside(problem, a_s, ref_a), first, "right")
    S_b = _condition_with(problem, side, _inside(problem, b_s, ref_b), last, "left")
    off = [pts[rows < 0] for pts, rows in inner]
    S_off = condition_s(problem, side, np.concatenate(off)) if sum(o.size for o in off) \
        else np.empty(0)
    values, offset = [], 0
    for k, (pts, rows) in enumerate(inner):
        S_in = np.empty(pts.size)
        on = rows >= 0
        S_in[on] = S_table[rows[on] - r0]
        S_in[~on] = S_off[offset:offset + off[k].size]
        offset += off[k].size
        values.append(np.concatenate([[S_a[k]], S_in, [S_b[k]]]))
    changes = [np.flatnonzero((S[1:] > 0) != (S[:-1] > 0)) for S in values]
    brackets = [(k, int(j)) for k, js in enumerate(changes) for j in js]
    roots: dict[tuple[int, int], float] = {}
    if brackets:
        a = np.array([grids[k][j] for k, j in brackets])
        b = np.array([grids[k][j + 1] for k, j in brackets])
        fa = np.array([values[k][j] for k, j in brackets])
        fb = np.array([values[k][j + 1] for k, j in brackets])
        # ±inf (unbounded stretches) would stall the secant: clip to a finite proxy
        big = np.nanmax(np.abs(np.concatenate([fa, fb])[np.isfinite(np.concatenate([fa, fb]))]),
                        initial=1.0)
        def clipped(v: Array) -> Array:
            return np.minimum(np.maximum(v, -10 * big), 10 * big)

        fa, fb = clipped(fa), clipped(fb)
        cand = np.array([first[k] for k, _ in brackets])
        found = _roots_of_s(problem, side, a, b, fa, fb, cand, big, clipped)
        roots = {key: float(r) for key, r in zip(brackets, found)}
    out: list[BoundaryInterval] = []
    for k, ((a0, b0), S) in enumerate(zip(segs, values)):
        cuts = [a0] + [roots[(k, int(j))] for j in changes[k]] + [b0]
        state = bool(S[0] > 0)
        for lo_, hi_ in zip(cuts[:-1], cuts[1:]):
            if hi_ - lo_ > 1e-13:
                out.append(BoundaryInterval(side, float(lo_), float(hi_), "out" if state else "in"))
            state = not state
    return out


def _roots_of_s(problem: Problem, side: Side, a: Array, b: Array, fa: Array, fb: Array,
                cand: NDArray[np.intp], big: float, clipped: Callable[[Array], Array]
                ) -> Array:
    """The roots of S (clipped to ±10 ``big``) in the brackets [a, b] of pieces whose
    active candidates are ``cand``: natively where every candidate is known in closed
    form (the same iteration on the same values), else by
    :func:`~kinoreach._util.roots.illinois` on :func:`_condition_with`."""
    nat = columns_for(problem.xset)
    ends = np.concatenate([a, b])
    if nat is not None and nat.covers(ends) and cand.min() >= 0 \
            and problem.xset.knows_candidate(side, ends, np.concatenate([cand, cand])):
        return nat.condition_roots(a, b, fa, fb, cand, side, big, ROOT_XTOL)
    return illinois(lambda x, idx: clipped(_condition_with(problem, side, x, cand[idx])),
                    a, b, fa, fb)


def _inside(problem: Problem, end: Array, ref: Array) -> Array:
    """Where the one-sided value of S at the end ``end`` of a smooth piece is taken:
    ``end`` moved towards the piece's point ``ref`` by :data:`END_PROBE` (beyond the
    error of a kink's location: at the kink itself the neighbour's candidate may be the
    active one), and by 4, 16, … times that until no row of eq. (1) is of zero inertia
    there that is not at ``ref`` (a kink may be a zero of some M_i, and D drops that row
    over the band |M_i| ≤ ZERO_INERTIA_RTOL · max_j |M_j| about it: D jumps there);
    at most half-way to ``ref``."""
    rows = problem.rows
    nat = columns_for(problem.xset)

    def zero_rows(s: Array) -> NDArray[np.bool_]:  # as in the D of condition (21)
        if nat is not None and nat.covers(s):
            return nat.zero_rows(s)
        absM = np.abs(rows.sample(problem.sample(s)).M)
        return absM <= ZERO_INERTIA_RTOL * inertia_scale(absM, rows.groups)

    span = ref - end
    cap = 0.5 * np.abs(span)
    h = np.minimum(END_PROBE, cap)
    at_ref = zero_rows(ref)
    todo = np.flatnonzero(h > 0.0)
    while todo.size:
        x = end[todo] + np.sign(span[todo]) * h[todo]
        bad = (zero_rows(x) & ~at_ref[todo]).any(axis=1) & (h[todo] < cap[todo])
        todo = todo[bad]
        h[todo] = np.minimum(4.0 * h[todo], cap[todo])
    return end + np.sign(span) * h


def _condition_with(problem: Problem, side: Side, s: Array, cand: NDArray[np.intp],
                    direction: str = "right") -> Array:
    """S at ``s`` on a piece whose active candidate ``cand`` is known (≥ 0), which
    is then the only one evaluated; :func:`condition_s` with one-sided slopes
    (``direction``) where it is not (−1) or not a torque pair of C_u."""
    out = np.empty(s.size)
    known = cand >= 0
    if known.any() and problem.xset.knows_candidate(side, s[known], cand[known]):
        nat = columns_for(problem.xset)
        if nat is not None and nat.covers(s[known]):  # the same values, natively
            out[known] = nat.condition_known(s[known], cand[known], side, direction)
        else:
            out[known] = _condition(problem, side, *problem.xset.known_candidate_with_slope(
                side, s[known], cand[known], direction))
    else:
        known[:] = False
    if not known.all():
        out[~known] = condition_s(problem, side, s[~known], direction)
    return out
