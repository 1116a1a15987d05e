"""The pieces a boundary of R_ε is made of, and their exact evaluation.

A boundary Z_u or Z_l of R_ε is a sequence of pieces, right to left from the target:
extreme trajectories (:class:`~kinoreach.flow.backward.extreme.ExtremeTrajectory`) and
stretches of V^u or V^l (:class:`BoundaryStretch`), evaluated exactly by
:func:`eval_pieces` (dense output of the integrator, or C_u / C_l themselves).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..xset.blend import blend
from ..xset.candidates import inward
from ..xset.problem import Problem, Side
from .extreme import ExtremeTrajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BoundaryStretch:
    """A stretch of V^u or V^l, [s_lo, s_hi], that is part of a boundary of R_ε; with
    an ``offset`` δ > 0 the curve δ inside it, C_u − δ or C_l + δ, where that curve is
    viable (docs/paper_map.md, departure 17)."""

    side: Side
    s_lo: float
    s_hi: float
    offset: float = 0.0


Piece = ExtremeTrajectory | BoundaryStretch


def _cover(pieces: Sequence[Piece], s: Array, direction: str | None
           ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(point index, piece index) of every piece covering each point: [s_lo, s_hi]
    (``direction`` None), [s_lo, s_hi) (``"right"``) or (s_lo, s_hi] (``"left"``), the
    closed ends widened by 1e-13."""
    at, owner = [], []
    for i, piece in enumerate(pieces):
        lo_ok = s > piece.s_lo if direction == "left" else s >= piece.s_lo - 1e-13
        hi_ok = s < piece.s_hi if direction == "right" else s <= piece.s_hi + 1e-13
        k = np.flatnonzero(lo_ok & hi_ok)
        if k.size:
            at.append(k)
            owner.append(np.full(k.size, i))
    if not at:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    return np.concatenate(at), np.concatenate(owner)


def _inner(side: Side, idx: NDArray[np.intp], vals: Array) -> NDArray[np.intp]:
    """For each point covered by several pieces the entry with the inner value (the
    smallest on Z_u, the largest on Z_l): positions into ``idx`` / ``vals``."""
    order = np.lexsort((vals if side == "upper" else -vals, idx))
    first = np.ones(order.size, dtype=bool)
    first[1:] = idx[order][1:] != idx[order][:-1]
    return order[first]


def _on_pieces(problem: Problem, pieces: Sequence[Piece], side: Side, s: Array,
               direction: str | None) -> tuple[NDArray[np.intp], Array, Array | None]:
    """(point index, ṡ, d(ṡ²)/ds or None) of the piece that :func:`eval_pieces`
    takes at each covered point; slopes one-sided in ``direction`` (None: no slopes)."""
    idx, pid = _cover(pieces, s, direction)
    x = np.clip(s[idx], 0.0, 1.0)
    vals = np.empty(idx.size)
    slope = np.empty(idx.size) if direction is not None else None
    lam = np.zeros(idx.size)
    offset = np.zeros(idx.size)  # δ of offset stretches: Z = C ∓ δ there
    on_traj = np.zeros(idx.size, dtype=bool)
    for i in np.unique(pid).tolist():
        piece = pieces[i]
        if isinstance(piece, ExtremeTrajectory):
            sel = pid == i
            vals[sel] = piece.sd(np.clip(x[sel], piece.s_lo, piece.s_hi))
            lam[sel] = piece.lam
            on_traj |= sel
        elif piece.offset:  # C ∓ δ, clipped to the stretch: it is steep, and its
            sel = pid == i   # extrapolation 1e-13 past an end would dip below Z there
            offset[sel] = piece.offset
            x[sel] = np.clip(x[sel], piece.s_lo, piece.s_hi)
    if slope is not None and on_traj.any():
        D, A = problem.accel_bounds(x[on_traj], vals[on_traj])
        lt = lam[on_traj]
        slope[on_traj] = 2.0 * blend(lt, D, A)
    rest = ~on_traj
    if rest.any():
        if slope is not None:
            _, c, dc = problem.boundary_with_slope(side, x[rest], direction or "right")
            vals[rest] = inward(c, side, offset[rest])
            slope[rest] = 2.0 * vals[rest] * dc
        else:
            vals[rest] = inward(np.sqrt(np.maximum(problem.boundary_sq(side, x[rest]), 0.0)),
                                side, offset[rest])
    pick = _inner(side, idx, vals)
    return idx[pick], vals[pick], None if slope is None else slope[pick]


def eval_pieces(problem: Problem, pieces: Sequence[Piece], side: Side, s: Array) -> Array:
    """A boundary made of ``pieces`` at ``s`` (``nan`` where no piece covers s).

    Later pieces lie further left; at a shared end (a jump of the ε offset) the inner,
    conservative value wins: the smaller one on Z_u, the larger on Z_l. All stretch
    points share one evaluation of C.
    """
    out = np.full(s.shape, np.nan)
    idx, vals, _ = _on_pieces(problem, pieces, side, s, None)
    out[idx] = vals
    return out


def slope_pieces_sq(problem: Problem, pieces: Sequence[Piece], side: Side, s: Array,
                    direction: str = "right") -> Array:
    """One-sided d(Z²)/ds of a boundary made of ``pieces`` at ``s`` (``nan`` where no
    piece covers s): from the piece that covers [s, s + ds) (``"right"``) or
    (s − ds, s] (``"left"``); where two do, the one :func:`eval_pieces` takes.

    Along a trajectory y = ṡ² obeys dy/ds = 2 (D + λ (A − D)) (the flow (11)); along
    a stretch of V it is 2 C dC/ds, C's one-sided slope. All trajectory points share
    one evaluation of (D, A), all stretch points one of C and dC/ds.
    """
    out = np.full(s.shape, np.nan)
    idx, _, slope = _on_pieces(problem, pieces, side, s, direction)
    out[idx] = slope
    return out
