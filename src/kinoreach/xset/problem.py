"""One planning problem: a robot, a path and its limits; the constraint set X.

:class:`Problem` is the facade the reach-avoid algorithms use. It evaluates the
projected dynamics (Section II), the acceleration bounds D ≤ s̈ ≤ A (eqs. (1)–(4))
and the boundary of X = {C_l(s) ≤ ṡ ≤ C_u(s)} (eq. (7), paper_map.md, typo 1), delegating to
:mod:`kinoreach.xset`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.validation import N_SCAN_MAX, N_SCAN_MIN, as_choice, as_int, as_states, as_unit_s
from ..engine.sets import columns_for
from ..errors import InfeasibleError, InvalidInputError
from ..model.derived import joint_count_hint
from ..model.dynamics import DynamicsCache, PathDynamics, PathSample
from ..model.limits import (
    ConstantTorqueLimit,
    JointAccelerationLimit,
    JointVelocityLimit,
    Limit,
    SpeedLimit,
    TorqueLimit,
    as_torque_limit,
    split_limits,
)
from ..model.path import Path
from ..model.robot import Robot
from ..tolerances import BETA_FLOOR_RTOL, NONEMPTY_RTOL
from .candidates import (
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
from .payload import PayloadEnd, robust_speed_limits
from .rows import AffineRows, row_name, row_values
from .table import BoundaryTable

__all__ = ["SCAN_POINTS", "TABLE_POINTS", "BoundaryColumns", "Problem", "Side"]

Array = NDArray[np.float64]

#: default density of the scan grids (points per unit of s): kinks, roots of S and
#: the integrators' exit check all use the uniform grid of spacing 1/SCAN_POINTS on [0, 1]
SCAN_POINTS = 2000
#: points of the per-problem boundary table on [0, 1] (spacing 5e-4)
TABLE_POINTS = SCAN_POINTS + 1


def check_nonempty(s: Array, lo: Array, up: Array,
                   at_rest: Callable[[float], str] | None = None) -> None:
    """Raise :class:`~kinoreach.errors.InfeasibleError` at the first s where
    C_l² > C_u² (beyond :data:`~kinoreach.tolerances.NONEMPTY_RTOL`); ``at_rest(s)``
    adds to the message what rest alone breaks there (:func:`_static_excess`)."""
    empty = ~(lo <= up * (1.0 + NONEMPTY_RTOL))
    if np.any(empty):
        k = int(np.argmax(empty))
        why = ("the torque limits admit no sd, not even sd = 0" if np.isnan(up[k])
               or np.isnan(lo[k]) else f"lower limit sd = {np.sqrt(lo[k]):.6g} above "
               f"upper limit sd = {np.sqrt(max(up[k], 0.0)):.6g}")
        more = "" if at_rest is None else at_rest(float(s[k]))
        raise InfeasibleError(
            f"X is empty at s = {s[k]:.9g}: no admissible path velocity "
            f"({why}){more}; the path cannot be followed there")


def _beta_floor(smp: PathSample) -> float:
    """:data:`~kinoreach.tolerances.BETA_FLOOR_RTOL` times the largest
    max_i |C_i| · max_j |M_j| of the sample."""
    return BETA_FLOOR_RTOL * float((np.abs(smp.C).max(axis=1) * np.abs(smp.M).max(axis=1)).max())


class Problem:
    """A robot following a path under its limits: the constraint set X.

    Parameters
    ----------
    robot, path
        The :class:`~kinoreach.Robot` and a :class:`~kinoreach.model.path.Path` of its nv.
    limits
        Any mix of :class:`~kinoreach.model.limits.Limit` objects, as toppra's
        ``constraint_list`` (the contract: :mod:`kinoreach.model.limits`): at most one
        torque limit (none: the robot's constant limits), joint acceleration limits,
        and speed limits (joint velocity, kinetic energy, end-effector speed, curves).
    torque_limits, joint_velocity_limits, joint_acceleration_limits, extra_limits
        Conveniences for the same problem; their limits come before ``limits``', each
        kind in order. ``torque_limits``: a ``(tau_min, tau_max)`` pair, a
        :class:`~kinoreach.model.limits.TorqueLimit` or a callable ``f(q, dq) ->
        (tau_min, tau_max)`` (vectorised, Lipschitz); ``extra_limits``: speed and
        joint acceleration limits.
    joint_velocity_limits, joint_acceleration_limits
        Safe by default: ``"robot"``, the robot's own (its URDF's velocities;
        accelerations where :attr:`~kinoreach.Robot.acceleration_limits` knows them);
        ``None``: none (the paper's torque-only case); or ``v_i > 0`` / ``a_max,i > 0``
        (a_min = −a_max, or a :class:`~kinoreach.model.limits.JointAccelerationLimit`).
    alpha0
        The constant of Assumption 1: ‖q'(s)‖ ≥ α0 is checked on a dense grid.
    check_position_limits
        Whether the path must stay within the robot's joint position limits.
    cache_tol
        Relative error allowed for the path dynamics' cache (measured:
        :class:`~kinoreach.model.dynamics.DynamicsCache`); ``None``: RNEA everywhere.

    Attributes
    ----------
    torque, accel_limits, rows, limits
        The torque limit, the joint acceleration limits, all their affine rows
        (:class:`~kinoreach.xset.rows.AffineRows`: both ends' for a robot's payload mass
        range, :mod:`kinoreach.xset.payload`) and the speed limits, in order.
    xset
        The :class:`~kinoreach.xset.evaluator.Evaluator` of X, chosen once here: the
        integrators' per-point queries are its methods.

    Raises
    ------
    InvalidInputError
        Sizes do not match, a limit is of the wrong type (field ``limits[k]``), or the
        path leaves the joint position limits.
    AssumptionError
        The path breaks Assumption 1.
    """

    def __init__(
        self,
        robot: Robot,
        path: Path,
        limits: Sequence[Limit] = (),
        *,
        torque_limits: object = None,
        joint_velocity_limits: ArrayLike | str | None = "robot",
        extra_limits: Sequence[SpeedLimit | JointAccelerationLimit] = (),
        joint_acceleration_limits: ArrayLike | JointAccelerationLimit | str | None = "robot",
        alpha0: float = 1e-6,
        check_position_limits: bool = True,
        cache_tol: float | None = 1e-10,
    ) -> None:
        _check_problem_args(robot, path, joint_velocity_limits, joint_acceleration_limits,
                            extra_limits, check_position_limits, cache_tol)
        self.robot = robot
        self.path = path
        self.model: pin.Model = robot.model
        self.data: pin.Data = robot.model.createData()
        self.torque, speed, accel = _gather_limits(
            robot, limits, torque_limits, joint_velocity_limits, joint_acceleration_limits,
            extra_limits)
        #: a payload mass range's heavy end (:mod:`kinoreach.xset.payload`), or None
        self.payload_end, self.limits = _payload_parts(robot, path, cache_tol, speed)
        #: the joint acceleration limits (rows of eq. (1) beside the torque rows)
        self.accel_limits: tuple[JointAccelerationLimit, ...] = tuple(accel)
        #: the affine s̈ rows: torque rows (of both ends of a payload range), then nv
        #: rows per acceleration limit
        self.rows = AffineRows(self.torque, self.accel_limits, robot.nv,
                               None if self.payload_end is None else self.payload_end.sample)
        self.alpha0 = path.check_assumption1(alpha0)
        if check_position_limits:
            path.check_position_limits(*robot.position_limits, robot.joint_names)
        #: the path dynamics: the certified cache where it covers s, else RNEA
        self.dynamics = PathDynamics(self.model, self.data, path, cache_tol)
        self._beta_floor: float | None = None
        self._tables: dict[int, BoundaryTable] = {}
        candidates = Candidates(self.model, self.data, self.torque, self.limits,
                                ColumnLayout.build(robot.joint_names, self.torque.is_constant,
                                                   self.limits, len(self.accel_limits),
                                                   None if robot.payload is None
                                                   else robot.payload.labels()),
                                lambda: self.beta_floor, self.rows)
        self.xset: Evaluator = _evaluator(candidates, self.dynamics, lambda: self.beta_floor)

    # ------------------------------------------------------------------ dynamics
    def sample(self, s: ArrayLike) -> PathSample:
        """Path geometry and projected dynamics at ``s`` (see :mod:`kinoreach.model.dynamics`),
        from the dynamics cache where it covers ``s``, else from RNEA."""
        return self.dynamics.sample(as_unit_s(s))

    @property
    def dynamics_cache(self) -> DynamicsCache | None:
        """The :class:`~kinoreach.model.dynamics.DynamicsCache`, built on first use (its RNEA
        evaluations are counted in :attr:`n_evaluations`), or None if disabled."""
        return self.dynamics.cache

    @property
    def n_evaluations(self) -> int:
        """Number of path points at which the dynamics were evaluated (3 RNEA each; at
        both ends of a payload range)."""
        end = self.payload_end
        return self.dynamics.n_evaluations + (0 if end is None else end.dynamics.n_evaluations)

    @property
    def beta_floor(self) -> float:
        """:data:`~kinoreach.tolerances.BETA_FLOOR_RTOL` times the largest
        max_i |C_i| · max_j |M_j| on 201 points of the path (computed once)."""
        if self._beta_floor is None:
            self._beta_floor = _beta_floor(self.sample(np.linspace(0.0, 1.0, 201)))
        return self._beta_floor

    def path_dynamics(self, s: ArrayLike) -> tuple[Array, Array, Array]:
        """``(M, C, g)`` of M(s) s̈ + C(s) ṡ² + g(s) = τ, each ``(len(s), nv)``,
        always from RNEA (never from the cache)."""
        smp = self.dynamics.rnea(as_unit_s(s))
        return smp.M, smp.C, smp.g

    def accel_bounds(self, s: ArrayLike, sd: ArrayLike) -> tuple[Array, Array]:
        """``(D, A)`` of eqs. (2)–(4) at the states ``(s, sd)`` (broadcast together);
        ``D > A`` outside X' (zero inertia: :data:`kinoreach.tolerances.ZERO_INERTIA_RTOL`)."""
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
        """τ = M s̈ + C ṡ² + g at the sampled states (:meth:`PathSample.torques`)."""
        return smp.torques(sd, sdd)

    # ------------------------------------------------------------- boundary of X
    @property
    def layout(self) -> ColumnLayout:
        """Where each candidate lives among the candidate columns of X."""
        return self.xset.layout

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

    def check_nonempty(self, s: Array, lo: Array, up: Array) -> None:
        """:func:`check_nonempty`, naming the rows that rest alone breaks there."""
        check_nonempty(s, lo, up, lambda x: _static_excess(self, x))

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
        """C_u(s): the lowest of the maximum-velocity curve (largest ṡ with D ≤ A and the
        zero-inertia state constraints met) and every speed limit; ``inf``: none binds."""
        return self.constraint_bounds(s)[1]

    def lower_limit(self, s: ArrayLike) -> Array:
        """C_l(s): 0 unless a lower curve, or gravity beyond the limits at rest, raises it."""
        return self.constraint_bounds(s)[0]

    def boundary_sq(self, side: Side, s: ArrayLike) -> Array:
        """C_u(s)² or C_l(s)², unchecked (C_l may exceed C_u by rounding) but where no
        speed at all is admissible (NaN): InfeasibleError there."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        arr = as_unit_s(s)
        lo, up = _bounds_sq(self, arr)
        if np.isnan(lo).any() or np.isnan(up).any():
            self.check_nonempty(arr, lo, up)
        return up if side == "upper" else lo

    def boundary_slope(self, side: Side, s: ArrayLike, direction: str = "right") -> Array:
        """One-sided derivative dC/ds of C_u (``side="upper"``) or C_l (see
        :meth:`boundary_with_slope`)."""
        return self.boundary_with_slope(side, s, direction)[2]

    def boundary_with_slope(self, side: Side, s: ArrayLike, direction: str = "right"
                            ) -> tuple[PathSample, Array, Array]:
        """``(sample at s, C(s), one-sided dC/ds)`` for C_u (``side="upper"``) or C_l:
        at a kink, the right (or left) derivative of the min (max) of the tied candidates."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        direction = as_choice(direction, "direction", ("left", "right"))
        return self.xset.boundary_with_slope(side, as_unit_s(s), direction)

    def kinks(self, side: Side = "upper", s_range: tuple[float, float] = (0.0, 1.0),
              n_scan: int = SCAN_POINTS) -> Array:
        """s-values in ``s_range`` where the active constraint of C_u (or C_l) changes,
        found on the scan grid of ``n_scan`` points per unit of s and located to ~1e-14
        (:func:`kinoreach.xset.kinks.find_kinks`)."""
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
        return self.xset.candidates.limit_curves(self.sample(s))

    def active_constraint(self, s: ArrayLike, side: Side = "upper") -> list[str]:
        """Name of the active candidate of C_u (or C_l) at each s."""
        side = as_choice(side, "side", ("upper", "lower"))  # type: ignore[assignment]
        cols = self.xset.candidates.side(side, self.sample(s))
        labels = self.layout.labels(side)
        return [labels[k] for k in active(cols, side)]

    def unenforced_velocity_limits(self) -> Array:
        """The robot's own joint velocity limits this problem does not enforce (its
        URDF's where the problem's are looser or absent), ``inf`` elsewhere."""
        return _unenforced(np.asarray(self.robot.velocity_limits, dtype=float), self.limits)

    def describe(self) -> dict[str, object]:
        """A JSON-ready description of the problem's limits."""
        return _describe(self)


def _bounds_sq(problem: Problem, s: Array) -> tuple[Array, Array]:
    """``(C_l², C_u²)`` at ``s``, unchecked: in the compiled engine where it evaluates
    this X (:func:`kinoreach.engine.sets.columns_for`; the same values), else from the
    sample."""
    native = columns_for(problem.xset)
    if native is not None and native.covers(s):
        return native.bounds_sq(s)
    return problem.xset.candidates.bounds_sq(problem.sample(s))


def _static_excess(problem: Problem, s: float) -> str:
    """``"; at rest the torque of wrist_2_joint at 50 kg is 48.7 against [-28, 28]"``:
    the rows of eq. (1) whose value at rest (ṡ = s̈ = 0: gravity alone) is outside their
    bounds at ``s`` (the first three), or ``""``."""
    zero = np.zeros(1)
    value, lo, hi = row_values(problem.rows, problem.sample(np.array([s])), zero, zero)
    bad = np.flatnonzero((value[0] < lo[0]) | (value[0] > hi[0]))
    ends = None if problem.robot.payload is None else problem.robot.payload.labels()
    parts = [f"{row_name(problem.rows, int(k), problem.robot.joint_names, ends)}"
             f" is {value[0, k]:.4g} against [{lo[0, k]:.4g}, {hi[0, k]:.4g}]" for k in bad[:3]]
    return "; at rest the " + ", the ".join(parts) if parts else ""


def _describe(problem: Problem) -> dict[str, object]:
    """:meth:`Problem.describe`."""
    pl = problem.robot.payload
    return {"robot": problem.robot.name, "nv": problem.robot.nv,
            "torque_limits": problem.torque.describe(),
            "limits": [*(lim.describe() for lim in problem.limits),
                       *(acc.describe() for acc in problem.accel_limits)],
            **({} if pl is None else {"payload": pl.describe()})}


def _payload_parts(robot: Robot, path: Path, cache_tol: float | None,
                   speed: Sequence[SpeedLimit]
                   ) -> tuple[PayloadEnd | None, tuple[SpeedLimit, ...]]:
    """The heavy end of the robot's payload mass range (None without one) and the speed
    limits as that range needs them (:func:`~kinoreach.xset.payload.robust_speed_limits`)."""
    if robot.payload is None:
        return None, tuple(speed)
    end = PayloadEnd(robot.payload, path, cache_tol)
    return end, tuple(robust_speed_limits(speed, end))


def enforced_joint_velocity(limits: Sequence[SpeedLimit], nv: int) -> Array:
    """The tightest joint velocity limit among ``limits`` per joint, inf where none."""
    enforced = np.full(nv, np.inf)
    for lim in limits:
        if isinstance(lim, JointVelocityLimit):
            enforced = np.minimum(enforced, lim.v_max)
    return enforced


def _unenforced(own: Array, limits: Sequence[SpeedLimit]) -> Array:
    """``own`` where the joint velocity limits among ``limits`` are looser, else inf."""
    return np.where(own < enforced_joint_velocity(limits, own.size), own, np.inf)


def _check_problem_args(robot: object, path: object, joint_velocity_limits: object,
                        joint_acceleration_limits: object, extra_limits: object,
                        check_position_limits: object, cache_tol: object) -> None:
    """Raise :class:`InvalidInputError` for arguments of :class:`Problem` of the wrong
    type (the limits check themselves)."""
    from .._util.validation import as_bool, as_scalar

    if not isinstance(robot, Robot):
        raise InvalidInputError(f"robot: expected a kinoreach.Robot, got {type(robot).__name__}")
    if not isinstance(path, Path):
        raise InvalidInputError(f"path: expected a kinoreach Path, got {type(path).__name__}")
    if path.nv != robot.nv:
        raise InvalidInputError(
            f"path: has {path.nv} joints but robot {robot.name!r} has {robot.nv}"
            + joint_count_hint(robot, path.nv), field="path")
    if isinstance(joint_velocity_limits, str) and joint_velocity_limits != "robot":
        raise InvalidInputError(
            f"joint_velocity_limits: expected None, 'robot' or positive values, got "
            f"{joint_velocity_limits!r}", field="joint_velocity_limits")
    if isinstance(joint_acceleration_limits, str) and joint_acceleration_limits != "robot":
        raise InvalidInputError(
            f"joint_acceleration_limits: expected None, 'robot' or positive values, got "
            f"{joint_acceleration_limits!r}", field="joint_acceleration_limits")
    if isinstance(extra_limits, (Limit, str, bytes, dict)) \
            or not isinstance(extra_limits, (list, tuple)):
        raise InvalidInputError(
            f"extra_limits: expected a list of StateLimit objects, got "
            f"{type(extra_limits).__name__} {extra_limits!r:.60}", field="extra_limits")
    for k, lim in enumerate(extra_limits):
        if not isinstance(lim, (SpeedLimit, JointAccelerationLimit)):
            raise InvalidInputError(f"extra_limits: item {k} is a {type(lim).__name__}, not a "
                                    f"StateLimit or JointAccelerationLimit: {lim!r:.60}",
                                    field="extra_limits")
    as_bool(check_position_limits, "check_position_limits")
    if cache_tol is not None:
        as_scalar(cache_tol, "cache_tol", positive=True, hi=1e-2)  # type: ignore[arg-type]


#: the bound of eq. (1)'s acceleration row of a joint the robot gives no acceleration
#: limit, beside joints that have one (rad/s²): far above any arm's, it binds nothing
UNLIMITED_ACCELERATION = 1e6


def known_accelerations(acc: Array) -> JointAccelerationLimit | None:
    """The acceleration limit of ``acc`` (``inf`` where a joint has none:
    :data:`UNLIMITED_ACCELERATION` there), or None if no joint has one."""
    if not np.isfinite(acc).any():
        return None
    return JointAccelerationLimit(np.where(np.isfinite(acc), acc, UNLIMITED_ACCELERATION))


def _gather_limits(robot: Robot, limits: Sequence[Limit], torque_limits: object,
                   joint_velocity_limits: object, joint_acceleration_limits: object,
                   extra_limits: Sequence[SpeedLimit | JointAccelerationLimit]
                   ) -> tuple[TorqueLimit, list[SpeedLimit], list[JointAccelerationLimit]]:
    """The torque limit, the speed limits and the joint acceleration limits of
    :class:`Problem`'s arguments, the speed and acceleration limits bound to the robot:
    the keywords' first (joint velocity, joint acceleration, ``extra_limits``), then
    ``limits``', each kind in order; the robot's constant torque limits if none is given."""
    listed, speed, accel = split_limits(limits, robot.nv)
    if listed is not None and torque_limits is not None:
        k = next(k for k, lim in enumerate(limits) if lim is listed)
        raise InvalidInputError(
            f"limits[{k}]: a torque limit ({type(listed).__name__}) beside torque_limits=; "
            f"give one of them", field=f"limits[{k}]")
    torque = (listed if listed is not None
              else ConstantTorqueLimit(*robot.torque_limits) if torque_limits is None
              else as_torque_limit(torque_limits, robot.nv))
    kw_speed: list[SpeedLimit] = []
    if isinstance(joint_velocity_limits, str):  # "robot": the robot's own, where it has any
        if np.isfinite(robot.velocity_limits).any():
            kw_speed.append(JointVelocityLimit(robot.velocity_limits))
    elif joint_velocity_limits is not None:
        kw_speed.append(JointVelocityLimit(joint_velocity_limits))  # type: ignore[arg-type]
    kw_accel: list[JointAccelerationLimit] = []
    own = robot.acceleration_limits
    if isinstance(joint_acceleration_limits, str):  # "robot", as for the velocities
        known = None if own is None else known_accelerations(own)
        if known is not None:
            kw_accel.append(known)
    elif joint_acceleration_limits is not None:
        kw_accel.append(joint_acceleration_limits
                        if isinstance(joint_acceleration_limits, JointAccelerationLimit)
                        else JointAccelerationLimit(joint_acceleration_limits))  # type: ignore[arg-type]
    for lim in extra_limits:  # checked by _check_problem_args
        if isinstance(lim, JointAccelerationLimit):
            kw_accel.append(lim)
        else:
            kw_speed.append(lim)
    speed, accel = [*kw_speed, *speed], [*kw_accel, *accel]
    to_bind: list[SpeedLimit | JointAccelerationLimit] = [*speed, *accel]
    for bound in to_bind:
        bound.bind(robot.model)
    return torque, speed, accel


def _evaluator(candidates: Candidates, dynamics: PathDynamics,
               beta_floor: Callable[[], float]) -> Evaluator:
    """How X is evaluated (:mod:`kinoreach.xset.closed_form`), chosen once per problem:
    the closed form needs constant limits and a dynamics cache that met its tolerance
    (built now for that reason; an unconverged one is never used)."""
    cache = (dynamics.cache if isinstance(candidates.torque, ConstantTorqueLimit)
             and candidates.rows.other is None else None)  # a payload range: numeric
    if cache is None:
        return Numeric(candidates, dynamics.sample, dynamics.path.breakpoints())
    closed = ClosedFormRows if candidates.rows.accel else ClosedForm
    return closed(candidates, dynamics.sample, lambda: cache, beta_floor)


def _check_s_range(s_range: object) -> tuple[float, float]:
    """``s_range`` as ``(lo, hi)`` with 0 <= lo < hi <= 1."""
    arr = as_unit_s(s_range, "s_range")  # type: ignore[arg-type]  # checked inside
    if arr.shape != (2,) or not arr[0] <= arr[1]:
        raise InvalidInputError(f"s_range: expected (lo, hi) with 0 <= lo <= hi <= 1, got "
                                f"{arr.tolist()}", field="s_range")
    return float(arr[0]), float(arr[1])
