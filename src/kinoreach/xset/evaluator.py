"""The contract of what evaluates X: the :class:`Evaluator` protocol.

A :class:`~kinoreach.Problem` chooses one evaluator when it is made
(:class:`~kinoreach.xset.closed_form.Numeric` for any limits,
:class:`~kinoreach.xset.closed_form.ClosedForm` for constant limits with a certified
dynamics cache) and every algorithm reaches X through it. Callers never test the
evaluator's class: what it can do is stated by its attributes.

An evaluator promises, as SciPy's ``OdeSolver`` states its own contract:

1. ``closed_form`` is True only when every row of eq. (1) is affine in y = ṡ² with
   constant bounds and the dynamics cache met its tolerance. X(s) is then an
   interval of ṡ² given in closed form, and a segment of an extreme trajectory whose
   active rows are fixed is the linear equation y′ = a(s) y + b(s)
   (:mod:`kinoreach.flow._exact`, the closed loop's screens rely on it too).
2. ``candidates`` and ``layout`` are the candidate ṡ² curves of X
   (:class:`~kinoreach.xset.candidates.Candidates`) and where each lives among the
   columns; ``sample(s)`` is the path sample at an array of s.
3. The ``*_point`` methods evaluate one state or one s with plain floats (the
   integrators' hot path) and agree with the array methods to rounding:
   ``accel_candidates_point(s, y)`` gives per-row (D_i, A_i) with (−inf, inf) for
   rows without inertia (eqs. (2)–(3)); ``accel_point(s, sd)`` gives (D, A);
   ``bounds_sq_point(s)`` gives (C_l², C_u²) and ``boundary_sq_point(side, s)`` one
   of them (eq. (7)).
4. ``boundary_with_slope(side, s, direction)`` gives the sample, C_u (or C_l) and
   its one-sided slope at an array of s, the right (or left) derivative at a kink.
5. ``candidate_with_slope`` / ``pair_difference`` / ``shared_zero_inertia`` give
   single candidates and their differences, which the kink search
   (:mod:`kinoreach.xset.kinks`) refines; ``knows_candidate`` says whether a
   candidate's slope is in closed form.
6. Nothing is raised for states outside X: outside X′ the result has D > A, and an
   empty X(s) is reported by the problem (:meth:`~kinoreach.Problem.check_nonempty`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..model.dynamics import PathSample
    from .candidates import Candidates, ColumnLayout, Side
    from .table import BoundaryTable

Array = NDArray[np.float64]


class Evaluator(Protocol):
    """What evaluates X for a problem (the numbered promises of the module docstring)."""

    closed_form: bool
    candidates: Candidates
    layout: ColumnLayout

    def sample(self, s: Array) -> PathSample: ...
    def sample_point(self, s: float) -> PathSample: ...
    def one_sided_sample(self, s: Array, direction: str) -> PathSample: ...
    def inertia(self, s: Array) -> Array: ...
    def inertia_point(self, s: float, joint: int) -> float: ...
    def accel_candidates_point(self, s: float, y: float) -> tuple[list[float], list[float]]: ...
    def joint_accel_point(self, s: float, y: float, joint: int) -> tuple[float, float]: ...
    def accel_point(self, s: float, sd: float) -> tuple[float, float]: ...
    def boundary_sq_point(self, side: Side, s: float) -> float: ...
    def bounds_sq_point(self, s: float) -> tuple[float, float]: ...
    def boundary_with_slope(self, side: Side, s: Array, direction: str = "right"
                            ) -> tuple[PathSample, Array, Array]: ...
    def table_slopes(self, side: Side, table: BoundaryTable
                     ) -> tuple[PathSample, Array, Array]: ...
    def knows_candidate(self, side: Side, s: Array, k: NDArray[np.intp]) -> bool: ...
    def candidate_with_slope(self, side: Side, s: Array, k: NDArray[np.intp],
                             direction: str = "right") -> tuple[PathSample, Array, Array]: ...
    def known_candidate_with_slope(self, side: Side, s: Array, k: NDArray[np.intp],
                                   direction: str = "right"
                                   ) -> tuple[PathSample, Array, Array]: ...
    def pair_difference(self, side: Side, s: Array, ka: NDArray[np.intp],
                        kb: NDArray[np.intp]) -> Array: ...
    def shared_zero_inertia(self, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                            kb: NDArray[np.intp]) -> Array: ...
