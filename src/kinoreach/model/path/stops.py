"""Where a path comes to rest, and the paths that retime it: :func:`find_stops`,
:func:`rest_pieces`.

A stop is an s where ‖q'(s)‖ falls below ``rtol`` times the path's largest ‖q'‖.
Each is one of

* ``"end"``: at s = 0 or s = 1 (a clamped spline's ends);
* ``"continue"``: inside, the direction of motion the same on both sides (a via-point
  where the arm comes to rest and goes on);
* ``"turn"``: inside, the direction changes there (it turns back, or turns a corner):
  only rest passes, so the path is split there;
* ``"stay"``: q' = 0 on an interval, the path stops and stays: Assumption 1 of the
  paper truly fails and no reparameterisation helps.

:func:`rest_pieces` gives the paths to retime: the path itself if it never stops,
one :class:`~kinoreach.model.path.arclength.ArcLengthPath` if its direction is
continuous, and one per stretch between turns otherwise (each coming to rest at its
ends).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .arclength import ArcLengthPath
from .base import Array, Path

__all__ = ["STOP_COS_MIN", "Stop", "find_stops", "rest_pieces"]

StopKind = Literal["end", "continue", "turn", "stay"]

#: the cosine between the directions before and after an inner stop above which the
#: direction is continuous there
STOP_COS_MIN = 1.0 - 1e-6
_GRID = 4001


@dataclass(frozen=True)
class Stop:
    """A stop of a path at ``s``: ``kind`` (see :mod:`~kinoreach.model.path.stops`)
    and ‖q'(s)‖ there."""

    s: float
    kind: StopKind
    speed: float


def _speed(path: Path, s: Array) -> Array:
    return np.asarray(np.linalg.norm(path.dq(s), axis=1))


def _grid(path: Path) -> Array:
    bps = np.asarray(path.breakpoints(), dtype=float)
    return np.unique(np.concatenate([np.linspace(0.0, 1.0, _GRID), bps[(bps > 0) & (bps < 1)]]))


def _refine(path: Path, lo: float, hi: float) -> float:
    """The s of the smallest ‖q'‖ on [lo, hi]: a root of q' · q'' where it changes
    sign there (to rounding), else a bounded minimisation."""
    from scipy.optimize import brentq, minimize_scalar  # here: costs ~0.4 s of start-up

    def slope(x: float) -> float:
        _, d1, d2 = path.evaluate(np.array([x]))
        return float(d1[0] @ d2[0])

    f_lo, f_hi = slope(lo), slope(hi)
    if f_lo < 0.0 < f_hi:
        return float(brentq(slope, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))
    res = minimize_scalar(lambda x: float(_speed(path, np.array([x]))[0]), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-13})
    return float(res.x)


def _direction(path: Path, s: float, side: float, floor: float) -> Array | None:
    """The unit direction of motion just after (``side`` = +1) or before (−1) ``s``:
    q' at the nearest offset where ‖q'‖ is clear of ``floor``."""
    for h in 10.0 ** np.arange(-7.0, -1.0):
        x = min(max(s + side * h, 0.0), 1.0)
        d1 = path.dq(np.array([x]))[0]
        n = float(np.linalg.norm(d1))
        if n > 10.0 * floor:
            return np.asarray(d1 / n)
    return None


def find_stops(path: Path, rtol: float = 1e-6) -> tuple[Stop, ...]:
    """The stops of ``path``: every s where ‖q'(s)‖ < ``rtol`` · max ‖q'‖, in order.

    The speed is sampled on 4001 points and at the breakpoints; each inner local
    minimum below 1e-2 of the largest speed is refined (a root of q' · q''); two
    neighbouring samples both below the threshold make a ``"stay"``.
    """
    s = _grid(path)
    v = _speed(path, s)
    top = float(v.max())
    floor = rtol * top
    if not top > 0:
        return (Stop(0.0, "stay", 0.0),)
    out: list[Stop] = []
    low = v < floor
    if np.any(low[1:] & low[:-1]):
        k = int(np.flatnonzero(low[1:] & low[:-1])[0])
        return (Stop(float(s[k]), "stay", float(v[k])),)
    if low[0]:
        out.append(Stop(0.0, "end", float(v[0])))
    inner = np.flatnonzero((v[1:-1] <= v[:-2]) & (v[1:-1] <= v[2:]) & (v[1:-1] < 1e-2 * top)) + 1
    for k in inner.tolist():
        x = _refine(path, float(s[k - 1]), float(s[k + 1]))
        vx = float(_speed(path, np.array([x]))[0])
        if not vx < floor:
            continue
        before, after = _direction(path, x, -1.0, floor), _direction(path, x, 1.0, floor)
        if before is None or after is None:
            out.append(Stop(x, "stay", vx))
            return tuple(out)
        kind: StopKind = "continue" if float(before @ after) > STOP_COS_MIN else "turn"
        if not out or abs(out[-1].s - x) > 1e-12:
            out.append(Stop(x, kind, vx))
    if low[-1]:
        out.append(Stop(1.0, "end", float(v[-1])))
    return tuple(out)


def rest_pieces(path: Path, rtol: float = 1e-6) -> tuple[tuple[Path, ...], tuple[Stop, ...]]:
    """The paths to retime ``path`` by, and its stops (:func:`find_stops`).

    No stop: ``(path,)``. Only ends and ``"continue"`` stops: one
    :class:`~kinoreach.model.path.arclength.ArcLengthPath`. ``"turn"`` stops: one
    ArcLengthPath per stretch between them, in order (each joins the next where it
    comes to rest). A ``"stay"`` gives ``(path,)``: :class:`kinoreach.Problem` refuses
    it with Assumption 1's error.
    """
    stops = find_stops(path, rtol)
    if not stops or any(st.kind == "stay" for st in stops):
        return (path,), stops
    turns = [st.s for st in stops if st.kind == "turn"]
    cont = [st.s for st in stops if st.kind == "continue"]
    edges = [0.0, *turns, 1.0]
    pieces = tuple(ArcLengthPath(path, (a, b), stops=[c for c in cont if a < c < b])
                   for a, b in zip(edges[:-1], edges[1:]))
    return pieces, stops
