"""Actuation-level controllers λ(x) (eq. (10)) and the Theorem 1 controller.

Theorem 1's proof (NOTES item 6) drives the state with

    λ(x) = (x2 − Z_u(x1)) / (Z_l(x1) − Z_u(x1)),   clipped to [0, 1],

so λ = 0 (maximum deceleration) on the upper boundary of R_ε and λ = 1 (maximum
acceleration) on the lower boundary; u = D + λ (A − D).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .reachavoid import ReachAvoidSet

Array = NDArray[np.float64]


class Controller(Protocol):
    """Anything that maps states (s, sd) to an actuation level λ ∈ [0, 1]."""

    def __call__(self, s: ArrayLike, sd: ArrayLike) -> Array | float: ...


@dataclass(frozen=True)
class ConstantController:
    """λ(x) = const (0: full deceleration, 1: full acceleration)."""

    lam: float

    def __call__(self, s, sd):
        if np.ndim(s) == 0 and np.ndim(sd) == 0:
            return float(self.lam)
        return np.full(np.broadcast(np.asarray(s), np.asarray(sd)).shape, float(self.lam))


@dataclass(frozen=True)
class ActuationController:
    """The Theorem 1 controller on tabulated boundaries of R_ε.

    Z_u and Z_l are tabulated at every integrator step, every piece end and a grid of
    ``spacing`` (default 2e-4 in s) and interpolated linearly, so a call costs two
    binary searches: a few µs for one state, well under a µs per state for arrays.
    The interpolation error is at most spacing²/8 · max|Z''| between knots. Outside
    [s_min, c] the end values are held.
    """

    s: Array
    upper: Array
    lower: Array

    @classmethod
    def from_set(cls, ras: "ReachAvoidSet", spacing: float = 2e-4) -> "ActuationController":
        s = ras.knots(spacing)
        up, lo = ras.upper(s), ras.lower(s)
        return cls(s=s, upper=up, lower=lo)

    def __call__(self, s: ArrayLike, sd: ArrayLike) -> Array | float:
        """λ(s, sd) ∈ [0, 1]; a float for scalar input, else an array."""
        zu = np.interp(s, self.s, self.upper)
        zl = np.interp(s, self.s, self.lower)
        width = np.minimum(zl - zu, -1e-12)
        lam = np.clip((np.asarray(sd, dtype=float) - zu) / width, 0.0, 1.0)
        if np.ndim(lam) == 0:
            return float(lam)
        return lam
