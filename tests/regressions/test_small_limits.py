"""Small limits give the same set in other units (issue #25: work scales with the
problem's geometry, not with 1/limit; case tiny-acceleration-limits in cases.py).

With joint acceleration limits a far below what the torques allow, only the
acceleration rows q' s̈ + q'' ṡ² ∈ [−a, a] bind, and they are homogeneous: (s, ṡ) is
admissible for a exactly when (s, ṡ / √a) is for a = 1. So R_ε scales as √a when ε
and the target do.
"""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr

LIMITS = (1e-3, 1e-6, 1e-9, 1e-12)


def _path(robot: kr.Robot) -> kr.JointSpline:
    rng = np.random.default_rng(3)
    lo, hi = robot.position_limits
    return kr.JointSpline(rng.uniform(0.4 * np.maximum(lo, -3.0), 0.4 * np.minimum(hi, 3.0),
                                      size=(5, robot.nv)))


def _scaled_set(robot: kr.Robot, path: kr.JointSpline, a: float) -> tuple[np.ndarray, ...]:
    """Z_u / √a, Z_l / √a on 2001 points and the set's situation, with the target and ε
    scaled by √a as well."""
    problem = kr.Problem(robot, path, extra_limits=[kr.JointAccelerationLimit([a] * robot.nv)],
                         joint_velocity_limits=None)
    c = float(problem.velocity_limit([1.0])[0])
    ras = kr.reach_avoid_set(problem, kr.Target(1.0, 0.0, 0.5 * c), 1e-2 * c)
    s = np.linspace(ras.s_min, 1.0, 2001)
    return ras.upper(s) / np.sqrt(a), ras.lower(s) / np.sqrt(a), np.array([ras.s_min])


@pytest.mark.parametrize("name", ["ur5", "xarm7"])
def test_the_set_scales_with_the_square_root_of_the_limit(name):
    robot = kr.robots.load(name)
    path = _path(robot)
    ref_u, ref_l, ref_s = _scaled_set(robot, path, LIMITS[0])
    for a in LIMITS[1:]:
        up, lo, s_min = _scaled_set(robot, path, a)
        np.testing.assert_array_equal(s_min, ref_s)
        np.testing.assert_allclose(up, ref_u, rtol=1e-12, atol=0, err_msg=f"Z_u at a = {a:g}")
        np.testing.assert_allclose(lo, ref_l, rtol=1e-12, atol=1e-300,
                                   err_msg=f"Z_l at a = {a:g}")
