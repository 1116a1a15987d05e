"""The grid in s of the collocation (:mod:`kinoreach.motion._collocation`) and its
refinement: the controller's knots, the dynamics cache's panel ends and a largest
spacing ``H_MAX``; pieces where λ's boundaries are steep, y varies fast or the active
D or A varies like a pole are split evenly (``KINK_SPLIT``, at most ``KINK_LEVELS``
times), and the rows of a refined grid are evaluated only at its new stages. Also the
2-stage Gauss rule's nodes and coefficients.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._collocation_field import _Field, _Rows

Array = NDArray[np.float64]

#: largest grid spacing in s (D, A vary over a few 1e-5 of s near zero-inertia points)
H_MAX = 5e-5
#: intervals with a switch of an active row or of λ's clipping are split in this many
KINK_SPLIT = 8
#: ... at most this often (each level cuts the order-2 error of a kink by KINK_SPLIT²)
KINK_LEVELS = 4
#: intervals where h |F| / y exceeds this are split too (t = ∫ ds / √y needs y smooth)
Y_VARIATION = 0.05
#: ... and where Z_u² or Z_l² of the controller changes by more than this part of
#: itself between the stages (Z = √(cubic) is steep where the cubic piece is near 0)
Z_VARIATION = 0.05
#: ... and where the active D or A changes by more than this part of itself between the
#: stages (with the same active rows: the row's M, and so 1/M in D_i, A_i, is near a
#: zero there, and F is far from the interval's polynomial)
BOUND_VARIATION = 0.1

_R3 = math.sqrt(3.0)
_C = np.array([0.5 - _R3 / 6.0, 0.5 + _R3 / 6.0])
_A = np.array([[0.25, 0.25 - _R3 / 6.0], [0.25 + _R3 / 6.0, 0.25]])


def _stages(s: Array, k: NDArray[np.intp] | None = None) -> Array:
    """The Gauss points of the grid's intervals (of the intervals ``k`` only), flat."""
    a, b = (s[:-1], s[1:]) if k is None else (s[k], s[k + 1])
    return (a[:, None] + (b - a)[:, None] * _C[None, :]).ravel()


def _steep(zu: Array, zl: Array) -> NDArray[np.bool_]:
    """Intervals where λ's boundary Z_u² or Z_l² (at the stages, flat) changes by a
    large part of itself between the stages (√ of a cubic piece that starts near 0,
    where Z_l leaves 0)."""
    bad = np.zeros(zu.size // 2, dtype=bool)
    for z in (zu, zl):
        z2 = (z * z).reshape(-1, 2)
        bad |= np.abs(z2[:, 1] - z2[:, 0]) > Z_VARIATION * np.maximum(np.minimum(z2[:, 0], z2[:, 1]), 1e-300)
    return bad


def _split_grid(s: Array, cuts: Array
                ) -> tuple[Array, NDArray[np.bool_], NDArray[np.intp], NDArray[np.bool_]]:
    """The grid with the points ``cuts`` (inside its intervals) added:
    ``(new s, changed, parent, split)``, where ``changed`` marks the new intervals that
    lie in a split old one, ``parent`` the old interval each new one lies in and
    ``split`` the old intervals that were split."""
    n = s.size - 1
    cuts = np.unique(cuts)
    cuts = cuts[~np.isin(cuts, s)]
    pos = np.searchsorted(s, cuts)
    new_s = np.insert(s, pos, cuts)
    # old interval k becomes intervals k + (cuts before it) ... : its parent index
    counts = np.bincount(pos - 1, minlength=n)[:n]  # cuts inside each old interval
    parent = np.repeat(np.arange(n), counts + 1)
    split = counts > 0
    return new_s, np.repeat(split, counts + 1), parent, split


def _insert(s: Array, rows: _Rows, cuts: Array, field: _Field
            ) -> tuple[Array, _Rows, NDArray[np.bool_], NDArray[np.intp]]:
    """The grid with the points ``cuts`` (inside its intervals) added:
    ``(new s, rows at its stages, changed, parent)``, where ``changed`` marks the new
    intervals whose stages were evaluated afresh and ``parent`` the old interval each
    new one lies in."""
    new_s, changed, parent, split = _split_grid(s, cuts)
    fresh = np.flatnonzero(changed)
    new_rows = field.rows(_stages(new_s, fresh))
    # each new stage: its old stage (kept intervals), gathered, then the fresh
    # evaluations written over the placeholders (no concatenated copy of the rows)
    keep = np.repeat(~changed, 2)
    index = np.zeros(keep.size, dtype=np.intp)
    index[keep] = np.flatnonzero(np.repeat(~split, 2))
    put = np.flatnonzero(~keep)
    merged = []
    for a, b in zip(rows.fields(), new_rows.fields()):
        m = a.take(index, axis=-1)
        m[..., put] = b
        merged.append(m)
    return new_s, _Rows(*merged), changed, parent


def _even_cuts(s: Array, bad: NDArray[np.bool_]) -> Array:
    """Points splitting every ``bad`` interval in KINK_SPLIT equal parts."""
    k = np.flatnonzero(bad)
    frac = np.arange(1, KINK_SPLIT) / KINK_SPLIT
    h = s[k + 1] - s[k]
    return (s[k][:, None] + h[:, None] * frac).ravel()


def _fast(h: Array, Y: Array, F: Array) -> NDArray[np.bool_]:
    """Intervals where y changes by more than Y_VARIATION of itself (stage values and
    slopes (n, 2); node values may be appended as more columns of ``Y``)."""
    ymin = Y.min(axis=1)
    fmax = np.abs(F).max(axis=1)
    return h * fmax > Y_VARIATION * np.maximum(ymin, 1e-300)


def _split_levels(s: Array, flagged: Callable[[Array, NDArray[np.intp]], NDArray[np.bool_]]
                  ) -> Array:
    """The grid with the intervals ``flagged(s, check)`` marks among the intervals
    ``check`` split evenly, at most KINK_LEVELS times, each time looking only at the
    pieces of the last splits."""
    check = np.arange(s.size - 1)
    for _ in range(KINK_LEVELS):
        bad = np.zeros(s.size - 1, dtype=bool)
        bad[check[flagged(s, check)]] = True
        if not bad.any():
            break
        s, fresh, _, _ = _split_grid(s, _even_cuts(s, bad))
        check = np.flatnonzero(fresh)
    return s


def _split_steep(field: _Field, s: Array) -> Array:
    """The grid with the intervals where λ's boundaries are steep (:func:`_steep`)
    split evenly, at most KINK_LEVELS times (the controller's table alone: no rows)."""
    if field.constant:
        return s
    return _split_levels(s, lambda s, check: _steep(
        *field.controller.inner_boundaries(_stages(s, check))))


def _bounds_vary(mode: NDArray[Any], D: Array, A: Array) -> NDArray[np.bool_]:
    """Intervals (stage values (n, 2)) whose stages have the same mode but whose D or A
    differ by more than BOUND_VARIATION of the smaller: a zero of the active row's M
    is near, D_i or A_i ~ 1/M varies like a pole and a 2-stage rule misses it (ṡ² off
    by ~1e-5 in such an interval, far beyond the rule's error elsewhere)."""
    bad = np.zeros(mode.shape[0], dtype=bool)
    with np.errstate(invalid="ignore"):
        for B in (D, A):
            bad |= ((np.abs(B[:, 1] - B[:, 0]) > BOUND_VARIATION * np.minimum(np.abs(B[:, 0]),
                                                                               np.abs(B[:, 1])))
                    & (B[:, 0] * B[:, 1] > 0.0))
    return bad & (mode[:, 0] == mode[:, 1])


def _split_bounds(field: _Field, s: Array, rows: _Rows, predict: Callable[[Array], Array]
                  ) -> tuple[Array, _Rows, Array]:
    """The grid, its rows and the guess on it, with the intervals where D or A vary
    fast on the guess (:func:`_bounds_vary`) split evenly, at most KINK_LEVELS times,
    before the solve (they depend on s much more than on y); each level looks only at
    the pieces of the last one's splits, the rows of the new grid are made once."""
    guess = predict(_stages(s).reshape(-1, 2))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        _, _, mode, D, A = field.evaluate(rows, guess.ravel())
    k = np.flatnonzero(_bounds_vary(mode.reshape(-1, 2), D.reshape(-1, 2), A.reshape(-1, 2)))
    if k.size == 0:
        return s, rows, guess
    a, b = s[k], s[k + 1]
    frac = np.arange(KINK_SPLIT + 1) / KINK_SPLIT
    cuts = []
    for level in range(KINK_LEVELS):
        edges = a[:, None] + (b - a)[:, None] * frac  # each split interval's pieces
        cuts.append(edges[:, 1:-1].ravel())
        if level == KINK_LEVELS - 1:
            break
        a, b = edges[:, :-1].ravel(), edges[:, 1:].ravel()
        st = (a[:, None] + (b - a)[:, None] * _C).ravel()
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            _, _, mode, D, A = field.evaluate(field.rows(st), predict(st))
        vary = _bounds_vary(mode.reshape(-1, 2), D.reshape(-1, 2), A.reshape(-1, 2))
        if not vary.any():
            break
        a, b = a[vary], b[vary]
    s, rows, _, _ = _insert(s, rows, np.concatenate(cuts), field)
    return s, rows, predict(_stages(s).reshape(-1, 2))


def _split_fast(s: Array, predict: Callable[[Array], Array]) -> Array:
    """The grid with the intervals where y varies fast on the guess (its slope between
    the stages) split evenly, at most KINK_LEVELS times, before the solve: each split
    found only after a solve costs a solve of the rest of the window."""
    def fast(s: Array, check: NDArray[np.intp]) -> NDArray[np.bool_]:
        h = np.diff(s)[check]
        g = predict(_stages(s, check).reshape(-1, 2))
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = np.abs(g[:, 1] - g[:, 0]) / (h * (_C[1] - _C[0]))
        return _fast(h, g, slope[:, None])

    return _split_levels(s, fast)


def _grid(field: _Field, s_a: float, s_b: float) -> Array:
    parts = [np.array([s_a, s_b])]
    if not field.constant:
        ks = field.controller.s
        parts.append(ks[(ks > s_a) & (ks < s_b)])
    st = field.problem.dynamics_cache.starts
    parts.append(st[(st > s_a) & (st < s_b)])
    s = np.unique(np.concatenate(parts))
    h = np.diff(s)
    m = np.maximum(np.ceil(h / H_MAX).astype(np.intp), 1)
    owner = np.repeat(np.arange(h.size), m)
    sub = np.arange(owner.size) - np.repeat(np.cumsum(m) - m, m)
    fine = s[owner] + h[owner] * (sub / m[owner])
    fine[sub == 0] = s[owner[sub == 0]]
    return np.append(fine, s_b)

