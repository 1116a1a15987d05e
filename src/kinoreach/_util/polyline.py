"""Polylines drawn at a given width: fewer vertices, the same picture."""

from __future__ import annotations

import numpy as np


def decimate(x: np.ndarray, y: np.ndarray, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """A polyline with at most about ``4 * columns`` vertices drawn the same at a width
    of ``columns`` pixels: ``x`` (increasing) is cut into ``columns`` equal bins and
    each bin keeps its first, lowest, highest and last vertex, in order. Every local
    extreme a pixel column can show is kept (the figure's envelope is exact); a line
    that is already short enough is returned unchanged.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size <= 4 * columns or not np.all(np.isfinite(x)) or x[-1] <= x[0]:
        return x, y
    bins = np.minimum(((x - x[0]) / (x[-1] - x[0]) * columns).astype(int), columns - 1)
    yy = np.where(np.isfinite(y), y, 0.0)
    order = np.lexsort((yy, bins))  # by bin, then by value: a bin's min first, max last
    first = np.r_[True, bins[order][1:] != bins[order][:-1]]
    last = np.r_[first[1:], True]
    starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
    ends = np.r_[starts[1:], x.size] - 1
    keep = np.unique(np.concatenate([starts, ends, order[first], order[last],
                                     np.flatnonzero(~np.isfinite(y))]))
    return x[keep], y[keep]
