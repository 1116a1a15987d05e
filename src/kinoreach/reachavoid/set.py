"""ReachAvoidSet, the result of Algorithm 1: R_ε(X_T) between its two boundaries.

Line 22 of Algorithm 1 returns R_ε(X_T) = R_l(Z_u) ∩ R_u(Z_l), read as the states
between the boundaries (docs/paper_map.md, typo 3):

    R_ε(X_T) = {x ∈ X : Z_l(x1) ≤ x2 ≤ Z_u(x1), s_min ≤ x1 ≤ c},

where Z_u is built from T_u* = T_b(x_u*, λ = 0) and extended along V^u with λ = 0, and
Z_l from T_l* = T_b(x_l*, λ = 1) along V^l with λ = 1 (typo 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.validation import SPACING_MIN, as_choice, as_s_array, as_scalar, as_states
from ..flow.extreme import ExtremeTrajectory
from ..flow.options import IntegrationOptions
from ..flow.pieces import Piece, eval_pieces, slope_pieces_sq
from ..motion import profiles as _profiles
from ..tolerances import JUMP_WIDTH
from ..xset.payload import binding_end, binding_shares
from ..xset.problem import Problem, Side
from ..xset.target import Target
from .algorithm2 import Sweep
from .condition import BoundaryInterval
from .situations import BoundaryLabel, Situation, boundary_label

if TYPE_CHECKING:
    from ..motion.control import ActuationController
    from ..motion.path_trajectory import PathTrajectory

Array = NDArray[np.float64]
@dataclass(frozen=True)
class ReachAvoidSet:
    """R_ε(X_T), the result of :func:`reach_avoid_set`.

    ``upper(s)`` and ``lower(s)`` are the boundaries Z_u and Z_l; they are ``nan``
    outside [s_min, c], where the set is empty. ``x_d`` / ``x_a`` are the leftmost
    points of T_u* / T_l* and ``x_d_boundary`` / ``x_a_boundary`` say where they are:
    ``"upper"`` (on V^u), ``"lower"`` (on V^l) or ``"start"`` (s = 0). ``case`` is the
    situation of Fig. 2 that Algorithm 1 dispatched on
    (:class:`~kinoreach.reachavoid.Situation`; None only for the pairs of end points
    that Lemmas 3-4 rule out, where no boundary is extended).
    """

    problem: Problem = field(repr=False)
    target: Target
    eps: float
    s_min: float
    upper_sweep: Sweep = field(repr=False)
    lower_sweep: Sweep = field(repr=False)
    case: Situation | None
    compute_time: float
    #: path points at which the problem has evaluated the dynamics (3 RNEA each) when
    #: this set was done, its dynamics cache (built with the problem) included
    n_evaluations: int

    # --- the paper's named points
    @property
    def T_u_star(self) -> ExtremeTrajectory:
        """T_u* = T_b(x_u*, 0), from the top of X_T (Algorithm 1, line 3)."""
        return self.upper_sweep.first

    @property
    def T_l_star(self) -> ExtremeTrajectory:
        """T_l* = T_b(x_l*, 1), from the bottom of X_T (Algorithm 1, line 5)."""
        return self.lower_sweep.first

    @property
    def x_d(self) -> Array:
        """{x_d} = Q(T_u*) (Algorithm 1, line 4): the leftmost point of T_u*, (s, ṡ)."""
        return np.array([self.T_u_star.s_end, self.T_u_star.sd_end])

    @property
    def x_a(self) -> Array:
        """{x_a} = Q(T_l*) (Algorithm 1, line 6): the leftmost point of T_l*, (s, ṡ)."""
        return np.array([self.T_l_star.s_end, self.T_l_star.sd_end])

    @property
    def x_d_boundary(self) -> BoundaryLabel:
        """Where x_d lies: ``"upper"`` (V^u), ``"lower"`` (V^l) or ``"start"`` (s = 0)."""
        return boundary_label(self.T_u_star.end)

    @property
    def x_a_boundary(self) -> BoundaryLabel:
        """Where x_a lies: ``"upper"`` (V^u), ``"lower"`` (V^l) or ``"start"`` (s = 0)."""
        return boundary_label(self.T_l_star.end)

    @property
    def situation(self) -> str:
        """The situation of Fig. 2 (Algorithm 1, lines 7-21) that applied, as
        ``"<number> (Fig. 2<panel>): <description>"``."""
        if self.case is not None:
            return self.case.label
        return (f"x_a on {self.x_a_boundary}, x_d on {self.x_d_boundary}: none of Fig. 2 "
                "(the extreme trajectories cross, which Lemmas 3-4 rule out); "
                "no boundary extended")

    @property
    def intervals(self) -> dict[str, tuple[BoundaryInterval, ...]]:
        """The I_in / I_out intervals found on each boundary stretch that was extended."""
        return {"upper": self.upper_sweep.intervals, "lower": self.lower_sweep.intervals}

    def interval_counts(self) -> dict[str, dict[str, int]]:
        """How many I_in and I_out intervals each boundary stretch had."""
        return {side: {"in": sum(iv.kind == "in" for iv in ivs),
                       "out": sum(iv.kind == "out" for iv in ivs)}
                for side, ivs in self.intervals.items()}

    @property
    def lower_boundary_valid(self) -> bool:
        """True when no I_out was found on V^l (all of the lower stretch is kept)."""
        return self.interval_counts()["lower"]["out"] == 0

    def pieces(self, side: Side) -> tuple[Piece, ...]:
        """The pieces of Z_u (``"upper"``) or Z_l, right to left, cut at s_min."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        sweep = self.upper_sweep if side == "upper" else self.lower_sweep
        return tuple(p for p in sweep.pieces if p.s_hi > self.s_min)

    # --- evaluation
    def _boundary(self, side: Side, s: ArrayLike, direction: str | None = None) -> Array:
        """Z (``direction`` None) or its one-sided d(Z²)/ds at s; nan outside
        [s_min, c]."""
        s_arr, _ = as_s_array(s)
        out = np.full(s_arr.shape, np.nan)
        inside = (s_arr >= self.s_min) & (s_arr <= self.target.s)
        if inside.any():
            sweep = self.upper_sweep if side == "upper" else self.lower_sweep
            out[inside] = (eval_pieces(self.problem, sweep.pieces, side, s_arr[inside])
                           if direction is None else
                           slope_pieces_sq(self.problem, sweep.pieces, side, s_arr[inside],
                                           direction))
        return out

    def upper(self, s: ArrayLike) -> Array:
        """Z_u(s), the upper boundary; ``nan`` outside [s_min, c]."""
        return self._boundary("upper", s)

    def lower(self, s: ArrayLike) -> Array:
        """Z_l(s), the lower boundary; ``nan`` outside [s_min, c]."""
        return self._boundary("lower", s)

    def slope_sq(self, side: Side, s: ArrayLike, direction: str = "right") -> Array:
        """One-sided d(Z²)/ds of Z_u (``side="upper"``) or Z_l at ``s`` (``direction``
        ``"right"`` or ``"left"``); ``nan`` outside [s_min, c]. Finite where ṡ → 0,
        unlike dZ/ds: along a trajectory it is 2 s̈ of the flow."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        direction = as_choice(direction, "direction", ("left", "right"))
        return self._boundary(side, s, direction)

    def contains(self, s: ArrayLike, sd: ArrayLike) -> NDArray[np.bool_]:
        """Whether each state (s, sd) lies in R_ε (boundaries included)."""
        s_arr, sd_arr = as_states(s, sd, unit=False)
        up, lo = self.upper(s_arr), self.lower(s_arr)
        tol = 1e-12 * np.maximum(np.nan_to_num(up, nan=1.0), 1.0)
        with np.errstate(invalid="ignore"):
            return (sd_arr <= up + tol) & (sd_arr >= lo - tol)

    def polylines(self, spacing: float = 2e-3) -> dict[str, Array]:
        """Both boundaries sampled densely enough to redraw the set: ``s``, ``upper``,
        ``lower`` (knots at every integrator step and piece end)."""
        s = self.knots(spacing)
        return {"s": s, "upper": self.upper(s), "lower": self.lower(s)}

    def knots(self, spacing: float = 2e-3) -> Array:
        """Sorted s-values: piece ends, integrator steps and a grid of ``spacing``."""
        spacing = as_scalar(spacing, "spacing", positive=True, lo=SPACING_MIN)
        lo, hi = self.s_min, self.target.s
        pts = [np.linspace(lo, hi, max(int((hi - lo) / spacing), 2) + 1), self.breaks()]
        for side in ("upper", "lower"):
            for piece in self.pieces(side):
                if isinstance(piece, ExtremeTrajectory):
                    pts.append(piece.knots())
        return np.unique(np.clip(np.concatenate(pts), lo, hi))

    def breaks(self) -> Array:
        """Sorted s-values in [s_min, c] where Z_u or Z_l may jump or kink: piece ends
        (and JUMP_WIDTH either side: the ε offsets make Z_u, Z_l jump there), and the
        ends of the I_in / I_out intervals (kinks of C_u / C_l and roots of S)."""
        pts = [np.zeros(0)]
        for side in ("upper", "lower"):
            for piece in self.pieces(side):
                ends = np.array([piece.s_lo, piece.s_hi])
                pts.append(np.concatenate([ends, ends - JUMP_WIDTH, ends + JUMP_WIDTH]))
            for iv in self.intervals[side]:
                pts.append(np.array([iv.s_lo, iv.s_hi]))
        return np.unique(np.clip(np.concatenate(pts), self.s_min, self.target.s))

    def controller(self, spacing: float = 2e-4) -> ActuationController:
        """The Theorem 1 controller λ(x) (docs/paper_map.md, typo 6); see
        :mod:`kinoreach.motion.control`."""
        from ..motion.control import ActuationController

        return ActuationController.from_set(self, spacing)

    # --- trajectories through the set (kinoreach additions, :mod:`kinoreach.motion.profiles`)
    def fastest(self, x0: ArrayLike, *, options: IntegrationOptions | None = None,
                check: bool = True) -> PathTrajectory:
        """The time-optimal trajectory from ``x0 = (s0, sd0)`` in R_ε into X_T inside
        R_ε: λ = 1 below Z_u, along Z_u where it is met
        (:func:`kinoreach.motion.profiles.fastest`, which lists what it raises)."""
        return _profiles.fastest(self, x0, options=options, check=check)

    def trajectory(self, x0: ArrayLike, *, duration: float,
                   options: IntegrationOptions | None = None, check: bool = True
                   ) -> PathTrajectory:
        """A trajectory from ``x0`` into X_T inside R_ε taking ``duration`` seconds, a
        blend of the slowest and the fastest profile
        (:func:`kinoreach.motion.profiles.trajectory`; raises
        :class:`~kinoreach.errors.InfeasibleError` outside :meth:`duration_range`)."""
        return _profiles.trajectory(self, x0, duration=duration, options=options,
                                      check=check)

    def duration_range(self, x0: ArrayLike, *, options: IntegrationOptions | None = None
                       ) -> tuple[float, float]:
        """(shortest, longest) duration of a trajectory from ``x0`` into X_T inside
        R_ε; the longest is ``inf`` when the set lets the motion stop
        (:func:`kinoreach.motion.profiles.duration_range`)."""
        return _profiles.duration_range(self, x0, options=options)

    def payload_binding(self, n: int = 201) -> dict[str, dict[str, float]] | None:
        """Which end of the robot's payload mass range bounds the set, or None without
        a range: on ``n`` points of [s_min, c], the share of Z_u (it follows s̈ = D)
        and of Z_l (s̈ = A) where each end's torque row attains that bound
        (:func:`kinoreach.xset.payload.binding_end`; "joint acceleration" and "none"
        where no torque row does)."""
        payload = self.problem.robot.payload
        if payload is None:
            return None
        s = np.linspace(self.s_min, self.target.s, n)
        out = {}
        for side, bound in (("upper", "D"), ("lower", "A")):
            sd = np.maximum(self._boundary(side, s), 0.0)  # type: ignore[arg-type]
            D_i, A_i = self.problem.accel_candidates_at(self.problem.sample(s), sd)
            out[side] = binding_shares(binding_end(D_i, A_i, bound, self.problem.rows,
                                                   payload))
        return out

    def summary(self) -> dict[str, object]:
        """A JSON-ready summary of the set (with ``payload``, :meth:`payload_binding`,
        for a payload mass range)."""
        counts = self.interval_counts()
        binding = self.payload_binding()
        return {**({} if binding is None else {"payload": binding}),
            "target": {"s": self.target.s, "sd_min": self.target.sd_min,
                       "sd_max": self.target.sd_max},
            "eps": self.eps, "s_min": self.s_min, "situation": self.situation,
            "x_a": self.x_a.tolist(), "x_a_boundary": self.x_a_boundary,
            "x_d": self.x_d.tolist(), "x_d_boundary": self.x_d_boundary,
            "intervals": {side: [{"s_lo": iv.s_lo, "s_hi": iv.s_hi, "kind": iv.kind}
                                 for iv in ivs] for side, ivs in self.intervals.items()},
            "interval_counts": counts, "lower_boundary_valid": self.lower_boundary_valid,
            "compute_time_s": self.compute_time, "n_dynamics_evaluations": self.n_evaluations,
        }
