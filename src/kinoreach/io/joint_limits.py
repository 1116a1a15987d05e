"""The joint limits a problem enforces, and the robot's own that it does not: for the
joint-space figures, the report and the checks of exported trajectories."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..xset.problem import Problem, enforced_joint_velocity

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointLimitTable:
    """Per-joint bounds (``(nv,)`` arrays, ±inf where none) of a problem.

    ``position`` is the robot's (the problem checks its path against them);
    ``velocity`` and ``acceleration`` are the bounds the problem enforces (the
    tightest of its joint velocity / acceleration limits); ``unenforced_velocity`` the
    robot's own velocity limits (its URDF's) that the problem does not enforce
    (:meth:`~kinoreach.Problem.unenforced_velocity_limits`).
    """

    names: tuple[str, ...]
    position: tuple[Array, Array]
    velocity: Array
    acceleration: tuple[Array, Array]
    unenforced_velocity: Array


def joint_limit_table(problem: Problem) -> JointLimitTable:
    """The :class:`JointLimitTable` of ``problem``."""
    robot = problem.robot
    nv = robot.nv
    a_lo, a_hi = np.full(nv, -np.inf), np.full(nv, np.inf)
    for acc in problem.accel_limits:
        a_lo = np.maximum(a_lo, acc.a_min)
        a_hi = np.minimum(a_hi, acc.a_max)
    return JointLimitTable(names=tuple(robot.joint_names), position=robot.position_limits,
                           velocity=enforced_joint_velocity(problem.limits, nv),
                           acceleration=(a_lo, a_hi),
                           unenforced_velocity=problem.unenforced_velocity_limits())


def peak_jerk(t: Array, qdd: Array) -> Array:
    """Largest |d q̈ / dt| per joint of sampled joint accelerations ``qdd`` ``(n, nv)``
    at times ``t`` (finite differences between samples: what a controller fed these
    samples sees; a bang-bang s̈ makes it grow as the step shrinks)."""
    if t.size < 2:
        return np.zeros(qdd.shape[1])
    dt = np.diff(t)
    ok = dt > 0
    jerk = np.diff(qdd, axis=0)[ok] / dt[ok, None]
    return np.abs(jerk).max(axis=0) if jerk.size else np.zeros(qdd.shape[1])
