"""The limits of a problem: one contract, two kinds.

``Problem(robot, path, limits=[...])`` takes any mix of :class:`Limit` objects, as
toppra's ``constraint_list`` does. Each limit is one of two kinds, and its kind says
where it enters the constraint set X (docs/paper_map.md):

``"rows"`` (:class:`RowLimit`)
    rows lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k affine in s̈ (eq. (1)). They bound s̈ —
    D and A, eqs. (2)–(3) — and, through every pair of rows, ṡ: the maximum-velocity
    curve in C_u and the lowest feasible speed in C_l (eq. (7)).

    * :class:`TorqueLimit` – the path dynamics τ = M(s) s̈ + C(s) ṡ² + g(s) between
      ``bounds(q, dq)``: :class:`ConstantTorqueLimit` (fixed bounds per joint),
      :class:`TorqueSpeedCurve` (available torque falls linearly from a stall value to
      zero at a no-load speed, at the joint speed q̇_i = q'_i(s) ṡ) and
      :class:`CallableTorqueLimit` (any user function ``f(q, dq) -> (tau_min, tau_max)``);
    * :class:`JointAccelerationLimit` – q̈ = q' s̈ + q'' ṡ² between a_min and a_max:
      the rows (q'_i, q''_i, 0) (:class:`kinoreach.xset.rows.AffineRows`).

``"speed"`` (:class:`SpeedLimit`)
    candidate bounds on ṡ² as functions of s alone; the lowest upper candidate (with
    the maximum-velocity curve) is C_u(s), the highest lower one C_l(s) (eq. (7)).
    They never enter D and A.

    * :class:`JointVelocityLimit` – |q'_i(s)| ṡ ≤ v_i;
    * :class:`KineticEnergyLimit` – ½ ṡ² q'ᵀ M_L(q) q' ≤ E_max;
    * :class:`EndEffectorSpeedLimit` – ‖J_v(q) q'‖ ṡ ≤ v_max for a chosen frame;
    * :class:`VelocityCurve` – ṡ ≤ f(s) (or ṡ ≥ f(s)) from a callable or a table.

A problem has at most one torque limit (none given: the robot's constant limits) and
any number of the others. The paper's Assumption 2 requires the torque bounds to be
locally Lipschitz in the state; the torque–speed curve is (its Lipschitz constant is
stall/no-load speed) and a user callable must be too. kinoreach does not check it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.validation import MAX_MAGNITUDE, as_scalar, as_vector
from ..errors import InvalidInputError
from .dynamics import PathSample
from .robot import configuration

Array = NDArray[np.float64]
#: the two kinds of :class:`Limit`
LimitKind = Literal["rows", "speed"]
#: how a :class:`SpeedLimit` depends on a payload's mass (its rule 9)
PayloadRule = Literal["independent", "affine"] | None


# ------------------------------------------------------------------------ the contract
class Limit(ABC):
    """A limit of a :class:`~kinoreach.Problem`: rows of eq. (1) or bounds on ṡ.

    A limit promises, as SciPy's ``OdeSolver`` states its own contract:

    1. ``kind``, a class attribute, is ``"rows"`` (a :class:`RowLimit`) or
       ``"speed"`` (a :class:`SpeedLimit`) and says where the limit enters X (the
       module docstring); the problem sorts its limits by it.
    2. ``name`` is a short identifier: the label of its candidate columns
       (:meth:`~kinoreach.Problem.active_constraint`, :meth:`~kinoreach.Problem.limit_curves`).
    3. ``bind(model)`` is called once, when the problem is made, with the robot's
       pinocchio model: it checks sizes and resolves names (frames) and raises
       :class:`~kinoreach.errors.InvalidInputError` naming the field. The limit is not
       changed afterwards; one limit object may serve several problems of one robot.
    4. Its values are pure functions of their arguments (the problem keeps tables of
       them) and never NaN; ``inf`` means "does not bind".
    5. ``describe()`` is a JSON-ready dict of its parameters, with the key ``"kind"``
       naming it (:meth:`~kinoreach.Problem.describe`, result files).
    """

    kind: ClassVar[LimitKind]
    name: str = "limit"

    def bind(self, model: pin.Model) -> None:
        """Resolve anything that needs the robot model (frame ids, sizes)."""

    def describe(self) -> dict[str, object]:
        return {"kind": self.name}


class RowLimit(Limit):
    """A limit of the first kind: rows lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k of eq. (1).

    Beyond :class:`Limit`'s obligations:

    6. ``is_constant`` is True when the bounds do not depend on the state; with
       constant bounds every row pair is affine in ṡ² and X(s) is in closed form.
    7. The rows are those of its family, and the family fixes how they are built:
       a :class:`TorqueLimit` bounds the path dynamics (M(s), C(s), g(s)) by
       ``bounds(q, dq)`` (subclass it for other torque bounds; at most one per
       problem); a :class:`JointAccelerationLimit` bounds (q', q'', 0) by constant
       ``a_min``, ``a_max``. A problem refuses other row limits.
    """

    kind: ClassVar[LimitKind] = "rows"
    is_constant: bool = False


class SpeedLimit(Limit):
    """A limit of the second kind: candidate bounds on ṡ² as functions of s.

    Beyond :class:`Limit`'s obligations:

    6. ``n_upper`` and ``n_lower`` are its numbers of candidate columns on each side
       (fixed once bound).
    7. ``upper_sq(model, data, sample)`` is ``(len(sample), n_upper)``: ṡ² ≤ each
       column (``inf`` where it does not bind); ``lower_sq`` is ``(len(sample),
       n_lower)``: ṡ² ≥ each column (``0`` where it does not bind). Both are ≥ 0 and
       depend on s alone (through the sample: q, q', q'', M(s), ...), never on ṡ;
       ``data`` is a scratch buffer of ``model``.
    8. ``breakpoints()`` are the s where the limit itself has kinks (table points):
       the kink search adds those where the limit is active.
    9. ``payload`` says how it meets a payload of uncertain mass
       (:mod:`kinoreach.model.payload`): ``"independent"`` (a limit of the path
       alone), ``"affine"`` (its bound on ṡ² holds at every mass of the range when
       it holds at both ends: evaluated at both, the tighter kept) or None (unknown:
       a problem with a payload range refuses it).
    """

    kind: ClassVar[LimitKind] = "speed"
    payload: ClassVar[PayloadRule] = None
    #: number of candidate columns returned by :meth:`upper_sq` / :meth:`lower_sq`
    n_upper: int = 0
    n_lower: int = 0

    def upper_sq(self, model: pin.Model, data: pin.Data, sample: PathSample) -> Array:
        return np.empty((len(sample), 0))

    def lower_sq(self, model: pin.Model, data: pin.Data, sample: PathSample) -> Array:
        return np.empty((len(sample), 0))

    def breakpoints(self) -> Array:
        """Values of s where the limit itself has kinks (e.g. table points)."""
        return np.empty(0)


#: the former name of :class:`SpeedLimit` (limits on ṡ as functions of the state s)
StateLimit = SpeedLimit


# --------------------------------------------------------------------- torque limits
class TorqueLimit(RowLimit):
    """Joint torque bounds as a function of the joint state: the rows M(s), C(s), g(s)."""

    name = "torque"

    @abstractmethod
    def bounds(self, q: Array, dq: Array) -> tuple[Array, Array]:
        """Return ``(tau_min, tau_max)``, each of shape ``q.shape == (n, nv)``."""

    def nominal(self) -> tuple[Array, Array]:
        """Bounds at rest, used for reports and plots."""
        raise NotImplementedError

    def describe(self) -> dict[str, object]:
        """The class name and, where known, the bounds at rest (:meth:`nominal`)."""
        try:
            tmin, tmax = self.nominal()
        except NotImplementedError:
            return {"kind": type(self).__name__}
        return {"kind": type(self).__name__, "min": tmin.tolist(), "max": tmax.tolist()}


class ConstantTorqueLimit(TorqueLimit):
    """Fixed torque bounds ``tau_min < tau_max`` per joint."""

    is_constant = True

    def __init__(self, tau_min: ArrayLike, tau_max: ArrayLike) -> None:
        self.tau_min = as_vector(tau_min, "torque_limits.min", max_abs=MAX_MAGNITUDE)
        self.tau_max = as_vector(tau_max, "torque_limits.max", self.tau_min.shape[0],
                                 max_abs=MAX_MAGNITUDE)
        if np.any(self.tau_min >= self.tau_max):
            i = int(np.argmax(self.tau_min >= self.tau_max))
            raise InvalidInputError(
                f"torque_limits: joint {i} has min {self.tau_min[i]} >= max {self.tau_max[i]}")

    def bounds(self, q: Array, dq: Array) -> tuple[Array, Array]:
        shape = q.shape
        return np.broadcast_to(self.tau_min, shape), np.broadcast_to(self.tau_max, shape)

    def nominal(self) -> tuple[Array, Array]:
        return self.tau_min.copy(), self.tau_max.copy()


class TorqueSpeedCurve(TorqueLimit):
    """Linear torque–speed curve of a DC motor, per joint.

    ``|τ_i| ≤ stall_i · max(0, 1 − |q̇_i| / no_load_speed_i)``. Lipschitz in q̇ with
    constant ``stall_i / no_load_speed_i`` (Assumption 2 holds).
    """

    def __init__(self, stall: ArrayLike, no_load_speed: ArrayLike) -> None:
        self.stall = as_vector(stall, "torque_speed.stall", max_abs=MAX_MAGNITUDE)
        self.no_load_speed = as_vector(no_load_speed, "torque_speed.no_load_speed",
                                       self.stall.shape[0], max_abs=MAX_MAGNITUDE)
        if np.any(self.stall <= 0):
            raise InvalidInputError(f"torque_speed.stall: must be > 0, got {self.stall.tolist()}")
        if np.any(self.no_load_speed <= 0):
            raise InvalidInputError(
                f"torque_speed.no_load_speed: must be > 0, got {self.no_load_speed.tolist()}")

    def bounds(self, q: Array, dq: Array) -> tuple[Array, Array]:
        avail = self.stall * np.clip(1.0 - np.abs(dq) / self.no_load_speed, 0.0, 1.0)
        return -avail, avail

    def nominal(self) -> tuple[Array, Array]:
        return -self.stall.copy(), self.stall.copy()


class CallableTorqueLimit(TorqueLimit):
    """User torque bounds ``fn(q, dq) -> (tau_min, tau_max)``.

    ``fn`` receives arrays of shape ``(n, nv)`` and must return two arrays of that
    shape with ``tau_min < tau_max``. It must be locally Lipschitz (Assumption 2).
    """

    def __init__(self, fn: Callable[[Array, Array], tuple[ArrayLike, ArrayLike]],
                 nominal: tuple[ArrayLike, ArrayLike] | None = None) -> None:
        if not callable(fn):
            raise InvalidInputError(f"torque_limits: expected a callable, got {fn!r}")
        if nominal is not None:
            if not isinstance(nominal, (tuple, list)) or len(nominal) != 2:
                raise InvalidInputError(f"torque_limits.nominal: expected (tau_min, tau_max), "
                                        f"got {nominal!r:.60}", field="torque_limits.nominal")
            nominal = (as_vector(nominal[0], "torque_limits.nominal.min", max_abs=MAX_MAGNITUDE),
                       as_vector(nominal[1], "torque_limits.nominal.max", max_abs=MAX_MAGNITUDE))
        self.fn = fn
        self._nominal = nominal

    def bounds(self, q: Array, dq: Array) -> tuple[Array, Array]:
        lo, hi = self.fn(q, dq)
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        if lo.shape != q.shape or hi.shape != q.shape:
            raise InvalidInputError(
                f"torque_limits: callable returned shapes {lo.shape}, {hi.shape}; "
                f"expected {q.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise InvalidInputError("torque_limits: callable returned non-finite bounds")
        crossed = lo > hi
        if np.any(crossed):
            k, j = (int(i) for i in np.argwhere(crossed)[0])
            raise InvalidInputError(
                f"torque_limits: callable returned tau_min > tau_max for joint {j}: "
                f"min = {lo[k, j]:.6g} > max = {hi[k, j]:.6g} at q = "
                f"{np.round(q[k], 6).tolist()}, dq = {np.round(dq[k], 6).tolist()}",
                field="torque_limits")
        return lo, hi

    def nominal(self) -> tuple[Array, Array]:
        if self._nominal is None:
            raise NotImplementedError("CallableTorqueLimit without nominal bounds")
        return (np.asarray(self._nominal[0], float), np.asarray(self._nominal[1], float))


def as_torque_limit(value: object, nv: int) -> TorqueLimit:
    """Accept a :class:`TorqueLimit`, a ``(tau_min, tau_max)`` pair or a callable."""
    if isinstance(value, TorqueLimit):
        out = value
    elif callable(value):
        out = CallableTorqueLimit(value)
    else:
        try:
            lo, hi = value  # type: ignore[misc]
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"torque_limits: expected (tau_min, tau_max), a TorqueLimit or a callable, "
                f"got {value!r}") from exc
        out = ConstantTorqueLimit(lo, hi)  # type: ignore[has-type]
    for attr in ("tau_min", "stall"):
        arr = getattr(out, attr, None)
        if arr is not None and arr.shape[0] != nv:
            raise InvalidInputError(f"torque_limits: expected {nv} joints, got {arr.shape[0]}")
    return out


# ------------------------------------------------------------------- speed limits
def _bound_sq(limit: float | Array, rate: Array) -> Array:
    """ṡ² bound from ``rate · ṡ ≤ limit``: (limit / rate)², inf where rate = 0."""
    with np.errstate(divide="ignore"):
        return np.where(rate > 0, (limit / np.where(rate > 0, rate, 1.0)) ** 2, np.inf)


class JointVelocityLimit(SpeedLimit):
    """|q̇_i| = |q'_i(s)| ṡ ≤ v_i for every joint (``inf`` disables a joint)."""

    name = "joint_velocity"
    payload: ClassVar[PayloadRule] = "independent"

    def __init__(self, v_max: ArrayLike) -> None:
        v = as_vector(v_max, "limits.joint_velocity", finite=False, max_abs=MAX_MAGNITUDE)
        if v.ndim != 1 or np.any(np.isnan(v)) or np.any(v <= 0):
            raise InvalidInputError(
                f"limits.joint_velocity: expected positive numbers, got {np.asarray(v_max).tolist()}",
                field="limits.joint_velocity")
        self.v_max = v
        self.n_upper = v.shape[0]

    def bind(self, model: pin.Model) -> None:
        if self.v_max.shape[0] != model.nv:
            raise InvalidInputError(
                f"limits.joint_velocity: expected {model.nv} values, got {self.v_max.shape[0]}",
                field="limits.joint_velocity")

    def upper_sq(self, model, data, sample):
        return _bound_sq(self.v_max, np.abs(sample.dq))

    def describe(self):
        return {"kind": self.name, "max": self.v_max.tolist()}


class KineticEnergyLimit(SpeedLimit):
    """Kinetic energy ½ q̇ᵀ M_L q̇ = ½ ṡ² q'ᵀ M(s) ≤ E_max (joules)."""

    name = "kinetic_energy"
    n_upper = 1
    payload: ClassVar[PayloadRule] = "affine"  # ½ ṡ² q'ᵀ M_L q' is affine in the mass

    def __init__(self, e_max: float) -> None:
        self.e_max = as_scalar(e_max, "limits.kinetic_energy", positive=True, max_abs=MAX_MAGNITUDE)

    def upper_sq(self, model, data, sample):
        # q'ᵀ M_L q' = q' · M(s) since M(s) = M_L q'
        inertia = np.einsum("ij,ij->i", sample.dq, sample.M)
        with np.errstate(divide="ignore"):
            return np.where(inertia > 0, 2.0 * self.e_max / np.where(inertia > 0, inertia, 1.0),
                            np.inf)[:, None]

    def describe(self):
        return {"kind": self.name, "max": self.e_max}


class EndEffectorSpeedLimit(SpeedLimit):
    """Linear speed of a frame ‖J_v(q) q'(s)‖ ṡ ≤ v_max (m/s).

    ``J_v`` is the translational part of the frame Jacobian in the
    ``LOCAL_WORLD_ALIGNED`` convention (the frame origin's velocity in world axes).
    """

    name = "ee_speed"
    payload: ClassVar[PayloadRule] = "independent"
    n_upper = 1

    def __init__(self, frame: str, v_max: float) -> None:
        if not isinstance(frame, str) or not frame:
            raise InvalidInputError(f"limits.ee_speed.frame: expected a frame name, got {frame!r}",
                                    field="limits.ee_speed.frame")
        self.frame = frame
        self.v_max = as_scalar(v_max, "limits.ee_speed.max", positive=True, max_abs=MAX_MAGNITUDE)
        self._frame_id: int | None = None

    def bind(self, model: pin.Model) -> None:
        if not model.existFrame(self.frame):
            names = [f.name for f in model.frames]
            raise InvalidInputError(
                f"limits.ee_speed.frame: no frame {self.frame!r} in the model; "
                f"frames: {', '.join(names[-8:])} ...", field="limits.ee_speed.frame")
        self._frame_id = model.getFrameId(self.frame)

    def tip_speed_rate(self, model, data, sample) -> Array:
        """‖J_v q'‖ at each sample (tip speed per unit ṡ)."""
        assert self._frame_id is not None, "bind() first"
        rates = np.empty(len(sample))
        qc = configuration(model, sample.q)  # cos, sin of continuous joints
        for k in range(len(sample)):
            J = pin.computeFrameJacobian(model, data, qc[k], self._frame_id,
                                         pin.LOCAL_WORLD_ALIGNED)
            rates[k] = np.linalg.norm(J[:3] @ sample.dq[k])
        return rates

    def upper_sq(self, model, data, sample):
        return _bound_sq(self.v_max, self.tip_speed_rate(model, data, sample))[:, None]

    def describe(self):
        return {"kind": self.name, "frame": self.frame, "max": self.v_max}


class VelocityCurve(SpeedLimit):
    """A user curve ṡ ≤ f(s) (``side="upper"``) or ṡ ≥ f(s) (``side="lower"``).

    ``curve`` is a callable ``f(s_array) -> array`` (vectorised) or a table of
    ``(s, ṡ)`` points, interpolated linearly (its kinks are the table's s values).
    """

    name = "velocity_curve"
    payload: ClassVar[PayloadRule] = "independent"

    def __init__(self, curve: Callable[[Array], ArrayLike] | ArrayLike, side: str = "upper") -> None:
        if not isinstance(side, str) or side not in ("upper", "lower"):
            raise InvalidInputError(f"limits.velocity_curve.side: 'upper' or 'lower', got {side!r}")
        self.side = side
        self._fn: Callable[[Array], ArrayLike] | None = None
        self._table: Array | None = None
        if callable(curve):
            self._fn = curve
        else:
            try:
                table = np.asarray(curve, dtype=float)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(
                    "limits.velocity_curve: expected a callable or a table of (s, sd) rows",
                    field="limits.velocity_curve") from exc
            if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] < 2:
                raise InvalidInputError(
                    f"limits.velocity_curve: expected rows of (s, sd), got shape {table.shape}",
                    field="limits.velocity_curve")
            if not np.all(np.isfinite(table)):
                raise InvalidInputError("limits.velocity_curve: values must be finite",
                                        field="limits.velocity_curve")
            if np.any(np.diff(table[:, 0]) <= 0):
                raise InvalidInputError("limits.velocity_curve: s values must increase strictly",
                                        field="limits.velocity_curve")
            if table[0, 0] > 0 or table[-1, 0] < 1:
                raise InvalidInputError(
                    f"limits.velocity_curve: the table must cover s in [0, 1], got "
                    f"[{table[0, 0]}, {table[-1, 0]}]", field="limits.velocity_curve")
            if np.any(table[:, 1] < 0):
                raise InvalidInputError("limits.velocity_curve: sd values must be >= 0",
                                        field="limits.velocity_curve")
            self._table = table
        if side == "upper":
            self.n_upper = 1
        else:
            self.n_lower = 1

    def values(self, s: Array) -> Array:
        if self._table is not None:
            return np.interp(s, self._table[:, 0], self._table[:, 1])
        out = np.asarray(self._fn(s), dtype=float)  # type: ignore[misc]
        if out.shape != s.shape or not np.all(np.isfinite(out)) or np.any(out < 0):
            raise InvalidInputError(
                "limits.velocity_curve: the callable must return finite values >= 0 of the "
                "same shape as s")
        return out

    def upper_sq(self, model, data, sample):
        if self.side != "upper":
            return np.empty((len(sample), 0))
        return (self.values(sample.s) ** 2)[:, None]

    def lower_sq(self, model, data, sample):
        if self.side != "lower":
            return np.empty((len(sample), 0))
        return (self.values(sample.s) ** 2)[:, None]

    def breakpoints(self) -> Array:
        return self._table[:, 0].copy() if self._table is not None else np.empty(0)

    def describe(self):
        out: dict[str, object] = {"kind": self.name, "side": self.side}
        if self._table is not None:
            out["table"] = self._table.tolist()
        return out


# ------------------------------------------------------------- acceleration limits
class JointAccelerationLimit(RowLimit):
    """Joint acceleration bounds a_min,i ≤ q̈_i ≤ a_max,i (rad/s² or m/s²).

    With q̈ = q'(s) s̈ + q''(s) ṡ² each joint gives a row (M, C, g) = (q'_i, q''_i, 0)
    of eq. (1) with bounds [a_min,i, a_max,i]: it bounds s̈ (D, A) and, through the
    pairs with the torque rows, ṡ (the maximum-velocity curve). Where q'_i = 0 it is
    the state constraint a_min,i ≤ q''_i ṡ² ≤ a_max,i.

    Parameters
    ----------
    a_max
        Upper bounds, one per joint, finite and > 0.
    a_min
        Lower bounds, finite and < 0; default ``-a_max``.
    """

    name = "joint_acceleration"
    is_constant = True

    def __init__(self, a_max: ArrayLike, a_min: ArrayLike | None = None) -> None:
        field = "limits.joint_acceleration"
        self.a_max = as_vector(a_max, f"{field}.max")
        self.a_min = (-self.a_max.copy() if a_min is None
                      else as_vector(a_min, f"{field}.min", self.a_max.shape[0]))
        if np.any(self.a_max <= 0):
            raise InvalidInputError(f"{field}.max: must be > 0, got {self.a_max.tolist()}",
                                    field=f"{field}.max")
        if np.any(self.a_min >= 0):
            raise InvalidInputError(f"{field}.min: must be < 0, got {self.a_min.tolist()}",
                                    field=f"{field}.min")

    def bind(self, model: pin.Model) -> None:
        """Check the number of joints against the model."""
        if self.a_max.shape[0] != model.nv:
            raise InvalidInputError(
                f"limits.joint_acceleration: expected {model.nv} values, got "
                f"{self.a_max.shape[0]}", field="limits.joint_acceleration")

    def describe(self) -> dict[str, object]:
        return {"kind": self.name, "min": self.a_min.tolist(), "max": self.a_max.tolist()}


# ------------------------------------------------------------------ a list of limits
def split_limits(limits: object, nv: int, field: str = "limits"
                 ) -> tuple[TorqueLimit | None, list[SpeedLimit], list[JointAccelerationLimit]]:
    """The torque limit (or None), the speed limits and the joint acceleration limits of
    a list of :class:`Limit` objects, each group in the list's order.

    Raises
    ------
    InvalidInputError
        ``limits`` is not a list or tuple, an item is not a :class:`Limit` (or is a
        :class:`RowLimit` of neither family), or there are two torque limits; the field
        is ``limits[k]`` for item k.
    """
    if isinstance(limits, (Limit, str, bytes, dict)) or not isinstance(limits, (list, tuple)):
        raise InvalidInputError(
            f"{field}: expected a list of limits (RowLimit or SpeedLimit objects), got "
            f"{type(limits).__name__} {limits!r:.60}", field=field)
    torque: TorqueLimit | None = None
    speed: list[SpeedLimit] = []
    accel: list[JointAccelerationLimit] = []
    for k, lim in enumerate(limits):
        at = f"{field}[{k}]"
        if isinstance(lim, TorqueLimit):
            if torque is not None:
                raise InvalidInputError(
                    f"{at}: a second torque limit ({type(lim).__name__} after "
                    f"{type(torque).__name__}); a problem has at most one", field=at)
            torque = as_torque_limit(lim, nv)
        elif isinstance(lim, JointAccelerationLimit):
            accel.append(lim)
        elif isinstance(lim, SpeedLimit):
            speed.append(lim)
        elif isinstance(lim, RowLimit):
            raise InvalidInputError(
                f"{at}: {type(lim).__name__} is a row limit of neither family: subclass "
                f"TorqueLimit for torque bounds, or use JointAccelerationLimit", field=at)
        else:
            raise InvalidInputError(
                f"{at}: expected a limit (a RowLimit such as ConstantTorqueLimit or "
                f"JointAccelerationLimit, or a SpeedLimit such as JointVelocityLimit), got "
                f"{type(lim).__name__} {lim!r:.60}", field=at)
    return torque, speed, accel
