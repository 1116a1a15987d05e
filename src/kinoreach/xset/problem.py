"""One planning problem: a robot, a path and its limits; the constraint set X.

:class:`Problem` is the facade the reach-avoid algorithms use. It evaluates the
projected dynamics (Section II), the acceleration bounds D ≤ s̈ ≤ A (eqs. (1)–(4))
and the boundary of X = {C_l(s) ≤ ṡ ≤ C_u(s)} (eq. (7), paper_map.md, typo 1), delegating to
:mod:`kinoreach.xset`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.validation import N_SCAN_MAX, N_SCAN_MIN, as_choice, as_int, as_states, as_unit_s
from ..errors import InfeasibleError, InvalidInputError
from ..model.dynamics import DynamicsCache, PathSample, project
from ..model.limits import (
    ConstantTorqueLimit,
    JointAccelerationLimit,
    JointVelocityLimit,
    StateLimit,
    TorqueLimit,
    as_torque_limit,
)
from ..model.path import Path
from ..model.robot import Robot
from ..tolerances import BETA_FLOOR_RTOL, NONEMPTY_RTOL
from .candidates import (
    AffineRows,
    BoundaryColumns,
    Candidates,
    ColumnLayout,
    Side,
    accel_bounds,
    accel_candidates,
    active,
)
from .closed_form import ClosedForm, ClosedFormRows, Numeric
from .evaluator import Evaluator
from .kinks import find_kinks
from .table import BoundaryTable

__all__ = ["SCAN_POINTS", "TABLE_POINTS", "BoundaryColumns", "Problem", "Side"]

Array = NDArray[np.float64]

#: default density of the scan grids (points per unit of s): kinks, roots of S and
#: the integrators' exit check all use the uniform grid of spacing 1/SCAN_POINTS on [0, 1]
SCAN_POINTS = 2000
#: points of the per-problem boundary table on [0, 1] (spacing 5e-4)
TABLE_POINTS = SCAN_POINTS + 1


class Problem:
    """A robot following a path under torque and state limits.

    Parameters
    ----------
    robot
        The :class:`~kinoreach.Robot`.
    path
        A :class:`~kinoreach.model.path.Path` with ``path.nv == robot.nv``.
    torque_limits
        ``None`` (the robot's constant limits), a ``(tau_min, tau_max)`` pair, a
        :class:`~kinoreach.model.limits.TorqueLimit` (e.g. a torque–speed curve) or a
        callable ``f(q, dq) -> (tau_min, tau_max)`` (vectorised, Lipschitz).
    joint_velocity_limits
        ``None`` (none), ``"robot"`` (the robot's), or an array of ``v_i > 0``.
    extra_limits
        More :class:`~kinoreach.model.limits.StateLimit` objects (kinetic energy,
        end-effector speed, user curves) and
        :class:`~kinoreach.model.limits.JointAccelerationLimit` objects.
    joint_acceleration_limits
        ``None`` (none), a :class:`~kinoreach.model.limits.JointAccelerationLimit`, or an
        array of ``a_max,i > 0`` (a_min = −a_max). Joint accelerations
        q̈ = q' s̈ + q'' ṡ² are affine in s̈ like the torques, so they are more rows of
        eq. (1): they bound D and A and the maximum-velocity curve
        (:class:`~kinoreach.xset.rows.AffineRows`).
    alpha0
        The constant of Assumption 1: ‖q'(s)‖ ≥ α0 is checked on a dense grid.
    cache_tol
        Relative interpolation error allowed for the cache of the path dynamics along
        s (:class:`~kinoreach.model.dynamics.DynamicsCache`, measured at every grid
        midpoint); ``None`` evaluates RNEA at every point instead.

    Raises
    ------
    InvalidInputError
        Sizes do not match, or the path leaves the joint position limits.
    AssumptionError
        The path breaks Assumption 1.
    """

    def __init__(
        self,
        robot: Robot,
        path: Path,
        *,
        torque_limits: object = None,
        joint_velocity_limits: ArrayLike | str | None = None,
        extra_limits: Sequence[StateLimit | JointAccelerationLimit] = (),
        joint_acceleration_limits: ArrayLike | JointAccelerationLimit | None = None,
        alpha0: float = 1e-6,
        check_position_limits: bool = True,
        cache_tol: float | None = 1e-10,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot: expected a kinoreach.Robot, got {type(robot).__name__}")
        if not isinstance(path, Path):
            raise InvalidInputError(f"path: expected a kinoreach Path, got {type(path).__name__}")
        if path.nv != robot.nv:
            raise InvalidInputError(
                f"path: has {path.nv} joints but robot {robot.name!r} has {robot.nv}")
        _check_problem_args(joint_velocity_limits, extra_limits, check_position_limits, cache_tol)
        self.robot = robot
        self.path = path
        self.model: pin.Model = robot.model
        self.data: pin.Data = robot.model.createData()
        self.torque: TorqueLimit = (ConstantTorqueLimit(*robot.torque_limits)
                                    if torque_limits is None
                                    else as_torque_limit(torque_limits, robot.nv))
        limits: list[StateLimit] = []
        if joint_velocity_limits is not None:
            v = robot.velocity_limits if isinstance(joint_velocity_limits, str) \
                and joint_velocity_limits == "robot" else joint_velocity_limits
            limits.append(JointVelocityLimit(v))
        accel: list[JointAccelerationLimit] = []
        if joint_acceleration_limits is not None:
            accel.append(joint_acceleration_limits
                         if isinstance(joint_acceleration_limits, JointAccelerationLimit)
                         else JointAccelerationLimit(joint_acceleration_limits))
        for lim in extra_limits:
            if isinstance(lim, JointAccelerationLimit):
                accel.append(lim)
                continue
            if not isinstance(lim, StateLimit):
                raise InvalidInputError(
                    f"extra_limits: expected StateLimit or JointAccelerationLimit objects, got "
                    f"{type(lim).__name__}")
            limits.append(lim)
        to_bind: list[StateLimit | JointAccelerationLimit] = [*limits, *accel]
        for bound in to_bind:
            bound.bind(self.model)
        self.limits: tuple[StateLimit, ...] = tuple(limits)
        #: the joint acceleration limits (rows of eq. (1) beside the torque rows)
        self.accel_limits: tuple[JointAccelerationLimit, ...] = tuple(accel)
        #: the affine s̈ rows: torque rows, then nv rows per acceleration limit
        self.rows = AffineRows(self.torque, self.accel_limits, robot.nv)
        self.alpha0 = path.check_assumption1(alpha0)
        if check_position_limits:
            path.check_position_limits(*robot.position_limits, robot.joint_names)
        #: number of path points at which the dynamics were evaluated (3 RNEA each)
        self.n_evaluations = 0
        self._beta_floor: float | None = None
        self._cache_tol = cache_tol
        self._cache: DynamicsCache | None = None
        self._tables: dict[int, BoundaryTable] = {}
        candidates = Candidates(self.model, self.data, self.torque, self.limits,
                                ColumnLayout.build(robot.joint_names, self.torque.is_constant,
                                                   self.limits, len(self.accel_limits)),
                                lambda: self.beta_floor, self.rows)
        #: how X is evaluated (:mod:`kinoreach.xset.closed_form`), chosen once here: the
        #: closed form needs constant limits and a dynamics cache that met its
        #: tolerance (built now for that reason; an unconverged one is never used)
        closed = ClosedFormRows if self.accel_limits else ClosedForm
        self.xset: Evaluator = (
            closed(candidates, self._sample, lambda: self.dynamics_cache,  # type: ignore
                   lambda: self.beta_floor)
            if isinstance(self.torque, ConstantTorqueLimit) and self.dynamics_cache is not None
            else Numeric(candidates, self._sample))

    # ------------------------------------------------------------------ dynamics
    def sample(self, s: ArrayLike) -> PathSample:
        """Path geometry and projected dynamics at ``s`` (see :mod:`kinoreach.model.dynamics`),
        from the dynamics cache where it covers ``s``, else from RNEA."""
        return self._sample(as_unit_s(s))

    def _sample(self, arr: Array) -> PathSample:
        cache = self.dynamics_cache
        if cache is not None and cache.covers(arr):
            return cache.sample(arr)
        self.n_evaluations += arr.shape[0]
        return project(self.model, self.data, self.path, arr)

    @property
    def dynamics_cache(self) -> DynamicsCache | None:
        """The :class:`~kinoreach.model.dynamics.DynamicsCache`, built on first use (its RNEA
        evaluations are counted in :attr:`n_evaluations`), or None if disabled."""
        if self._cache is None and self._cache_tol is not None:
            cache = DynamicsCache(self.model, self.data, self.path, tol=self._cache_tol)
            self.n_evaluations += cache.n_evaluations
            if not cache.converged:  # it missed its tolerance: RNEA at every point instead
                self._cache_tol = None
                return None
            self._cache = cache
        return self._cache

    @property
    def beta_floor(self) -> float:
        """:data:`~kinoreach.tolerances.BETA_FLOOR_RTOL` times the largest
        max_i |C_i| · max_j |M_j| on 201 points of the path (computed once)."""
        if self._beta_floor is None:
            smp = self.sample(np.linspace(0.0, 1.0, 201))
            scale = float((np.abs(smp.C).max(axis=1) * np.abs(smp.M).max(axis=1)).max())
            self._beta_floor = BETA_FLOOR_RTOL * scale
        return self._beta_floor

    def path_dynamics(self, s: ArrayLike) -> tuple[Array, Array, Array]:
        """``(M, C, g)`` of M(s) s̈ + C(s) ṡ² + g(s) = τ, each ``(len(s), nv)``,
        always from RNEA (never from the cache)."""
        arr = as_unit_s(s)
        self.n_evaluations += arr.shape[0]
        smp = project(self.model, self.data, self.path, arr)
        return smp.M, smp.C, smp.g

    def accel_bounds(self, s: ArrayLike, sd: ArrayLike) -> tuple[Array, Array]:
        """``(D, A)`` of eqs. (2)–(4) at the states ``(s, sd)`` (broadcast together).

        Zero-inertia joints are handled as :data:`kinoreach.tolerances.ZERO_INERTIA_RTOL`
        documents. Outside X' the result has ``D > A``.
        """
        s_arr, sd_arr = as_states(s, sd)
        return self.accel_bounds_at(self.sample(s_arr), sd_arr)

    def accel_bounds_at(self, smp: PathSample, sd: Array) -> tuple[Array, Array]:
        """``(D, A)`` on a sample already evaluated (hot path of the integrators)."""
        return accel_bounds(self.rows.sample(smp), sd, self.rows)

    def accel_candidates_at(self, smp: PathSample, sd: Array) -> tuple[Array, Array]:
        """Per-row ``(D_i, A_i)``, each ``(n, K)``, on a sample already evaluated: the
        torque rows, then the joint acceleration rows (:attr:`rows`)."""
        return accel_candidates(self.rows.sample(smp), sd, self.rows)

    def torques(self, smp: PathSample, sd: Array, sdd: Array) -> Array:
        """τ = M s̈ + C ṡ² + g at the sampled states, ``(n, nv)``."""
        return smp.M * sdd[:, None] + smp.C * (sd * sd)[:, None] + smp.g

    @staticmethod
    def joint_accelerations(smp: PathSample, sd: Array, sdd: Array) -> Array:
        """q̈ = q' s̈ + q'' ṡ² at the sampled states, ``(n, nv)``."""
        return smp.dq * sdd[:, None] + smp.ddq * (sd * sd)[:, None]

    # one state at a time (the integrators use problem.xset directly)
    def accel_candidates_point(self, s: float, y: float) -> tuple[list[float], list[float]]:
        """Per-row ``(D_i, A_i)`` at one state (s, ṡ² = y), so that D = max D_i and
        A = min A_i (eqs. (2)–(3)); ``(-inf, inf)`` for zero-inertia rows. The rows are
        the joints' torques, then their accelerations per acceleration limit (:attr:`rows`)."""
        return self.xset.accel_candidates_point(s, y)

    def joint_accel_point(self, s: float, y: float, joint: int) -> tuple[float, float]:
        """``(D_i, A_i)`` of one row (a joint's torque, or its acceleration for
        ``joint >= nv``) at (s, ṡ² = y)."""
        return self.xset.joint_accel_point(s, y, joint)

    def accel_point(self, s: float, sd: float) -> tuple[float, float]:
        """``(D, A)`` at one state."""
        return self.xset.accel_point(s, sd)

    def boundary_sq_point(self, side: Side, s: float) -> float:
        """C_u(s)² or C_l(s)² at one s."""
        return self.xset.boundary_sq_point(side, s)

    # ------------------------------------------------------------- boundary of X
    @property
    def layout(self) -> ColumnLayout:
        """Where each candidate lives among the columns of :meth:`columns`."""
        return self.xset.layout

    def columns(self, smp: PathSample) -> BoundaryColumns:
        """All candidate ṡ² bounds at a sample: C_u² = min(upper), C_l² = max(lower)."""
        return self.xset.candidates.columns(smp)

    def labels(self, side: Side) -> list[str]:
        """Names of the candidate curves of :meth:`columns` on one side."""
        return list(self.layout.labels(side))

    def table(self, n: int = TABLE_POINTS) -> BoundaryTable:
        """The :class:`~kinoreach.xset.table.BoundaryTable` at ``n`` uniform points of
        [0, 1], built on first use and kept."""
        table = self._tables.get(n)
        if table is None:
            table = self._tables[n] = BoundaryTable(self.xset, n)
        return table

    def bounds_sq_at(self, smp: PathSample, *, check: bool = True) -> tuple[Array, Array]:
        """``(C_l², C_u²)`` at a sample; raises where X is empty if ``check``."""
        lo, up = self.xset.candidates.bounds_sq(smp)
        if check:
            self.check_nonempty(smp.s, lo, up)
        return lo, up

    @staticmethod
    def check_nonempty(s: Array, lo: Array, up: Array) -> None:
        """Raise :class:`~kinoreach.errors.InfeasibleError` at the first s where
        C_l² > C_u² (beyond :data:`~kinoreach.tolerances.NONEMPTY_RTOL`)."""
        empty = ~(lo <= up * (1.0 + NONEMPTY_RTOL))
        if np.any(empty):
            k = int(np.argmax(empty))
            why = ("the torque limits admit no sd, not even sd = 0" if np.isnan(up[k])
                   or np.isnan(lo[k]) else f"lower limit sd = {np.sqrt(lo[k]):.6g} above "
                   f"upper limit sd = {np.sqrt(max(up[k], 0.0)):.6g}")
            raise InfeasibleError(
                f"X is empty at s = {s[k]:.9g}: no admissible path velocity "
                f"({why}); the path cannot be followed there")

    def constraint_bounds(self, s: ArrayLike) -> tuple[Array, Array]:
        """``(C_l(s), C_u(s))``, the slice of X at each s (eq. (7)).

        Raises
        ------
        InfeasibleError
            Where X is empty (C_l > C_u), naming the first such s.
        """
        lo, up = self.bounds_sq_at(self.sample(s))
        return np.sqrt(lo), np.sqrt(up)

    def velocity_limit(self, s: ArrayLike) -> Array:
        """C_u(s): the lowest of the torque maximum-velocity curve (largest ṡ with
        D ≤ A and the zero-inertia state constraints met), the joint velocity limits
        and every extra limit. Closed form for constant torque limits, root finding
        otherwise; ``inf`` where nothing bounds ṡ."""
        return self.constraint_bounds(s)[1]

    def lower_limit(self, s: ArrayLike) -> Array:
        """C_l(s): 0 unless a lower curve, or gravity beyond the torque limits at rest
        (the lowest feasible speed: closed form for constant limits, a scan and
        bisection otherwise), raises it."""
        return self.constraint_bounds(s)[0]

    def boundary_sq(self, side: Side, s: ArrayLike) -> Array:
        """C_u(s)² or C_l(s)², without the emptiness check."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        lo, up = self.xset.candidates.bounds_sq(self.sample(s))
        return up if side == "upper" else lo

    def boundary_slope(self, side: Side, s: ArrayLike, direction: str = "right") -> Array:
        """One-sided derivative dC/ds of C_u (``side="upper"``) or C_l (see
        :meth:`boundary_with_slope`)."""
        return self.boundary_with_slope(side, s, direction)[2]

    def boundary_with_slope(self, side: Side, s: ArrayLike, direction: str = "right"
                            ) -> tuple[PathSample, Array, Array]:
        """``(sample at s, C(s), one-sided dC/ds)`` for C_u (``side="upper"``) or C_l.

        At a kink the candidates tied at the minimum (upper) or maximum (lower)
        are all differentiated and the right (or left) derivative of the min/max is
        taken, so the result is the correct one-sided slope there.
        """
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        direction = as_choice(direction, "direction", ("left", "right"))
        return self.xset.boundary_with_slope(side, as_unit_s(s), direction)

    def kinks(self, side: Side = "upper", s_range: tuple[float, float] = (0.0, 1.0),
              n_scan: int = SCAN_POINTS) -> Array:
        """s-values where the active constraint of C_u (or C_l) changes.

        The active candidate is found on the scan grid (:meth:`scan_points`, ``n_scan``
        points per unit of s, the boundary table's grid by default) and the ends of
        ``s_range``; each change is located by root finding (to ~1e-14 in s) on the
        difference of the two candidates, and breakpoints of table curves that are
        active are added (:func:`kinoreach.xset.kinks.find_kinks`).
        """
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        n_scan = as_int(n_scan, "n_scan", N_SCAN_MIN, N_SCAN_MAX)
        s_range = _check_s_range(s_range)
        return find_kinks(self.xset, self.table(n_scan + 1), self.limits, side,
                          float(s_range[0]), float(s_range[1]))

    def limit_curves(self, s: ArrayLike) -> dict[str, Array]:
        """Each upper limit on ṡ on its own: ``"torque"`` (the maximum-velocity curve)
        and one entry per state limit (its lowest candidate), for plots. With joint
        acceleration limits and constant torque limits, ``"torque"`` is the curve of
        the torque rows alone and ``"joint_acceleration"`` that of the pairs with an
        acceleration row (their minimum is the maximum-velocity curve)."""
        cols = self.columns(self.sample(s)).upper
        n_t = self.layout.limit_start("upper")
        out = {"torque": np.sqrt(cols[:, :n_t].min(axis=1))}
        if self.accel_limits and self.layout.pairs:
            i, j = self.layout.pair_joints(np.arange(n_t))
            mixed = (i >= self.robot.nv) | (j >= self.robot.nv)
            out["torque"] = np.sqrt(cols[:, :n_t][:, ~mixed].min(axis=1))
            out["joint_acceleration"] = np.sqrt(cols[:, :n_t][:, mixed].min(axis=1))
        for lim, sl in zip(self.limits, self.layout.limit_slices("upper")):
            if lim.n_upper:
                out[lim.name] = np.sqrt(cols[:, sl].min(axis=1))
        return out

    def active_constraint(self, s: ArrayLike, side: Side = "upper") -> list[str]:
        """Name of the active candidate of C_u (or C_l) at each s."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        cols = self.columns(self.sample(s)).side(side)
        labels = self.layout.labels(side)
        return [labels[k] for k in active(cols, side)]

    def describe(self) -> dict[str, object]:
        """A JSON-ready description of the problem's limits."""
        try:
            tmin, tmax = self.torque.nominal()
            torque: dict[str, object] = {"kind": type(self.torque).__name__,
                                         "min": tmin.tolist(), "max": tmax.tolist()}
        except NotImplementedError:
            torque = {"kind": type(self.torque).__name__}
        return {"robot": self.robot.name, "nv": self.robot.nv, "torque_limits": torque,
                "limits": [*(lim.describe() for lim in self.limits),
                           *(acc.describe() for acc in self.accel_limits)]}


def _check_problem_args(joint_velocity_limits: object, extra_limits: object,
                        check_position_limits: object, cache_tol: object) -> None:
    """Raise :class:`InvalidInputError` for arguments of :class:`Problem` of the wrong
    type (the robot, path and limits check themselves)."""
    from .._util.validation import as_bool, as_scalar

    if isinstance(joint_velocity_limits, str) and joint_velocity_limits != "robot":
        raise InvalidInputError(
            f"joint_velocity_limits: expected None, 'robot' or positive values, got "
            f"{joint_velocity_limits!r}", field="joint_velocity_limits")
    if isinstance(extra_limits, (StateLimit, JointAccelerationLimit, str, bytes, dict)) \
            or not isinstance(extra_limits, (list, tuple)):
        raise InvalidInputError(
            f"extra_limits: expected a list of StateLimit objects, got "
            f"{type(extra_limits).__name__} {extra_limits!r:.60}", field="extra_limits")
    for k, lim in enumerate(extra_limits):
        if not isinstance(lim, (StateLimit, JointAccelerationLimit)):
            raise InvalidInputError(f"extra_limits: item {k} is a {type(lim).__name__}, not a "
                                    f"StateLimit or JointAccelerationLimit: {lim!r:.60}",
                                    field="extra_limits")
    as_bool(check_position_limits, "check_position_limits")
    if cache_tol is not None:
        as_scalar(cache_tol, "cache_tol", positive=True, hi=1e-2)  # type: ignore[arg-type]


def _check_s_range(s_range: object) -> tuple[float, float]:
    """``s_range`` as ``(lo, hi)`` with 0 <= lo < hi <= 1."""
    arr = as_unit_s(s_range, "s_range")  # type: ignore[arg-type]  # checked inside
    if arr.shape != (2,) or not arr[0] <= arr[1]:
        raise InvalidInputError(f"s_range: expected (lo, hi) with 0 <= lo <= hi <= 1, got "
                                f"{arr.tolist()}", field="s_range")
    return float(arr[0]), float(arr[1])
