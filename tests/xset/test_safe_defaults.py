"""Safe by default (issue #24): a problem applies the robot's own limits unless told
otherwise, and the paper's torque-only case says so explicitly."""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr

Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
WP = np.array([[0.0, -1.5, 1.2, -1.2, -1.5, 0.0], [0.9, -1.1, 0.9, -0.9, -1.1, 0.9],
               [1.8, -0.7, 0.4, -0.6, -0.8, 1.8]])


def test_a_problem_without_limit_keywords_holds_the_urdf_velocities():
    robot = kr.robots.ur5()
    traj = kr.time_optimal(kr.Problem(robot, kr.JointSpline(WP)))
    qd = traj.sample(traj.duration / 3000)["qd"]
    assert np.all(np.abs(qd) <= robot.velocity_limits * (1 + 1e-6))
    # and they bind: without them the same path is faster and breaks them
    free = kr.time_optimal(kr.Problem(robot, kr.JointSpline(WP), joint_velocity_limits=None))
    assert free.duration < traj.duration
    fast_qd = free.sample(free.duration / 3000)["qd"]
    assert np.any(np.abs(fast_qd) > robot.velocity_limits * 1.05)


def test_the_robots_own_acceleration_limits_apply_where_known():
    robot = kr.robots.kinematic(2, velocity=[10.0, 10.0], acceleration=[1.0, 2.0])
    problem = kr.Problem(robot, kr.JointLine([0.0, 0.0], [1.0, 1.0]))
    assert [a.a_max.tolist() for a in problem.accel_limits] == [[1.0, 2.0]]
    assert kr.Problem(robot, kr.JointLine([0.0, 0.0], [1.0, 1.0]),
                      joint_acceleration_limits=None).accel_limits == ()


def test_none_is_the_papers_torque_only_problem():
    robot = kr.robots.ur5()
    problem = kr.Problem(robot, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
    assert problem.limits == () and problem.accel_limits == ()


def test_a_robot_without_velocity_limits_adds_no_columns():
    robot = kr.robots.planar2r()  # its velocity limits are inf
    problem = kr.Problem(robot, kr.JointLine([0.3, 0.2], [1.4, -0.9]))
    assert problem.limits == ()


@pytest.mark.parametrize("kw", ["joint_velocity_limits", "joint_acceleration_limits"])
def test_a_misspelt_choice_is_refused(kw):
    robot = kr.robots.ur5()
    with pytest.raises(kr.InvalidInputError) as err:
        kr.Problem(robot, kr.JointLine(Q0, np.zeros(6)), **{kw: "robots"})
    assert err.value.field == kw


def test_a_limit_switched_off_is_said_when_the_result_exceeds_it():
    robot = kr.robots.ur5()
    off = kr.Problem(robot, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
    with pytest.warns(kr.LimitWarning, match=r"wrist_1_joint: 8\.5 against 3\.2"):
        traj = kr.time_optimal(off)
    over = traj.exceeded_robot_limits()
    assert set(over) == set(robot.joint_names)
    sampled = np.abs(traj.sample(traj.duration / 20000)["qd"]).max(axis=0)
    assert np.allclose([over[n][0] for n in robot.joint_names], sampled, rtol=1e-5)
    on = kr.time_optimal(kr.Problem(robot, kr.JointLine(Q0, np.zeros(6))))
    assert on.exceeded_robot_limits() == {}


def test_long_work_reports_its_phases_on_logging(caplog):
    import logging

    robot = kr.robots.ur5()
    problem = kr.Problem(robot, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
    with caplog.at_level(logging.INFO, logger="kinoreach"):
        kr.reach_avoid_set(problem, kr.Target(0.9, 2.0, 4.0), eps=0.01)
    phases = [r.getMessage() for r in caplog.records if r.name.startswith("kinoreach")]
    assert any("situation 6" in m for m in phases) and any("Algorithm 2" in m for m in phases)
