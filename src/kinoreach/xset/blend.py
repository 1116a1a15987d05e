"""The actuation level's input, u = D + λ(A − D) (eq. (10)): the one home of the formula.

Two forms, for the two ways λ is given:

- :func:`blend`: a λ that is a property of a trajectory (λ = 0, maximum deceleration;
  λ = 1, maximum acceleration; or a constant in between). The ends are taken exactly
  (u = D, u = A), so a bound that is infinite where only the other one is used never
  meets 0 · inf;
- :func:`blend_field`: λ(x) evaluated by a controller at each state. The formula
  as it stands, D + λ(A − D): inside X both bounds are finite.
"""

from __future__ import annotations

from typing import overload

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@overload
def blend(lam: float, d: float, a: float) -> float: ...
@overload
def blend(lam: float | Array, d: Array, a: Array) -> Array: ...


def blend(lam, d, a):
    """u = D + λ(A − D) (10) for a trajectory's λ (a float, or one per point), exact at
    λ = 0 and λ = 1."""
    if np.ndim(lam) == 0:
        return d if lam == 0.0 else a if lam == 1.0 else d + lam * (a - d)
    return np.where(lam == 0.0, d, np.where(lam == 1.0, a, d + lam * (a - d)))


@overload
def blend_field(lam: float, d: float, a: float) -> float: ...
@overload
def blend_field(lam: Array | float, d: Array, a: Array) -> Array: ...


def blend_field(lam, d, a):
    """u = D + λ(A − D) (10) for a controller's λ(x) at states where D and A are finite."""
    return d + lam * (a - d)
