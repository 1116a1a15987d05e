"""The robot model: a Pinocchio model plus actuator limits."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path as FsPath

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.validation import MAX_MAGNITUDE, as_vector
from ..errors import InvalidInputError
from .check import check_model
from .derived import locked_model
from .loading import model_limits, urdf_model
from .payload import PayloadRange, payload_model, payload_range

#: what ``gravity=`` accepts: on (the model's own, or -9.81 along z), off, or a vector
Gravity = bool | ArrayLike


@dataclass(frozen=True, eq=False)
class Robot:
    """A serial manipulator: a :class:`pinocchio.Model` and its limits.

    Parameters
    ----------
    model
        The Pinocchio model. Every joint has one degree of freedom: revolute,
        prismatic, or continuous (unbounded revolute, ``nq = 2``: Pinocchio stores
        (cos θ, sin θ)). Paths, limits and outputs are always in joint angles θ
        (``nv`` numbers); :meth:`configuration` converts them for Pinocchio.
    torque_limits
        ``(tau_min, tau_max)``, each of length ``nv``, with ``tau_min < tau_max``.
        These are the constant (or stall) limits; state-dependent limits are given to
        :class:`kinoreach.Problem` (see :mod:`kinoreach.model.limits`).
    velocity_limits
        Joint speed limits ``v_i > 0`` (may be ``inf``): the URDF's ``velocity``.
    name
        A label used in outputs.
    joint_names
        The joints' names (default: the model's).
    acceleration_limits
        Joint acceleration limits ``a_i > 0`` (may be ``inf``), where the robot's are
        known (a MoveIt ``joint_limits.yaml``, :func:`kinoreach.robots.kinematic`);
        None when they are not (URDF has none).
    locked
        The joints :meth:`lock` fixed, ``(name, value)`` pairs (the note of what a
        catalogue arm without its gripper left out).
    payload
        A payload of uncertain mass (:meth:`with_payload`), or None; ``model`` is then
        the robot with the payload at its lightest.
    """

    model: pin.Model
    torque_limits: tuple[NDArray[np.float64], NDArray[np.float64]]
    velocity_limits: NDArray[np.float64]
    name: str = "robot"
    joint_names: tuple[str, ...] = field(default=())
    acceleration_limits: NDArray[np.float64] | None = None
    locked: tuple[tuple[str, float], ...] = ()
    payload: PayloadRange | None = None

    def __post_init__(self) -> None:
        _check_fields(self)

    @property
    def nv(self) -> int:
        """Number of joints (velocity coordinates)."""
        return int(self.model.nv)

    @property
    def continuous_joints(self) -> tuple[str, ...]:
        """Names of the continuous (unbounded revolute) joints, whose Pinocchio
        configuration is (cos θ, sin θ)."""
        return tuple(self.joint_names[i] for i in _continuous_indices(self.model))

    def configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        """Pinocchio configurations of joint angles, ``(..., nv)`` -> ``(..., nq)``: a
        continuous joint's θ becomes (cos θ, sin θ). For any path q going to Pinocchio."""
        return configuration(self.model, q)

    def inverse_dynamics(self, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike
                         ) -> NDArray[np.float64]:
        """Joint torques τ = RNEA(q, q̇, q̈) of this robot's model at joint states (each
        ``(n, nv)``, joint angles): any trajectory's torques, recomputed independently
        of the path dynamics (with a payload range, the lightest end's).

        Raises
        ------
        InvalidInputError
            ``q``, ``dq``, ``ddq``: not finite, or not ``(n, nv)`` each.
        """
        arrays = []
        for name, a in (("q", q), ("dq", dq), ("ddq", ddq)):
            arr = np.atleast_2d(np.asarray(a, dtype=float))
            if arr.ndim != 2 or arr.shape[1] != self.nv or not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name}: expected finite (n, {self.nv}) joint "
                                        f"values, got shape {arr.shape}", field=name)
            arrays.append(arr)
        qc, v, a = self.configuration(arrays[0]), arrays[1], arrays[2]
        if not qc.shape[0] == v.shape[0] == a.shape[0]:
            raise InvalidInputError(f"dq, ddq: expected {qc.shape[0]} rows like q, got "
                                    f"{v.shape[0]} and {a.shape[0]}", field="dq")
        data = self.model.createData()
        return np.array([pin.rnea(self.model, data, qc[k], v[k], a[k])
                         for k in range(qc.shape[0])]).reshape(qc.shape[0], self.nv)

    def lock(self, values: Mapping[str, float]) -> Robot:
        """A new robot with the joints ``values`` (``{joint_name: value}``) fixed.

        Built on :func:`pinocchio.buildReducedModel`; the remaining joints keep their
        order, names and torque / velocity / position limits. The value of a
        continuous joint is its angle. This robot is not changed.

        Raises
        ------
        InvalidInputError
            ``robot.lock``: an unknown joint name, a value that is not finite or
            outside the joint's position limits, or every joint locked.
        """
        if self.payload is not None:
            raise InvalidInputError("robot.lock: lock joints before adding a payload range",
                                    field="robot.lock")
        reduced, keep = locked_model(self, values)
        acc = self.acceleration_limits
        return replace(self, model=reduced,
                       torque_limits=(self.torque_limits[0][keep], self.torque_limits[1][keep]),
                       velocity_limits=self.velocity_limits[keep],
                       joint_names=tuple(self.joint_names[i] for i in keep),
                       acceleration_limits=None if acc is None else acc[keep],
                       locked=(*self.locked, *((n, float(v)) for n, v in values.items())))

    def with_payload(self, frame: str, mass: float | tuple[float, float],
                     com: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None
                     ) -> Robot:
        """A new robot carrying a rigid payload fixed to ``frame`` (this one unchanged).

        Parameters
        ----------
        frame
            A frame of the model (e.g. ``"tool0"``); the payload is added to the body
            of its parent joint, moved there with the frame's placement.
        mass
            Its mass in kg (``>= 0``), or ``(m_lo, m_hi)`` when it is only known to lie
            in that interval: every problem of the robot then holds for every mass in
            it (both ends' torque rows, :mod:`kinoreach.model.payload` says why).
        com
            Centre of mass in the frame's coordinates (m).
        inertia
            3×3 rotational inertia about the centre of mass, in the frame's axes,
            symmetric positive semi-definite: in kg·m² for one mass, per kg (m²) for a
            range; a point mass if omitted.

        Raises
        ------
        InvalidInputError
            ``robot.payload.*``: unknown frame, negative mass or m_lo ≥ m_hi, bad com or
            inertia, or a second range.
        """
        if isinstance(mass, (tuple, list, np.ndarray)):
            if self.payload is not None:
                raise InvalidInputError("robot.payload.mass: the robot has a payload range "
                                        "already; give one range", field="robot.payload.mass")
            rng = payload_range(self.model, frame, mass, com, inertia, self.name)
            return replace(self, model=rng.models[0], payload=rng)
        fixed = [payload_model(m, frame, mass, com, inertia, self.name)
                 for m in ((self.model,) if self.payload is None else self.payload.models)]
        return replace(self, model=fixed[0], payload=None if self.payload is None
                       else replace(self.payload, models=(fixed[0], fixed[1])))

    @property
    def position_limits(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(q_min, q_max)`` from the model (``±inf`` where the model has none).

        A joint whose range is empty (``lower == upper``, what URDF exporters write,
        as ``lower="0" upper="0"``, for unspecified limits) counts as unlimited, and
        so does a continuous joint. One entry per joint (``nv``), in joint angles.
        """
        idx_q = np.array([j.idx_q for j in self.model.joints[1:]])
        lo = np.asarray(self.model.lowerPositionLimit, dtype=float)[idx_q].copy()
        hi = np.asarray(self.model.upperPositionLimit, dtype=float)[idx_q].copy()
        unset = lo == hi
        unset[_continuous_indices(self.model)] = True
        lo[unset], hi[unset] = -np.inf, np.inf
        return lo, hi

    @classmethod
    def from_urdf(
        cls,
        path: str | FsPath,
        torque_limits: tuple[ArrayLike, ArrayLike] | None = None,
        velocity_limits: ArrayLike | None = None,
        *,
        gravity: Gravity = True,
        name: str | None = None,
    ) -> Robot:
        """Build a robot from a URDF file.

        Limits default to the URDF's ``effort`` (symmetric ``±effort``) and
        ``velocity`` attributes. A URDF whose effort limits are zero or missing needs
        explicit ``torque_limits``, and one where some joints have ``velocity="0"``
        needs ``velocity_limits`` (see :meth:`from_model`); otherwise
        :class:`InvalidInputError` is raised. The model must pass
        :func:`kinoreach.model.check.check_model` (finite positive masses, physical
        inertias, non-zero axes, no mimic, floating or planar joints; the message
        names the file and the link or joint). What the URDF parser prints on stderr
        goes into the message of that one :class:`InvalidInputError` instead, and a
        file the parser reported errors in (e.g. a ``nan`` mass, whose inertial it
        drops) is refused (``urdf``). ``gravity`` is as in :meth:`from_model`.
        """
        model, source = urdf_model(path)
        path = FsPath(path)
        return cls.from_model(model, torque_limits, velocity_limits, gravity=gravity,
                              name=name or path.stem, source=source)

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        torque_limits: tuple[ArrayLike, ArrayLike] | None = None,
        velocity_limits: ArrayLike | None = None,
        *,
        gravity: Gravity = True,
        name: str = "robot",
        source: str = "model",
    ) -> Robot:
        """Wrap a Pinocchio model, taking limits from it unless given.

        The model is copied, so the caller's model is never changed. ``gravity``:
        ``True`` keeps the model's gravity (Pinocchio's default is −9.81 m/s² along the
        base z axis), ``False`` zeroes it, and a vector ``[gx, gy, gz]`` (m/s², in the
        base frame) sets it — for a wall or ceiling mount, gravity expressed in the
        robot's base axes. A model with zero or missing effort limits needs
        ``torque_limits``; otherwise :class:`InvalidInputError` names
        ``robot.torque_limits``. Velocity limits default to the model's, where a
        missing (``inf``) one is none; a zero one (URDF ``velocity="0"``) on some
        joints needs ``velocity_limits`` (:class:`InvalidInputError` names
        ``robot.velocity_limits``), except in a model whose velocity and effort
        limits are all zero: what URDF exporters write when they have no limits
        (example-robot-data's double pendulum), so the robot has none. One number
        as ``velocity_limits`` is the limit of every joint. The model must pass
        :func:`kinoreach.model.check.check_model`.
        """
        if not isinstance(model, pin.Model):
            raise InvalidInputError(
                f"robot.model: expected a pinocchio.Model, got {type(model).__name__}",
                field="robot.model")
        if not isinstance(name, str):
            raise InvalidInputError(f"robot.name: expected a string, got {name!r:.60}",
                                    field="robot.name")
        if torque_limits is not None and (isinstance(torque_limits, (str, bytes, dict))
                                          or not _is_pair(torque_limits)):
            raise InvalidInputError(
                f"robot.torque_limits: expected a pair (tau_min, tau_max), got "
                f"{torque_limits!r:.80}", field="robot.torque_limits")
        check_model(model, source=source if source != "model" else f"robot {name!r}")
        model = pin.Model(model)
        model.gravity = gravity_motion(gravity, model.gravity)
        torque_limits, velocity_limits = model_limits(model, torque_limits, velocity_limits,
                                                      source)
        return cls(model=model, torque_limits=(
            as_vector(torque_limits[0], "torque_limits.min", max_abs=MAX_MAGNITUDE),
            as_vector(torque_limits[1], "torque_limits.max", max_abs=MAX_MAGNITUDE)),
                   velocity_limits=as_vector(velocity_limits, "velocity_limits", finite=False),
                   name=name)


def _check_fields(robot: Robot) -> None:
    """Check and normalise a :class:`Robot`'s fields (its ``__post_init__``)."""
    if not isinstance(robot.model, pin.Model):
        raise InvalidInputError(
            f"robot.model: expected a pinocchio.Model, got {type(robot.model).__name__} "
            f"{robot.model!r:.60}", field="robot.model")
    if not isinstance(robot.name, str):
        raise InvalidInputError(f"robot.name: expected a string, got {robot.name!r:.60}",
                                field="robot.name")
    check_model(robot.model, source=f"robot {robot.name!r}")
    nv = robot.model.nv
    if isinstance(robot.torque_limits, (str, bytes, dict)) or not _is_pair(robot.torque_limits):
        raise InvalidInputError(
            f"torque_limits: expected a pair (tau_min, tau_max), got {robot.torque_limits!r:.80}",
            field="torque_limits")
    tau_min = as_vector(robot.torque_limits[0], "torque_limits.min", nv, max_abs=MAX_MAGNITUDE)
    tau_max = as_vector(robot.torque_limits[1], "torque_limits.max", nv, max_abs=MAX_MAGNITUDE)
    if np.any(tau_min >= tau_max):
        i = int(np.argmax(tau_min >= tau_max))
        raise InvalidInputError(
            f"torque_limits: joint {i} has min {tau_min[i]} >= max {tau_max[i]}", field="torque_limits"
        )
    vel = as_vector(robot.velocity_limits, "velocity_limits", finite=False)
    if vel.shape != (nv,) or np.any(np.isnan(vel)) or np.any(vel <= 0):
        raise InvalidInputError(
            f"velocity_limits: expected {nv} positive values, got {vel.tolist()}"
        )
    object.__setattr__(robot, "torque_limits", (tau_min, tau_max))
    object.__setattr__(robot, "velocity_limits", vel)
    if robot.acceleration_limits is not None:
        acc = as_vector(robot.acceleration_limits, "robot.acceleration_limits", nv,
                        finite=False)
        if np.any(np.isnan(acc)) or np.any(acc <= 0):
            raise InvalidInputError(f"robot.acceleration_limits: expected {nv} positive "
                                    f"values, got {acc.tolist()}",
                                    field="robot.acceleration_limits")
        object.__setattr__(robot, "acceleration_limits", acc)
    if not isinstance(robot.joint_names, (tuple, list)) or (
            robot.joint_names and (len(robot.joint_names) != nv
                                  or not all(isinstance(n, str) for n in robot.joint_names))):
        raise InvalidInputError(
            f"robot.joint_names: expected {nv} strings, got {robot.joint_names!r:.80}",
            field="robot.joint_names")
    object.__setattr__(robot, "joint_names", tuple(robot.joint_names))
    if not robot.joint_names:
        names = tuple(robot.model.names[1:])
        object.__setattr__(robot, "joint_names", names)


def _is_pair(value: object) -> bool:
    """True for a sequence (or array) of exactly two items."""
    try:
        return len(value) == 2  # type: ignore[arg-type]
    except TypeError:
        return False


def gravity_motion(gravity: Gravity, default: pin.Motion) -> pin.Motion:
    """The gravity of a model from ``gravity=``: ``default`` for True, zero for False,
    else the linear vector ``[gx, gy, gz]`` (m/s², base frame)."""
    if isinstance(gravity, (bool, np.bool_)):
        return pin.Motion(default) if gravity else pin.Motion.Zero()
    g = as_vector(gravity, "robot.gravity", 3)
    return pin.Motion(g, np.zeros(3))


def _continuous_indices(model: pin.Model) -> NDArray[np.intp]:
    """Velocity indices of the joints with nq = 2 (continuous)."""
    return np.array([j.idx_v for j in model.joints[1:] if j.nq == 2], dtype=np.intp)


def configuration(model: pin.Model, q: ArrayLike) -> NDArray[np.float64]:
    """Joint angles ``(..., nv)`` -> Pinocchio configurations ``(..., nq)``: a continuous
    joint's θ becomes (cos θ, sin θ). ``q`` itself (as a float array) when nq = nv.
    :meth:`Robot.configuration` is the documented entry point."""
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"q: expected joint values, got {q!r:.60}", field="q") from exc
    if model.nq == model.nv:
        return arr
    if arr.shape[-1:] != (model.nv,):
        raise InvalidInputError(
            f"q: expected {model.nv} joint values in the last axis, got shape {arr.shape}",
            field="q")
    out = np.empty(arr.shape[:-1] + (model.nq,))
    for j in model.joints[1:]:
        theta = arr[..., j.idx_v]
        if j.nq == 2:
            out[..., j.idx_q] = np.cos(theta)
            out[..., j.idx_q + 1] = np.sin(theta)
        else:
            out[..., j.idx_q] = theta
    return out
