"""Robot models of issue #11: locked joints, payloads, continuous joints, gravity
vectors (wall and ceiling mounts) and the catalogue of loadable robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr
from kinoreach.model.dynamics import project

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]

#: the README's X_T = {0.9} x [2, 4] with sd_max = 3: with 4 kg at the tool C_u(0.9) =
#: 3.22 < 4 (the UR5's 28 N m wrist limits), and X_T must lie inside X
UR5_TARGET = kr.Target(s=0.9, sd_min=2.0, sd_max=3.0)


@pytest.fixture(scope="module")
def kinova():
    return kr.robots.load("kinova")


@pytest.fixture(scope="module")
def panda():
    return kr.robots.load("panda", full=True)


# ----------------------------------------------------------------- lock
def test_panda_without_its_fingers_has_seven_joints_and_the_same_dynamics(panda):
    fingers = {"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.03}
    arm = panda.lock(fingers)
    assert arm.nv == 7 and panda.nv == 9
    assert arm.joint_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    for i in (0, 1):
        np.testing.assert_array_equal(arm.torque_limits[i], panda.torque_limits[i][:7])
        np.testing.assert_array_equal(arm.position_limits[i], panda.position_limits[i][:7])
    np.testing.assert_array_equal(arm.velocity_limits, panda.velocity_limits[:7])
    # RNEA of the reduced model = the first 7 rows of the full model's with the
    # fingers at their locked values and at rest
    rng = np.random.default_rng(4)
    full, red = panda.model.createData(), arm.model.createData()
    for _ in range(3):
        q, v, a = rng.uniform(-1, 1, size=(3, 7))
        q[3] = -1.5  # inside joint 4's range
        tau_full = pin.rnea(panda.model, full, np.r_[q, 0.01, 0.03], np.r_[v, 0, 0], np.r_[a, 0, 0])
        np.testing.assert_allclose(pin.rnea(arm.model, red, q, v, a), tau_full[:7],
                                   rtol=1e-12, atol=1e-12)
    assert panda.nv == 9  # the robot it came from is unchanged


@pytest.mark.parametrize("values, match", [
    ({"panda_thumb": 0.0}, r"robot.lock: unknown joints \['panda_thumb'\]"),
    ({"panda_finger_joint1": 0.5}, "robot.lock.panda_finger_joint1: 0.5 is outside"),
    ({}, "robot.lock: expected a non-empty"),
])
def test_lock_refuses_bad_values(panda, values, match):
    with pytest.raises(kr.InvalidInputError, match=match):
        panda.lock(values)


def test_lock_every_joint_is_refused():
    robot = kr.robots.planar2r()
    with pytest.raises(kr.InvalidInputError, match="leaves nothing to move"):
        robot.lock({"joint1": 0.0, "joint2": 0.0})
    one = robot.lock({"joint2": 0.0})  # a straight arm of length 2, mass 2: a pendulum
    assert one.nv == 1
    g = pin.rnea(one.model, one.model.createData(), np.array([0.0]), np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(g, [9.81 * (1.0 * 0.5 + 1.0 * 1.5)], rtol=1e-12)


# ----------------------------------------------------------------- payload
def _potential_gradient(model, frame, mass, com, q, h=1e-6):
    """∂/∂q of V = −m g·p(q), p the payload's centre in the world (central differences
    of forward kinematics: independent of RNEA)."""
    fid = model.getFrameId(frame)
    data = model.createData()
    g = model.gravity.linear

    def V(qq):
        pin.framesForwardKinematics(model, data, qq)
        return -mass * g @ (data.oMf[fid].act(np.asarray(com, float)))

    return np.array([(V(q + h * e) - V(q - h * e)) / (2 * h) for e in np.eye(q.size)])


def test_payload_gravity_torques_match_the_potential_energy(ur5):
    before = [ur5.model.inertias[j].mass for j in range(ur5.model.njoints)]
    com = np.array([0.02, -0.01, 0.05])
    heavy = ur5.with_payload("tool0", 3.0, com=com, inertia=np.diag([0.01, 0.02, 0.015]))
    assert [ur5.model.inertias[j].mass for j in range(ur5.model.njoints)] == before
    assert heavy.model.inertias[6].mass == pytest.approx(before[6] + 3.0, abs=1e-12)
    zero = np.zeros(6)
    for q in (np.array(UR5_Q0), np.array([0.3, -1.2, 0.8, 0.4, 1.1, -0.6])):
        d_tau = (pin.rnea(heavy.model, heavy.model.createData(), q, zero, zero)
                 - pin.rnea(ur5.model, ur5.model.createData(), q, zero, zero))
        np.testing.assert_allclose(d_tau, _potential_gradient(ur5.model, "tool0", 3.0, com, q),
                                   rtol=1e-7, atol=1e-8)


def test_heavier_payloads_shrink_the_reach_avoid_set(ur5):
    path = kr.JointLine(UR5_Q0, np.zeros(6))
    s = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 0.88])
    uppers = [kr.reach_avoid_set(kr.Problem(ur5.with_payload("tool0", m), path,
                                            joint_velocity_limits=None), UR5_TARGET,
                                 eps=0.01).upper(s) for m in (0.0, 2.0, 4.0)]
    ref = kr.reach_avoid_set(kr.Problem(ur5, path, joint_velocity_limits=None), UR5_TARGET, eps=0.01).upper(s)
    np.testing.assert_allclose(uppers[0], ref, rtol=1e-12)  # 0 kg changes nothing
    assert np.all(uppers[1] < uppers[0]) and np.all(uppers[2] < uppers[1])


@pytest.mark.parametrize("kwargs, field", [
    ({"frame": "nope", "mass": 1.0}, "robot.payload.frame"),
    ({"frame": "tool0", "mass": -1.0}, "robot.payload.mass"),
    ({"frame": "tool0", "mass": 1.0, "com": [0, 0]}, "robot.payload.com"),
    ({"frame": "tool0", "mass": 1.0, "inertia": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]},
     "robot.payload.inertia"),
])
def test_bad_payloads_name_their_field(ur5, kwargs, field):
    with pytest.raises(kr.InvalidInputError) as info:
        ur5.with_payload(**kwargs)
    assert info.value.field == field


# ----------------------------------------------------------------- continuous joints
def test_configuration_maps_continuous_angles_to_cos_sin(kinova):
    assert kinova.model.nq == 9 and kinova.nv == 6
    assert kinova.continuous_joints == ("j2s6s200_joint_1", "j2s6s200_joint_4",
                                        "j2s6s200_joint_6")
    q = np.array([[0.1, 3.0, 1.5, 0.4, -2.0, 7.0], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]])
    c = kinova.configuration(q)
    assert c.shape == (2, 9)
    np.testing.assert_array_equal(c[0], [np.cos(0.1), np.sin(0.1), 3.0, 1.5, np.cos(0.4),
                                         np.sin(0.4), -2.0, np.cos(7.0), np.sin(7.0)])
    np.testing.assert_array_equal(kinova.configuration(q[1]), c[1])
    lo, hi = kinova.position_limits
    assert lo.shape == (6,) and np.isinf(lo[[0, 3, 5]]).all() and np.isinf(hi[[0, 3, 5]]).all()
    np.testing.assert_array_equal(lo[[1, 2, 4]], kinova.model.lowerPositionLimit[[2, 3, 6]])
    ur5 = kr.robots.ur5()
    np.testing.assert_array_equal(ur5.configuration(q), q)


def test_continuous_and_revolute_double_pendulums_have_the_same_path_dynamics():
    limits = ([-5.0, -5.0], [5.0, 5.0])
    rev = kr.robots.load("double_pendulum", torque_limits=limits)
    cont = kr.robots.load("double_pendulum_continuous", torque_limits=limits)
    assert rev.model.nq == 2 and cont.model.nq == 4
    path = kr.JointSpline([[0.2, -0.4], [2.0, 0.5], [4.5, 1.5], [7.5, -1.0]])  # > 2 pi
    s = np.linspace(0, 1, 201)
    a = project(rev.model, rev.model.createData(), path, s)
    b = project(cont.model, cont.model.createData(), path, s)
    for name in ("M", "C", "g"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-12, atol=1e-13)
    tip = rev.model.frames[-1].name
    rates = [kr.EndEffectorSpeedLimit(tip, 1.0) for _ in range(2)]
    for lim, r in zip(rates, (rev, cont)):
        lim.bind(r.model)
    np.testing.assert_allclose(rates[1].tip_speed_rate(cont.model, cont.model.createData(), b),
                               rates[0].tip_speed_rate(rev.model, rev.model.createData(), a),
                               rtol=1e-12, atol=1e-13)
    # and the plotted stick figures (forward kinematics) agree
    from kinoreach.io.plot import _frame_positions

    for qk in path.q([0.0, 0.4, 1.0]):
        np.testing.assert_allclose(_frame_positions(cont.model, qk),
                                   _frame_positions(rev.model, qk), atol=1e-14)


def test_kinova_spline_solves_and_closed_loop_torques_match_rnea(kinova):
    wp = [[0, 2.9, 1.3, 0, 2.0, 0], [0.8, 3.3, 1.8, 1.0, 2.5, 1.5],
          [1.6, 3.0, 2.4, 2.5, 3.0, 3.5], [2.5, 2.6, 2.0, 3.5, 3.6, 7.0]]
    problem = kr.Problem(kinova, kr.JointSpline(wp), extra_limits=[
        kr.EndEffectorSpeedLimit("j2s6s200_end_effector", 2.0)], joint_velocity_limits=None)
    target = kr.Target(0.9, 0.5, 1.5)
    ras = kr.reach_avoid_set(problem, target, eps=0.01)
    x0 = (0.0, 0.5 * (ras.lower([0.0])[0] + ras.upper([0.0])[0]))  # inside R_eps (and X)
    run = kr.simulate(problem, ras.controller(), x0, target, rtol=1e-8, atol=1e-10)
    assert run.reached and run.max_torque_violation() <= 1e-9
    data = kinova.model.createData()
    qc = kinova.configuration(run.q)
    tau = np.array([pin.rnea(kinova.model, data, q, v, a) for q, v, a in zip(qc, run.dq, run.ddq)])
    np.testing.assert_allclose(run.tau, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())


def test_joints_with_several_degrees_of_freedom_are_refused():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(kr.InvalidInputError, match=r"several degrees of freedom \[\('ball'"):
        kr.Robot.from_model(model, torque_limits=(-np.ones(3), np.ones(3)))


# ----------------------------------------------------------------- gravity vectors
def test_planar_arm_gravity_vector_matches_the_closed_form():
    gx, gy = 3.0, -7.0
    robot = kr.robots.planar2r(lengths=(1.0, 0.8), masses=(2.0, 1.5), gravity=[gx, gy, 0.0])
    path = kr.JointLine([0.3, 0.2], [1.4, -0.9])
    smp = project(robot.model, robot.model.createData(), path, np.linspace(0, 1, 21))
    q1, q12 = smp.q[:, 0], smp.q[:, 0] + smp.q[:, 1]
    (l1, l2), (m1, m2) = (1.0, 0.8), (2.0, 1.5)

    def g_dot(dx, dy):  # g · ∂p/∂q for ∂p/∂q = (dx, dy)
        return gx * dx + gy * dy

    tau1 = -(m1 * g_dot(-l1 / 2 * np.sin(q1), l1 / 2 * np.cos(q1))
             + m2 * g_dot(-l1 * np.sin(q1) - l2 / 2 * np.sin(q12),
                          l1 * np.cos(q1) + l2 / 2 * np.cos(q12)))
    tau2 = -m2 * g_dot(-l2 / 2 * np.sin(q12), l2 / 2 * np.cos(q12))
    np.testing.assert_allclose(smp.g, np.c_[tau1, tau2], rtol=1e-12, atol=1e-12)
    # gravity normal to the arm's plane does no work; False is no gravity
    for g in ([0.0, 0.0, -9.81], False):
        flat = kr.robots.planar2r(gravity=g)
        sm = project(flat.model, flat.model.createData(), path, np.linspace(0, 1, 5))
        np.testing.assert_allclose(sm.g, 0.0, atol=1e-12)


def test_wall_mount_gravity_equals_a_rotated_base(ur5):
    # a UR5 on a wall: its base is turned by R in the world, gravity -9.81 z_world
    R = pin.utils.rotate("y", np.pi / 2) @ pin.utils.rotate("z", 0.3)
    turned = pin.Model(ur5.model)
    turned.jointPlacements[1] = pin.SE3(R, np.zeros(3)) * turned.jointPlacements[1]
    rotated = kr.Robot.from_model(turned, ur5.torque_limits, name="turned")
    # the same robot, its base upright, with gravity in the base's axes: R^T g
    wall = kr.robots.ur5(gravity=R.T @ np.array([0.0, 0.0, -9.81]))
    path = kr.JointLine(UR5_Q0, np.zeros(6))
    s = np.linspace(0, 1, 41)
    a = project(wall.model, wall.model.createData(), path, s)
    b = project(rotated.model, rotated.model.createData(), path, s)
    for name in ("M", "C", "g"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-10, atol=1e-10)
    assert np.abs(a.g - project(ur5.model, ur5.model.createData(), path, s).g).max() > 1.0
    target = kr.Target(0.9, 0.5, 1.0)
    ss = np.linspace(0, 0.85, 18)
    up = [kr.reach_avoid_set(kr.Problem(r, path, joint_velocity_limits=None), target, eps=0.01).upper(ss)
          for r in (wall, rotated)]
    np.testing.assert_allclose(up[0], up[1], rtol=1e-8)
    with pytest.raises(kr.InvalidInputError, match="robot.gravity: expected 3 values"):
        kr.robots.ur5(gravity=[0.0, -9.81])


# ----------------------------------------------------------------- catalogue
def test_available_lists_what_load_loads():
    names = kr.robots.available()
    for arm in ("planar2r", "ur5", "ur10", "panda", "kinova", "xarm7", "z1",
                "double_pendulum_continuous"):
        assert arm in names
    for floating in ("talos", "anymal", "solo12", "go2", "hyq", "romeo"):
        assert floating not in names
        with pytest.raises(kr.InvalidInputError, match="floating base") as info:
            kr.robots.load(floating)
        assert info.value.field == "robot.name"
    assert names == sorted(names)
    with pytest.raises(kr.UnknownRobotError, match="known: .*kinova"):
        kr.robots.load("kinova_gen3")
