"""Retime in one call (issue #24): waypoints and limits in, a trajectory that holds
them out, with or without a robot model, for the paths toppra users bring."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr

UR5 = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
       "wrist_2_joint", "wrist_3_joint")
RTOL = 1e-6


def _csv(path, names, wp):
    path.write_text(",".join(names) + "\n"
                    + "\n".join(",".join(f"{v:.9f}" for v in row) for row in wp) + "\n")
    return path


def _moveit(path, names, vel, acc):
    path.write_text("joint_limits:\n" + "".join(
        f"  {n}:\n    has_velocity_limits: true\n    max_velocity: {v}\n"
        f"    has_acceleration_limits: true\n    max_acceleration: {a}\n"
        for n, v, a in zip(names, vel, acc)))
    return path


def _rest_to_rest(traj):
    smp = traj.sample(traj.duration / 2000)
    top = smp["sd"].max()
    assert smp["sd"][0] <= 1e-9 * top and smp["sd"][-1] <= 1e-6 * top
    assert smp["s"][-1] == pytest.approx(1.0, abs=1e-12)
    return smp


def test_a_kinematic_robot_from_a_moveit_file_and_a_csv(tmp_path):
    names = [f"j{k}" for k in range(1, 5)]
    wp = np.random.default_rng(3).uniform(-1.0, 1.0, (12, 4))
    vel, acc = [1.0, 1.5, 2.0, 2.5], [3.0, 2.0, 4.0, 5.0]
    traj = kr.retime(_csv(tmp_path / "wp.csv", names, wp),
                     limits=_moveit(tmp_path / "joint_limits.yaml", names, vel, acc))
    smp = _rest_to_rest(traj)
    assert traj.problem.robot.joint_names == tuple(names)
    assert np.all(np.abs(smp["qd"]) <= np.array(vel) * (1 + RTOL))
    assert np.all(np.abs(smp["qdd"]) <= np.array(acc) * (1 + RTOL))
    # bound by its limits: some joint reaches its velocity or acceleration limit
    assert np.max(np.abs(smp["qd"]) / vel) > 0.99 or np.max(np.abs(smp["qdd"]) / acc) > 0.99


def test_the_ur5_holds_its_urdf_velocities_and_its_torques_by_rnea(tmp_path):
    robot = kr.robots.ur5()
    wp = np.array([[0.0, -1.5, 1.2, -1.2, -1.5, 0.0], [0.6, -1.2, 1.0, -1.0, -1.2, 0.5],
                   [1.2, -1.0, 0.6, -0.8, -1.0, 1.0], [1.6, -0.7, 0.3, -0.5, -0.7, 1.6]])
    traj = kr.retime(_csv(tmp_path / "wp.csv", UR5, wp), "ur5")
    smp = _rest_to_rest(traj)
    assert np.all(np.abs(smp["qd"]) <= robot.velocity_limits * (1 + RTOL))
    data = robot.model.createData()
    tau = np.array([pin.rnea(robot.model, data, q, qd, qdd)
                    for q, qd, qdd in zip(smp["q"], smp["qd"], smp["qdd"])])
    lo, hi = robot.torque_limits
    scale = np.maximum(np.abs(hi), np.abs(lo))
    assert np.all(tau <= hi + RTOL * scale) and np.all(tau >= lo - RTOL * scale)


def test_scaling_and_a_chosen_duration():
    names = ("a", "b")
    robot = kr.robots.kinematic(2, velocity=[1.0, 1.0], acceleration=[2.0, 2.0], names=names)
    wp = np.array([[0.0, 0.0], [0.5, 0.2], [1.0, 1.0]])
    full = kr.retime(wp, robot)
    half = kr.retime(wp, robot, velocity_scaling=0.5, acceleration_scaling=0.5)
    assert half.duration > full.duration * 1.4
    slow = kr.retime(wp, robot, duration=2.0 * full.duration)
    assert slow.duration == pytest.approx(2.0 * full.duration, rel=1e-6)


@pytest.mark.parametrize("step", [1e-7, 1e-3, 1.0])
def test_two_waypoints_and_tiny_motions(step):
    # toppra's default solver returns nothing on some of these
    robot = kr.robots.kinematic(3, velocity=[1.0] * 3, acceleration=[1.0] * 3)
    wp = np.array([[0.1, 0.2, 0.3], [0.1 + step, 0.2, 0.3 - step]])
    traj = kr.retime(wp, robot)
    smp = _rest_to_rest(traj)
    assert np.all(np.abs(smp["qd"]) <= 1.0 + RTOL) and np.all(np.abs(smp["qdd"]) <= 1.0 + RTOL)
    # bang-bang on the binding acceleration limit: T = 2 sqrt(d / a)
    assert traj.duration == pytest.approx(2.0 * np.sqrt(step / 1.0), rel=2e-3)


def test_no_robot_and_no_limits_is_refused():
    with pytest.raises(kr.InvalidInputError, match="robot: give a robot") as err:
        kr.retime(np.zeros((2, 2)))
    assert err.value.field == "robot"
