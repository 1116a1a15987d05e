"""Vectorised bracketing root finding (Illinois variant of regula falsi).

Kept instead of SciPy's ``scipy.optimize.elementwise.find_root`` (Chandrupatla, 1.17):
on the UR5 case that one spends about twice the CPU time in root finding (per-call
overhead of its generic loop: 8.3–8.8 ms against 3.4–4.6 ms of one reach-avoid set of
~45 ms), and it cannot take end values that are one-sided limits (it evaluates the
bracket ends itself).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..errors import IntegrationError
from ..tolerances import ROOT_XTOL

Array = NDArray[np.float64]

#: iterations after which a bracket that has not halved is bisected ...
SLOW_ITERATIONS = 3
#: ... and from then on once that happened this often (a jump of f: the secant crawls)
SLOW_TIMES = 10


def illinois(f: Callable[[Array, NDArray[np.intp]], Array], a: Array, b: Array, fa: Array,
             fb: Array, *, xtol: float = ROOT_XTOL, max_iter: int = 200) -> Array:
    """Roots of ``f`` in the brackets ``[a_k, b_k]`` (``fa_k · fb_k < 0``), all at once.

    ``f(x, k)`` returns the k-th functions at the points ``x`` (``k`` the indices of
    the brackets still open, so each bracket may have its own function); it is evaluated
    only strictly inside the brackets, so the end values may be one-sided limits (at a
    kink). Converges superlinearly at simple roots; falls back to bisection where a
    secant step would leave the bracket or the bracket has not halved in
    ``SLOW_ITERATIONS`` iterations (regula falsi is only linear at a multiple root),
    and for good once that happened ``SLOW_TIMES`` times (a jump of ``f``: a sign change
    that is no root, where the secant steps crawl towards one end), where ``f`` is
    larger at a new point than at both ends (a pole: a zero inertia makes S of
    condition (21) pass through ±inf) or infinite at an end. Returns points within
    ``xtol`` of a sign change.

    Raises
    ------
    IntegrationError
        A bracket is still wider than ``xtol`` after ``max_iter`` iterations.
    """
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    fa, fb = np.array(fa, dtype=float), np.array(fb, dtype=float)
    nudged = np.zeros(a.shape, dtype=bool)
    slow_count = np.zeros(a.shape, dtype=np.intp)  # times a bracket did not halve
    bisect = np.zeros(a.shape, dtype=bool)  # bisection for good
    fa_full = fa.copy()  # f at a, before Illinois halves it
    widths = [np.abs(b - a)]  # bracket widths, newest last
    for _ in range(max_iter):
        todo = (np.abs(b - a) > xtol) & (fb != 0.0)
        if not todo.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            c = b - fb * (b - a) / (fb - fa)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        inside = np.isfinite(c) & (c > lo) & (c < hi)
        # a secant step within xtol of an end means that end is within xtol of the
        # root: a step of 0.9 xtol from it towards the other end closes the bracket
        # (as in Dekker's method); if it does not, the root is flat: bisect next
        near_b = (np.abs(c - b) < 0.5 * xtol) & ~nudged
        near_a = (np.abs(c - a) < 0.5 * xtol) & ~nudged & ~near_b
        slow = (np.abs(b - a) > 0.5 * widths[0]) if len(widths) > SLOW_ITERATIONS \
            else np.zeros(a.shape, dtype=bool)
        slow_count += slow
        bisect |= (slow_count >= SLOW_TIMES) | ~(np.isfinite(fa) & np.isfinite(fb))
        slow |= bisect
        c = np.where(inside & ~slow, c, 0.5 * (a + b))
        c = np.where(near_b & ~slow, b + 0.9 * xtol * np.sign(a - b), c)
        c = np.where(near_a & ~slow, a + 0.9 * xtol * np.sign(b - a), c)
        nudged = (near_a | near_b) & ~slow
        if slow.any():  # restart the window where it bisected
            widths = [np.where(slow, np.abs(b - a), w) for w in widths]
        c = np.where(todo, c, b)
        fc = fb.copy()
        if todo.any():
            fc[todo] = f(c[todo], np.flatnonzero(todo))
        # larger than at both ends (the unhalved values): a pole of f, no root
        bisect |= np.abs(fc) > np.maximum(np.abs(fa_full), np.abs(fb))
        same = np.sign(fc) == np.sign(fb)
        a, fa = np.where(same, a, b), np.where(same, 0.5 * fa, fb)
        fa_full = np.where(same, fa_full, fb)
        b, fb = c, fc
        widths = (widths + [np.abs(b - a)])[-(SLOW_ITERATIONS + 1):]
    open_ = (np.abs(b - a) > xtol) & (fb != 0.0)
    if open_.any():
        k = int(np.argmax(open_))
        raise IntegrationError(f"root finding: bracket [{min(a[k], b[k]):.15g}, "
                               f"{max(a[k], b[k]):.15g}] still open after {max_iter} iterations")
    return b
