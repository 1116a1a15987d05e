"""Row-wise max, min, any and all of tall arrays with few columns, bit for bit.

NumPy reduces ``x.max(axis=1)`` of an ``(n, K)`` array one row at a time (tens of ns
a row, ~120 µs for 3000 × 6), but the first axis of a contiguous ``(K, n)`` array in
one vectorised pass per column. The hot paths reduce such arrays (D_i of n states,
pair candidates, Chebyshev values of sub-panels), so these take the transposed copy
where it pays. max, min, any and all do not depend on the order of the elements
(NaN propagates either way), so the result is the one of the NumPy reduction.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

_A = NDArray[Any]

#: the transposed copy pays from this many rows, with at most a quarter as many columns
#: and at most NARROW columns (wider rows reduce fast enough: the 324 pair columns of a
#: 2001-row table take 5x longer transposed)
TALL, NARROW = 32, 40


def _tall(x: np.ndarray) -> bool:
    n, k = x.shape
    return n >= TALL and 4 * k <= n and k <= NARROW


def row_max(x: _A) -> _A:
    """``x.max(axis=1)`` of a 2-d array."""
    return x.T.copy().max(axis=0) if _tall(x) else x.max(axis=1)


def row_min(x: _A) -> _A:
    """``x.min(axis=1)`` of a 2-d array."""
    return x.T.copy().min(axis=0) if _tall(x) else x.min(axis=1)


def row_any(x: _A) -> _A:
    """``x.any(axis=1)`` of a 2-d array."""
    return np.asarray(x.T.copy().any(axis=0) if _tall(x) else x.any(axis=1))


def row_all(x: _A) -> _A:
    """``x.all(axis=1)`` of a 2-d array."""
    return np.asarray(x.T.copy().all(axis=0) if _tall(x) else x.all(axis=1))
