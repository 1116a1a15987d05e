"""What motion code needs from a reach-avoid set: the :class:`SetView` contract.

The controller of Theorem 1, the trajectories through the set and the closed loop
read a set only through these members, so this layer never imports
:mod:`kinoreach.reachavoid` (which builds on it).
:class:`~kinoreach.ReachAvoidSet` is the implementation.

A set view promises:

1. ``problem`` and ``target`` are the problem and the target X_T it was built for;
   ``s_min`` is the left end of the set, so the set lives on [s_min, c], c = X_T's s.
2. ``upper(s)`` and ``lower(s)`` are Z_u and Z_l at an array of s, ``nan`` outside
   [s_min, c]; ``slope_sq(side, s, direction)`` is the one-sided d(Z²)/ds there.
3. ``contains(s, sd)`` is ``Z_l(s) ≤ sd ≤ Z_u(s)`` (broadcast), False outside.
4. ``pieces(side)`` are the boundary's pieces, right to left
   (:mod:`kinoreach.flow.pieces`): extreme trajectories and stretches of V^u / V^l.
5. ``knots(spacing)`` are points of [s_min, c] at most ``spacing`` apart that include
   ``breaks()``, the points where a boundary's slope may jump; ``intervals`` maps each
   side to its I_in / I_out intervals (each with ``s_lo`` and ``s_hi``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ..flow.pieces import Piece
    from ..xset.problem import Problem, Side
    from ..xset.target import Target

Array = NDArray[np.float64]


class Interval(Protocol):
    """An I_in / I_out interval of a boundary, by its ends."""

    @property
    def s_lo(self) -> float: ...
    @property
    def s_hi(self) -> float: ...


class SetView(Protocol):
    """A reach-avoid set as motion code reads it (the numbered promises above)."""

    @property
    def problem(self) -> Problem: ...
    @property
    def target(self) -> Target: ...
    @property
    def s_min(self) -> float: ...
    @property
    def intervals(self) -> Mapping[str, Sequence[Interval]]: ...

    def upper(self, s: ArrayLike) -> Array: ...
    def lower(self, s: ArrayLike) -> Array: ...
    def slope_sq(self, side: Side, s: ArrayLike, direction: str = "right") -> Array: ...
    def contains(self, s: ArrayLike, sd: ArrayLike) -> NDArray[np.bool_]: ...
    def pieces(self, side: Side) -> tuple[Piece, ...]: ...
    def knots(self, spacing: float = 2e-3) -> Array: ...
    def breaks(self) -> Array: ...
