"""Kinks of C_u and C_l: the s-values where the active candidate changes."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

from .._util.roots import illinois
from ..engine.sets import NativeColumns, columns_for
from ..errors import IntegrationError
from ..model.limits import StateLimit
from ..tolerances import KINK_XTOL, TIE_FLOOR, TIE_RTOL
from .candidates import Side, active, tied
from .evaluator import Evaluator
from .table import BoundaryTable

Array = NDArray[np.float64]

#: sub-grid of one round of :func:`bisect_switch` (each round shrinks a bracket 64-fold)
_SWITCH_FRACTIONS = np.linspace(0.0, 1.0, 65)[1:-1]
#: every grid cell where the active candidate changes is checked on this sub-grid for
#: more changes: a third candidate can be active inside one cell (a piece a fraction
#: of the grid spacing wide), and with only the cell's two end candidates the interval
#: it bounds gets the wrong label (I_in for an I_out). A cell with several changes is
#: handled on its sub-grid as the grid is, at most _CELL_DEPTH times
_CELL_FRACTIONS = np.arange(1, 17) / 17
_CELL_DEPTH = 2
#: how far from a kink the candidates on either side of it are looked at (see
#: :func:`_missed_switches`)
_KINK_PROBE = 4 * KINK_XTOL
#: rounds of :func:`_missed_switches` and switches in a row of :func:`_chain`, at most
#: (more is a search that does not converge: an IntegrationError)
_MAX_CHAIN = 64
#: switches :func:`_missed_switches` may add to one search, at most (the cases seen
#: need a few dozen; more is an active candidate that flips at round-off between
#: candidates not recognised as one curve: an IntegrationError, not hours of bisection)
_MAX_MISSED = 512
#: rounds of :func:`bisect_switch`, at most: each shrinks a bracket 64-fold, so [0, 1]
#: reaches KINK_XTOL in 8, and a bracket that has not by then does not narrow
_MAX_BISECT_ROUNDS = 16


class KinkSource:
    """The evaluations the kink search makes at points off the table: the candidate
    columns of one side, their active candidate, the difference of two pair candidates
    and the inertia of a row. From the native kernels (:mod:`kinoreach.engine.sets`,
    the same values bit for bit) where the evaluator has them and the cache covers the
    points, else from the evaluator itself."""

    def __init__(self, xset: Evaluator, native: NativeColumns | None = None,
                 same: NDArray[np.intp] | None = None) -> None:
        self.xset = xset
        self.native = native
        self.layout = xset.layout
        #: ``same[k]``: the lowest column whose curve is column k's on the interval
        #: searched (:func:`coincident_columns`), None where every column is its own
        self.same = same

    def label(self, k: NDArray[np.intp]) -> NDArray[np.intp]:
        """The active candidates ``k`` with coincident columns named by one of them."""
        return k if self.same is None else self.same[k]

    def _nat(self, s: Array) -> NativeColumns | None:
        return self.native if self.native is not None and self.native.covers(s) else None

    def columns(self, side: Side, s: Array) -> Array:
        nat = self._nat(s)
        if nat is not None:
            return nat.columns(s, side)
        return self.xset.candidates.side(side, self.xset.sample(s))

    def active(self, side: Side, s: Array) -> NDArray[np.intp]:
        nat = self._nat(s)
        if nat is not None:
            return self.label(nat.active(s, side))
        return self.label(active(self.xset.candidates.side(side, self.xset.sample(s)), side))

    def pair_difference(self, side: Side, s: Array, ka: NDArray[np.intp],
                        kb: NDArray[np.intp]) -> Array:
        nat = self._nat(s)
        if nat is not None and side == "upper" and self.layout.is_pair(side, ka).all() \
                and self.layout.is_pair(side, kb).all():
            return nat.pair_difference(s, ka, kb)
        return self.xset.pair_difference(side, s, ka, kb)

    def crossings(self, side: Side, a: Array, b: Array, fa: Array, fb: Array,
                  ka: NDArray[np.intp], kb: NDArray[np.intp]) -> Array:
        """Where candidate ``ka`` crosses ``kb`` in each bracket (to KINK_XTOL)."""
        nat = self._nat(np.concatenate([a, b]))
        if nat is not None and side == "upper" and self.layout.is_pair(side, ka).all() \
                and self.layout.is_pair(side, kb).all():
            return nat.pair_difference_roots(a, b, fa, fb, ka, kb, KINK_XTOL)
        return illinois(lambda x, k: self.pair_difference(side, x, ka[k], kb[k]), a, b, fa, fb,
                        xtol=KINK_XTOL)

    def inertia_zeros(self, a: Array, b: Array, fa: Array, fb: Array,
                      rows: NDArray[np.intp]) -> Array:
        """The zero of M of row ``rows[k]`` in each bracket (to KINK_XTOL)."""
        nat = self._nat(np.concatenate([a, b]))
        if nat is not None:
            return nat.row_inertia_roots(a, b, fa, fb, rows, KINK_XTOL)
        return illinois(lambda x, k: self.row_inertia(x, rows[k]), a, b, fa, fb,
                        xtol=KINK_XTOL)

    def shared_zero_inertia(self, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                            kb: NDArray[np.intp]) -> Array:
        """:meth:`kinoreach.xset.closed_form.ClosedForm.shared_zero_inertia` (where the
        torque pairs ``ka`` → ``kb`` of C_u switch at a zero of M_m of a joint m they
        share; nan elsewhere), the inertia from the native kernels."""
        nat = self._nat(np.concatenate([a, b]))
        if nat is None or side != "upper":
            return self.xset.shared_zero_inertia(side, a, b, ka, kb)
        out = np.full(a.size, np.nan)
        both = self.layout.is_pair(side, ka) & self.layout.is_pair(side, kb)
        ia, ja = self.layout.pair_joints(ka)
        ib, jb = self.layout.pair_joints(kb)
        # each bracket's shared rows in increasing order: the first whose M changes
        # sign between the ends is the joint
        pairs = [(k, m) for k in np.flatnonzero(both).tolist()
                 for m in sorted({int(ia[k]), int(ja[k])} & {int(ib[k]), int(jb[k])})]
        if not pairs:
            return out
        kk = np.array([k for k, _ in pairs])
        mm = np.array([m for _, m in pairs])
        Ma, Mb = nat.row_inertia(a[kk], mm), nat.row_inertia(b[kk], mm)
        joint = np.full(a.size, -1)
        f_a, f_b = np.zeros(a.size), np.zeros(a.size)
        for k, m, va, vb in zip(kk.tolist(), mm.tolist(), Ma.tolist(), Mb.tolist()):
            if joint[k] < 0 and va * vb < 0:
                joint[k], f_a[k], f_b[k] = m, va, vb
        on = np.flatnonzero(joint >= 0)
        if on.size:
            out[on] = nat.row_inertia_roots(a[on], b[on], f_a[on], f_b[on], joint[on],
                                            KINK_XTOL)
        return out

    def row_inertia(self, s: Array, rows: NDArray[np.intp]) -> Array:
        """M of row ``rows[i]`` at ``s[i]`` (:class:`~kinoreach.xset.rows.AffineRows`)."""
        nat = self._nat(s)
        if nat is not None:
            return nat.row_inertia(s, rows)
        return self.xset.candidates.rows.sample(self.xset.sample(s)).M[np.arange(s.size), rows]


def find_kinks(xset: Evaluator, table: BoundaryTable, limits: Sequence[StateLimit], side: Side,
               lo: float, hi: float) -> Array:
    """s-values in (lo, hi) where the active candidate of C_u (or C_l) changes.

    The active candidate is found on the grid of ``table`` and at ``lo`` and ``hi``,
    and on a sub-grid of every cell where it changes (:data:`_CELL_FRACTIONS`: a cell
    with several changes is searched on its sub-grid); each change is located by root
    finding (to :data:`KINK_XTOL`) on the difference of the two candidates, or at a zero
    of the inertia of a joint both share, or by bisection where the switch went through
    a third candidate; the zeros of inertia inside cells whose ends have the same torque
    pair are kinks too (:func:`hidden_zero_inertia`); where the candidate just right of
    any of these kinks is not the one left of the next, the switches between are found
    too (:func:`_missed_switches`); breakpoints of the state limits' table curves that
    are active are added. Candidates that are one curve on the grid and between its
    points (:func:`coincident_columns`) are one candidate throughout.

    Raises
    ------
    IntegrationError
        A search for switches does not end (:func:`_missed_switches`, :func:`_chain`,
        :func:`bisect_switch`).
    """
    if not hi > lo:
        return np.empty(0)
    src = KinkSource(xset, columns_for(xset))
    inner, rows = table.scan_points(lo, hi)
    grid = np.concatenate([[lo], inner, [hi]])
    inertia = xset.candidates.rows.sample  # M of every row: torques, then accelerations
    if rows[0] >= 0:  # the table's rows between the two ends
        ends_smp = xset.sample(np.array([lo, hi]))
        ends = xset.candidates.side(side, ends_smp)
        ends_M = inertia(ends_smp).M
        M_grid = np.concatenate([ends_M[:1], inertia(table.sample.take(rows)).M, ends_M[1:]])
        tab = table.columns.side(side)
        act = np.concatenate([active(ends[:1], side), table.active(side)[rows],
                              active(ends[1:], side)])

        def cols(i: NDArray[np.intp]) -> Array:  # candidates at grid points i
            out = tab[rows[np.clip(i - 1, 0, rows.size - 1)]]
            out[i == 0], out[i == grid.size - 1] = ends[0], ends[1]
            return out
    else:
        smp_all = xset.sample(grid)
        cols_all = xset.candidates.side(side, smp_all)
        M_grid = inertia(smp_all).M
        act = active(cols_all, side)

        def cols(i: NDArray[np.intp]) -> Array:
            return cols_all[i]
    every = np.arange(grid.size)
    same = coincident_columns(cols(every), side)
    if same is not None:  # confirmed between the grid points too
        mid = 0.5 * (grid[1:] + grid[:-1])
        same = coincident_columns(np.concatenate([cols(every), src.columns(side, mid)]), side)
    src.same = same
    act = src.label(act)
    out = _switch_kinks(src, side, grid, act, cols)
    out += hidden_zero_inertia(src, side, grid, act, M_grid).tolist()
    out += _missed_switches(src, side, grid, act, out)
    for index, lim in enumerate(limits):
        bps = lim.breakpoints()
        if bps.size == 0:
            continue
        col = xset.layout.single_column(side, index)
        if col is None:
            continue
        for b in bps[(bps > lo) & (bps < hi)]:
            if src.active(side, np.array([b]))[0] == col:
                out.append(float(b))
    return np.unique(np.asarray(out, dtype=float))


def coincident_columns(cols: Array, side: Side) -> NDArray[np.intp] | None:
    """Columns that are one curve at every point of ``cols`` (rows: points, columns:
    candidates), as ``same[k]``, the lowest column tied with column k (within
    :data:`~kinoreach.tolerances.TIE_RTOL`, or equal) at every point; None where no two
    columns are. Only columns at the envelope somewhere are compared.

    Two limits that bound the same quantity, as the velocity limits of two joints whose
    path derivatives are equal up to sign (a spline through waypoints that move them by
    opposite amounts) with equal limits, are one curve to rounding: the active candidate
    flips between them at round-off, each flip would be a "kink" and the search for the
    switches between them would not end. Named by one column, they are one candidate.
    """
    _, close = tied(cols, side)
    near = np.flatnonzero(close.any(axis=0))
    if near.size < 2:
        return None
    c = cols[:, near]
    with np.errstate(invalid="ignore"):
        gap = np.abs(c[:, :, None] - c[:, None, :])
        scale = np.maximum(np.maximum(np.abs(c)[:, :, None], np.abs(c)[:, None, :]), TIE_FLOOR)
        close = (gap <= TIE_RTOL * scale) & np.isfinite(gap)  # an inf is tied to itself only
        one = (close | (c[:, :, None] == c[:, None, :])).all(axis=0)
    if np.count_nonzero(one) == near.size:  # only the diagonal
        return None
    same = np.arange(cols.shape[1])
    same[near] = near[np.argmax(one, axis=1)]
    return same


def _switch_kinks(src: KinkSource, side: Side, grid: Array, act: NDArray[np.intp],
                  cols: Callable[[NDArray[np.intp]], Array], depth: int = 0) -> list[float]:
    """The changes of the active candidate ``act`` between the points of ``grid``
    (``cols(i)``: the candidates at grid points ``i``), each cell with a change checked
    on its sub-grid first (see :func:`find_kinks`)."""
    out: list[float] = []
    switch = np.flatnonzero(act[1:] != act[:-1])
    if switch.size and depth < _CELL_DEPTH:
        a, b = grid[switch], grid[switch + 1]
        sub = a[:, None] + (b - a)[:, None] * _CELL_FRACTIONS[None, :]
        sub_cols = src.columns(side, sub.ravel())
        m = _CELL_FRACTIONS.size
        seq = np.column_stack([act[switch], src.label(active(sub_cols, side)).reshape(-1, m),
                               act[switch + 1]])
        multi = np.count_nonzero(seq[:, 1:] != seq[:, :-1], axis=1) > 1
        for c in np.flatnonzero(multi).tolist():
            k = switch[c:c + 1]
            cell = np.concatenate([cols(k), sub_cols[c * m:(c + 1) * m], cols(k + 1)])
            out += _switch_kinks(src, side, np.concatenate([a[c:c + 1], sub[c], b[c:c + 1]]),
                                 seq[c], cell.__getitem__, depth + 1)
        switch = switch[~multi]
    if switch.size:
        ka, kb = act[switch], act[switch + 1]
        r = np.arange(switch.size)
        c_a, c_b = cols(switch), cols(switch + 1)
        with np.errstate(invalid="ignore"):
            fa = c_a[r, ka] - c_a[r, kb]
            fb = c_b[r, ka] - c_b[r, kb]
        crossing = np.isfinite(fa) & np.isfinite(fb) & (fa * fb < 0)
        idx = np.flatnonzero(crossing)
        if idx.size:
            out += src.crossings(side, grid[switch[idx]], grid[switch[idx] + 1], fa[idx],
                                 fb[idx], ka[idx], kb[idx]).tolist()
        other = np.flatnonzero(~crossing)
        if other.size:
            a_o, b_o = grid[switch[other]], grid[switch[other] + 1]
            # the active pair is relabelled where a joint they share loses its inertia
            zero = src.shared_zero_inertia(side, a_o, b_o, ka[other], kb[other])
            out += zero[np.isfinite(zero)].tolist()
            rest = ~np.isfinite(zero)
            # the switch went through a third candidate: bisect on "still ka active"
            if rest.any():
                out += bisect_switch(src, side, a_o[rest], b_o[rest], ka[other][rest]).tolist()
    return out


def _missed_switches(src: KinkSource, side: Side, grid: Array, act: NDArray[np.intp],
                     kinks: Sequence[float]) -> list[float]:
    """Switches of the active candidate that the search of :func:`_switch_kinks` left
    out: the candidate just right of each kink found (:data:`_KINK_PROBE` away) must
    be the one just left of the next kink, or at the next grid point; where it is not,
    the switches in between are found one after the other by :func:`_chain`. (A cell
    whose switch went through other candidates gets one kink from :func:`bisect_switch`
    or from a crossing of its end candidates; a chain of switches far narrower than the
    sub-grid, as at a stub of a chord-knot spline, then keeps all but that one hidden,
    and where C_u peaks at a hidden switch (S changes sign there) the I_out after the
    peak would be labelled I_in. A chain may also end at a zero of inertia, found by
    :func:`hidden_zero_inertia` with the same pair at both ends of its cell: the chain
    before it is found only if that kink is among ``kinks``.) An IntegrationError
    after :data:`_MAX_CHAIN` rounds or :data:`_MAX_MISSED` switches."""
    out: list[float] = []
    found = np.unique(np.asarray(kinks, dtype=float))
    lo, hi = float(grid[0]), float(grid[-1])
    for _ in range(_MAX_CHAIN):
        probe = np.concatenate([found - _KINK_PROBE, found + _KINK_PROBE])
        probe = probe[(probe > lo) & (probe < hi)]
        if not probe.size:
            return out
        pts = np.concatenate([grid, probe])
        order = np.argsort(pts, kind="stable")
        pts = pts[order]
        acts = np.concatenate([act, src.active(side, probe)])[order]
        change = np.flatnonzero(acts[1:] != acts[:-1])
        inside = np.searchsorted(found, pts[change + 1], "left") - \
            np.searchsorted(found, pts[change], "right")
        miss = change[inside == 0]
        if not miss.size:
            return out
        a, b, ka, kb = pts[miss], pts[miss + 1], acts[miss], acts[miss + 1]
        if len(out) + miss.size > _MAX_MISSED:
            break
        out += _chain(src, side, a, b, ka, kb, _MAX_MISSED - len(out))
        found = np.unique(np.concatenate([found, out]))
    raise _unsettled(side, a, b, ka, kb, f"{len(out)} switches found between the kinks of "
                     f"[{lo:.12g}, {hi:.12g}] and {a.size} still missed")


def _unsettled(side: Side, a: Array, b: Array, ka: NDArray[np.intp], kb: NDArray[np.intp],
               what: str) -> IntegrationError:
    """The error of a search for switches of the active candidate that does not end:
    ``what`` happened, the first bracket left is ``[a[0], b[0]]``."""
    return IntegrationError(
        f"kink search on C_{side[0]}: {what} (the first between s = {a[0]:.15g} and "
        f"{b[0]:.15g}, candidate {int(ka[0])} active at the left, {int(kb[0])} at the "
        f"right); the active candidate does not settle")


def _chain(src: KinkSource, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
           kb: NDArray[np.intp], budget: int = _MAX_MISSED) -> list[float]:
    """The switches from ``ka`` (active at a) to ``kb`` (active at b) in each [a, b]:
    where ka stops being active (:func:`bisect_switch`), then where the candidate
    after it stops, and so on until kb is reached; an IntegrationError after
    :data:`_MAX_CHAIN` switches in a row or ``budget`` switches in all."""
    out: list[float] = []
    for _ in range(_MAX_CHAIN):
        x, right = bisect_switch(src, side, a, b, ka, bracket=True)
        out += x.tolist()
        after = src.active(side, right)
        more = (after != kb) & (after != ka) & (right < b)
        if not more.any():
            return out
        a, b, ka, kb = right[more], b[more], after[more], kb[more]
        if len(out) + a.size > budget:
            raise _unsettled(side, a, b, ka, kb, f"more than {budget} switches in chains")
    raise _unsettled(side, a, b, ka, kb, f"more than {_MAX_CHAIN} switches in a row")


def hidden_zero_inertia(src: KinkSource, side: Side, grid: Array, act: NDArray[np.intp],
                        M_grid: Array) -> Array:
    """Zeros of M_i or M_j inside grid cells whose ends have the same active torque
    pair (i, j) of C_u (rows i, j of :class:`~kinoreach.xset.rows.AffineRows`:
    ``M_grid`` has a column per row, an acceleration row's "inertia" being q'_j): the
    pair is relabelled there and back between the grid points (near-stops of planner
    splines put zero-inertia points 1e-5 apart), so each such zero is a kink where the
    slope of C_u and the sign of S may change. Located to :data:`KINK_XTOL` on M_m;
    none where no joint of the active pair changes sign."""
    if side != "upper" or grid.size < 2:
        return np.empty(0)
    same = np.flatnonzero(act[1:] == act[:-1])
    same = same[src.layout.is_pair(side, act[same])]
    if not same.size:
        return np.empty(0)
    i, j = src.layout.pair_joints(act[same])
    cells, joints = [], []
    for m in (i, j):
        flip = M_grid[same, m] * M_grid[same + 1, m] < 0.0
        cells.append(same[flip])
        joints.append(m[flip])
    cell, joint = np.concatenate(cells), np.concatenate(joints)
    if not cell.size:
        return np.empty(0)
    return src.inertia_zeros(grid[cell], grid[cell + 1], M_grid[cell, joint],
                             M_grid[cell + 1, joint], joint)


@overload
def bisect_switch(src: KinkSource, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                  bracket: Literal[False] = ...) -> Array: ...
@overload
def bisect_switch(src: KinkSource, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                  bracket: Literal[True]) -> tuple[Array, Array]: ...
def bisect_switch(src: KinkSource, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                  bracket: bool = False) -> Array | tuple[Array, Array]:
    """Where candidate ``ka`` stops being the active one in each [a, b] (vectorised):
    rounds of 65-point sub-grids, each shrinking the bracket 64-fold, to :data:`KINK_XTOL`;
    with ``bracket`` also the right end of the last bracket (the first point found where
    ka is not active). An IntegrationError where a bracket has not narrowed after
    :data:`_MAX_BISECT_ROUNDS` rounds."""
    a, b = a.copy(), b.copy()
    frac = _SWITCH_FRACTIONS
    rows = np.arange(a.size)
    for _ in range(_MAX_BISECT_ROUNDS):
        if not np.max(b - a, initial=0.0) > KINK_XTOL:
            break
        pts = a[:, None] + (b - a)[:, None] * frac[None, :]
        act = src.active(side, pts.ravel())
        still = act.reshape(pts.shape) == ka[:, None]
        first = np.where(still.all(axis=1), frac.size, np.argmin(still, axis=1))
        new_a = np.where(first > 0, pts[rows, np.maximum(first - 1, 0)], a)
        new_b = np.where(first < frac.size, pts[rows, np.minimum(first, frac.size - 1)], b)
        if np.array_equal(new_a, a) and np.array_equal(new_b, b):
            break  # no representable progress
        a, b = new_a, new_b
    else:
        if np.max(b - a, initial=0.0) > KINK_XTOL:
            k = int(np.argmax(b - a))
            raise IntegrationError(
                f"kink search on C_{side[0]}: the switch from candidate {int(ka[k])} in "
                f"[{a[k]:.15g}, {b[k]:.15g}] did not narrow to {KINK_XTOL:g} in "
                f"{_MAX_BISECT_ROUNDS} rounds of bisection")
    return (0.5 * (a + b), b) if bracket else 0.5 * (a + b)
