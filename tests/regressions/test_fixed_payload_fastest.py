"""The fastest trajectory of a UR5 carrying a fixed 5 kg (cases ur5-knot-dip and
ur5-ee-speed-exit in cases.py), checked by an independent RNEA: the payload added by
hand to a copy of the robot's Pinocchio model, torques at every node of the trajectory
(the path's knots among them) and every millisecond."""

from __future__ import annotations

from pathlib import Path as FsPath

import numpy as np
import pinocchio as pin

import kinoreach as kr
from helpers import check_fastest_from_rest

DATA = FsPath(__file__).parents[1] / "data"
KNOT_DIP = DATA / "ur5_knot_dip_15_waypoints.csv"
EE_EXIT = DATA / "ur5_ee_speed_exit_20_waypoints.csv"
#: the torque excess allowed by the independent check, relative to the limits
RNEA_RTOL = 1e-6


def _rnea_excess(base, frame, mass, com, inertia, traj):
    """The largest torque excess of ``traj`` over the base robot's limits, relative to
    them, by pin.rnea on the base model with the payload added to the frame's body."""
    model = pin.Model(base.model)
    fr = model.frames[model.getFrameId(frame)]
    body = pin.Inertia(mass, np.asarray(com, float), np.asarray(inertia, float))
    model.inertias[fr.parentJoint] = model.inertias[fr.parentJoint] + fr.placement.act(body)
    data = model.createData()
    t = np.unique(np.concatenate([traj.t, np.arange(0.0, traj.duration, 1e-3)]))
    qc = base.configuration(traj(t))
    qd, qdd = traj(t, 1), traj(t, 2)
    tau = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(qc, qd, qdd)])
    lo, hi = base.torque_limits
    return float((np.maximum(tau - hi, lo - tau) / np.maximum(np.abs(lo), np.abs(hi))).max())


def test_fastest_leaves_v_u_before_the_dip_of_a_at_a_knot():
    """5 kg at wrist_2_link (centre of mass 0.3 m off its axis), a 15-waypoint uniform
    spline: along the stretch of V^u over s in [0.166, 0.216], A dips below
    u = d(C_u²/2)/ds only on [-1.14e-4, +5.5e-5] around the knot s = 3/14, between two
    points (5e-4 apart) of the admissibility grid. fastest from rest leaves V^u before
    the knot: its torques hold by RNEA at every node (the knot among them), and its
    duration is the one of the range (0, 5) kg, whose heavy end binds on this path."""
    base = kr.robots.load("ur5")
    com = (0.0, -0.3, 0.0)
    path = kr.JointSpline.from_csv(KNOT_DIP, base, knots="uniform")
    problem = kr.Problem(base.with_payload("wrist_2_link", 5.0, com=com), path)
    fast = kr.time_optimal(problem)  # raised 'torque beyond its limit by 0.00477'
    assert np.isclose(fast.s_nodes, 3.0 / 14.0, rtol=0.0, atol=1e-13).any()
    assert _rnea_excess(base, "wrist_2_link", 5.0, com, np.zeros((3, 3)), fast) < RNEA_RTOL
    assert 1.0941 < fast.duration < 1.0943
    ras = kr.reach_avoid_set(problem, kr.Target(1.0, 0.0, 0.0), eps=1e-4)
    check_fastest_from_rest(problem, ras)


def test_fastest_with_an_end_effector_speed_limit_and_5_kg():
    """5 kg at tool0 and EndEffectorSpeedLimit("tool0", 1.0 m/s), a 20-waypoint uniform
    spline: the flight of maximum acceleration leaving the speed limit's V^u near
    s = 0.1844 starts tangent to it (the sweep stopped there with 'leaves R_eps at
    once'). fastest from rest reaches the target within the torque limits by RNEA and
    within the speed limit."""
    base = kr.robots.load("ur5")
    com, inertia = (0.0, 0.08, 0.06), np.diag([0.01, 0.01, 0.005])
    path = kr.JointSpline.from_csv(EE_EXIT, base, knots="uniform")
    limit = kr.EndEffectorSpeedLimit("tool0", 1.0)
    problem = kr.Problem(base.with_payload("tool0", 5.0, com=com, inertia=inertia), path,
                         extra_limits=[limit])
    fast = kr.time_optimal(problem)
    assert _rnea_excess(base, "tool0", 5.0, com, inertia, fast) < RNEA_RTOL
    s, sd = fast.s_nodes, fast.sd_nodes
    _, c_u = problem.constraint_bounds(s)
    assert np.all(sd <= c_u * (1 + 1e-9))
    assert 2.0642 < fast.duration < 2.0643


def test_the_heavy_end_of_a_mass_range_holds_at_the_knot():
    """The same path with the range (0, 5) kg: the heavy end binds, and its torques
    broke the limits by 0.48 % around the knot s = 3/14 unseen (the check of a result
    reads the light end's torques). By RNEA both ends and the middle hold."""
    base = kr.robots.load("ur5")
    com = (0.0, -0.3, 0.0)
    path = kr.JointSpline.from_csv(KNOT_DIP, base, knots="uniform")
    problem = kr.Problem(base.with_payload("wrist_2_link", (0.0, 5.0), com=com), path)
    fast = kr.time_optimal(problem)
    for mass in (0.0, 2.5, 5.0):
        assert _rnea_excess(base, "wrist_2_link", mass, com, np.zeros((3, 3)), fast) < RNEA_RTOL
    assert 1.0941 < fast.duration < 1.0943
