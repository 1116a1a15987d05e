"""Models derived from a robot's: joints locked (:meth:`kinoreach.Robot.lock`); a
payload fixed to a frame is :mod:`kinoreach.model.payload`'s."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.validation import as_scalar
from ..errors import InvalidInputError


class Lockable(Protocol):
    """What :func:`locked_model` reads of a robot (:class:`kinoreach.Robot` is one)."""

    @property
    def model(self) -> pin.Model: ...
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def nv(self) -> int: ...
    @property
    def position_limits(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def configuration(self, q: ArrayLike) -> NDArray[np.float64]: ...


def locked_model(robot: Lockable, values: Mapping[str, float]
                 ) -> tuple[pin.Model, NDArray[np.intp]]:
    """The reduced model of ``robot`` with the joints ``values`` fixed, and the velocity
    indices of the joints that remain (see :meth:`kinoreach.Robot.lock`)."""
    if not isinstance(values, Mapping) or not values:
        raise InvalidInputError(
            f"robot.lock: expected a non-empty {{joint_name: value}} mapping, got {values!r}",
            field="robot.lock")
    unknown = [n for n in values if n not in robot.joint_names]
    if unknown:
        raise InvalidInputError(
            f"robot.lock: unknown joints {unknown}; the joints of {robot.name!r} are "
            f"{list(robot.joint_names)}", field="robot.lock")
    if len(values) == robot.nv:
        raise InvalidInputError(
            f"robot.lock: locking every joint of {robot.name!r} leaves nothing to move",
            field="robot.lock")
    angles = np.zeros(robot.nv)
    lo, hi = robot.position_limits
    locked = []
    for name, value in values.items():
        i = robot.joint_names.index(name)
        v = as_scalar(value, f"robot.lock.{name}")
        if not lo[i] <= v <= hi[i]:
            raise InvalidInputError(
                f"robot.lock.{name}: {v:g} is outside the joint's limits "
                f"[{lo[i]:g}, {hi[i]:g}]", field=f"robot.lock.{name}")
        angles[i] = v
        locked.append(i)
    # reference configuration: the locked values, anything for the others
    q_ref = robot.configuration(angles)
    joint_ids = [1 + i for i in locked]  # joint i of the velocity order is model joint i + 1
    reduced = pin.buildReducedModel(robot.model, joint_ids, q_ref)
    keep = np.array([i for i in range(robot.nv) if i not in locked])
    return reduced, keep


#: words that name the joints of a gripper in the URDFs of arms (Panda, xArm, Kinova, ...)
GRIPPER_WORDS = ("finger", "gripper", "knuckle", "hand")


def joint_count_hint(robot: Lockable, given: int) -> str:
    """A hint for an array of ``given`` values on a robot with more joints: when the
    surplus are a gripper's joints, how to lock them (or to load the arm alone); else
    an empty string. MoveIt users think of a Panda as its 7 arm joints."""
    grip = [n for n in robot.joint_names if any(w in n.lower() for w in GRIPPER_WORDS)]
    if not grip or robot.nv - given != len(grip):
        return ""
    lo, hi = robot.position_limits
    mids = {n: float(0.5 * (lo[i] + hi[i])) if np.isfinite(lo[i] + hi[i]) else 0.0
            for i, n in enumerate(robot.joint_names) if n in grip}
    table = ", ".join(f"{n} = {v:g}" for n, v in mids.items())
    return (f"; {len(grip)} of its joints are the gripper's ({', '.join(grip)}): lock them "
            f"(problem file: [robot] lock = {{ {table} }}; Python: robot.lock({mids}))")
