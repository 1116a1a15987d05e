"""The boundary table: X on a uniform grid of [0, 1], computed once per problem.

The integrators check trajectories against it so that a boundary feature narrower than
an integration step is not stepped over; the kink search and the scan of the condition
S of the reach-avoid set read its candidates, active columns and slopes.
"""

from __future__ import annotations

from typing import Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from .._util.rows import row_max, row_min
from ..engine.sets import NativeColumns, columns_for
from ..model.dynamics import DynamicsSlope, PathSample
from ..tolerances import SCAN_GAP_RTOL
from .candidates import BoundaryColumns, Candidates, Side, active

Array = NDArray[np.float64]
_A = TypeVar("_A", bound=np.ndarray)


class TableSource(Protocol):
    """What a table needs from the problem's evaluator
    (:class:`~kinoreach.xset.evaluator.Evaluator`)."""

    candidates: Candidates

    def sample(self, s: Array) -> PathSample: ...
    def table_slopes(self, side: Side, table: BoundaryTable
                     ) -> tuple[PathSample, Array, Array]: ...


def _read_only(a: _A) -> _A:
    a.setflags(write=False)  # shared by every caller
    return a


class BoundaryTable:
    """The candidates of X at ``n`` uniform points of [0, 1] (spacing 1/(n − 1), the
    scan grid), and what is derived from them, each computed on first use and kept.

    Parameters
    ----------
    xset
        The problem's strategy (:mod:`kinoreach.xset.closed_form`).
    n
        Number of points.
    """

    def __init__(self, xset: TableSource, n: int) -> None:
        self.xset = xset
        self.n = n
        s = np.linspace(0.0, 1.0, n)
        #: the native candidate columns of X (:mod:`kinoreach.engine.sets`), or None
        #: where the reference evaluates them (its results are the same bit for bit)
        self.native: NativeColumns | None = columns_for(xset)
        if self.native is not None and not self.native.covers(s):
            self.native = None
        #: d/ds of M, C, g there (set by the closed-form strategy when it needs them)
        self.derivatives: DynamicsSlope | None = None
        self._envelopes: tuple[Array, Array, Array] | None = None
        self._slopes: dict[str, tuple[PathSample, Array, Array]] = {}
        self._active: dict[str, NDArray[np.intp]] = {}
        if self.native is None:
            #: the path sample at the table's points
            self.sample: PathSample = xset.sample(s)
            #: the candidate columns there
            self.columns: BoundaryColumns = xset.candidates.columns(self.sample)
            return
        # one native call: the cache's values, the columns, C_l², C_u² and the active
        # columns at every point (the slopes are native too: :meth:`with_slope`)
        tab = self.native.table(s)
        self.sample = PathSample.from_stacked(s, tab["values"])
        self.columns = BoundaryColumns(upper=tab["upper"], lower=tab["lower"])
        self._envelopes = (_read_only(s.copy()), _read_only(tab["lo_sq"]),
                           _read_only(tab["up_sq"]))
        self._active = {side: _read_only(np.asarray(tab[f"active_{side}"], dtype=np.intp))
                        for side in ("upper", "lower")}

    def envelopes(self) -> tuple[Array, Array, Array]:
        """``(s, C_l², C_u²)`` at the table's points (read-only)."""
        if self._envelopes is None:
            cols = self.columns
            self._envelopes = (_read_only(self.sample.s.copy()),
                               _read_only(row_max(cols.lower)),
                               _read_only(row_min(cols.upper)))
        return self._envelopes

    def active(self, side: Side) -> NDArray[np.intp]:
        """Index of the active candidate of C_u (or C_l) at each point (read-only)."""
        if side not in self._active:
            self._active[side] = _read_only(active(self.columns.side(side), side))
        return self._active[side]

    def with_slope(self, side: Side) -> tuple[PathSample, Array, Array]:
        """``(sample, C, right dC/ds)`` of C_u (or C_l) at the table's points."""
        if side not in self._slopes:
            nat = columns_for(self.xset) if self.native is not None else None
            if nat is not None and nat.covers_slopes(self.sample.s):  # the same values
                c, m = nat.boundary_slopes(self.sample.s, side, "right")
                self._slopes[side] = (self.sample, c, m)
            else:
                self._slopes[side] = self.xset.table_slopes(side, self)
        return self._slopes[side]

    def scan_points(self, lo: float, hi: float) -> tuple[Array, NDArray[np.intp]]:
        """Points of the table strictly inside (lo, hi) and their rows; where fewer
        than three fall inside, three equally spaced points instead (rows −1)."""
        s = self.sample.s
        gap = SCAN_GAP_RTOL * max(1.0, abs(hi))
        idx = np.arange(np.searchsorted(s, lo + gap, "right"), np.searchsorted(s, hi - gap))
        if idx.size >= 3:
            return s[idx], idx
        return np.linspace(lo, hi, 5)[1:-1], np.full(3, -1)
