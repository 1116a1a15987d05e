"""The problems the engine's differential tests share."""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.model.limits import JointAccelerationLimit

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


@pytest.fixture(scope="module")
def paper():
    """The paper's UR5 JointLine, torque limits only (Section VI)."""
    return kr.Problem(kr.robots.ur5(), kr.JointLine(UR5_Q0, np.zeros(6)),
                      joint_velocity_limits=None)


@pytest.fixture(scope="module")
def xarm_accel():
    """A 7-joint xArm7 spline with joint acceleration limits (torque + acceleration rows)."""
    robot = kr.robots.load("xarm7")
    rng = np.random.default_rng(7)
    lo, hi = robot.position_limits
    wp = rng.uniform(0.4 * lo, 0.4 * hi, size=(6, robot.nv))
    return kr.Problem(robot, kr.JointSpline(wp),
                      extra_limits=[JointAccelerationLimit([5.0] * robot.nv, [-4.0] * robot.nv)],
                      joint_velocity_limits=None)
