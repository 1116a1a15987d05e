"""Vectorised bracketing root finding (Illinois variant of regula falsi)."""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def illinois(f: Callable[[Array, NDArray[np.intp]], Array], a: Array, b: Array, fa: Array,
             fb: Array, *, xtol: float = 1e-13, max_iter: int = 100) -> Array:
    """Roots of ``f`` in the brackets ``[a_k, b_k]`` (``fa_k · fb_k < 0``), all at once.

    ``f(x, k)`` returns the k-th functions at the points ``x`` (``k`` the indices of
    the brackets still open, so each bracket may have its own function); it is evaluated
    only strictly inside the brackets, so the end values may be one-sided limits (at a
    kink). Converges superlinearly; falls back to bisection where a secant step would
    leave the bracket. Returns points within ``xtol`` of a sign change.
    """
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    fa, fb = np.array(fa, dtype=float), np.array(fb, dtype=float)
    for _ in range(max_iter):
        todo = (np.abs(b - a) > xtol) & (fb != 0.0)
        if not todo.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            c = b - fb * (b - a) / (fb - fa)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        inside = np.isfinite(c) & (c > lo) & (c < hi)
        mid = 0.5 * (a + b)
        # a secant step that barely moves stalls regula falsi: bisect those, unless b
        # is already within xtol of the root, where a step of 0.9 xtol towards a
        # closes the bracket (as in Dekker's method)
        near = np.abs(c - b) < 0.5 * xtol
        stall = ~near & (np.abs(c - b) < 1e-3 * np.abs(b - a))
        c = np.where(inside & ~stall, c, mid)
        c = np.where(near, b + 0.9 * xtol * np.sign(a - b), c)
        c = np.where(todo, c, b)
        fc = fb.copy()
        if todo.any():
            fc[todo] = f(c[todo], np.flatnonzero(todo))
        same = np.sign(fc) == np.sign(fb)
        a, fa = np.where(same, a, b), np.where(same, 0.5 * fa, fb)
        b, fb = c, fc
    return b
