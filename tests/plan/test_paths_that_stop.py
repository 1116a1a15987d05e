"""Paths that stop (issue #24): a clamped spline (q' = 0 at its ends), a via-point
where the arm comes to rest and goes on, a path that turns back are retimed rest to
rest within both limits; a path that stops and stays is refused by Assumption 1."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import quad

import kinoreach as kr
from kinoreach.model.moveit import JointLimits
from kinoreach.model.path import ArcLengthPath, find_stops, rest_pieces
from kinoreach.plan.chain import ChainTrajectory

RTOL = 1e-6
UR5_HOME = np.array([0.0, -1.5, 1.2, -1.2, -1.5, 0.0])


def _kinematic(n):
    vel = np.linspace(1.0, 1.5, n)
    acc = np.linspace(2.0, 3.0, n)
    return kr.robots.kinematic(n, velocity=vel, acceleration=acc), vel, acc


def _ur5_limits():
    robot = kr.robots.ur5()
    acc = np.array([6.0, 5.0, 7.0, 8.0, 8.0, 9.0])
    lim = JointLimits(tuple(robot.joint_names), robot.velocity_limits.copy(), acc)
    return robot, lim, acc


def _samples(traj):
    smp = traj.sample(traj.duration / 1500)
    top = np.abs(smp["qd"]).max()
    assert np.abs(smp["qd"][0]).max() <= 1e-9 * top
    assert np.abs(smp["qd"][-1]).max() <= 1e-6 * top
    return smp


def _within(smp, vel, acc):
    assert np.all(np.abs(smp["qd"]) <= vel * (1 + RTOL))
    assert np.all(np.abs(smp["qdd"]) <= acc * (1 + RTOL))
    # the limits bind: a trajectory slower than it need be fails this
    assert max(np.max(np.abs(smp["qd"]) / vel), np.max(np.abs(smp["qdd"]) / acc)) > 0.99


def _torques_within(robot, smp):
    data = robot.model.createData()
    tau = np.array([pin.rnea(robot.model, data, q, qd, qdd)
                    for q, qd, qdd in zip(smp["q"], smp["qd"], smp["qdd"])])
    lo, hi = robot.torque_limits
    scale = np.maximum(np.abs(hi), np.abs(lo))
    assert np.all(tau <= hi + RTOL * scale) and np.all(tau >= lo - RTOL * scale)


def _toppra_waypoints(seed, m, nv, centre=0.0, spread=1.0):
    """As toppra's examples make them: random waypoints at s = linspace(0, 1, m)."""
    wp = centre + spread * np.random.default_rng(seed).uniform(-1.0, 1.0, (m, nv))
    return wp, np.linspace(0.0, 1.0, m)


# ------------------------------------------------------------------ clamped splines
def test_a_clamped_spline_is_refused_as_it_is_but_retimes():
    robot, vel, acc = _kinematic(6)
    wp, s = _toppra_waypoints(0, 7, 6)
    path = kr.JointSpline(wp, s=s, bc_type="clamped")
    with pytest.raises(kr.AssumptionError, match="Assumption 1 fails"):
        kr.Problem(robot, path)
    stops = find_stops(path)
    assert [(st.s, st.kind) for st in stops] == [(0.0, "end"), (1.0, "end")]
    traj = kr.retime(path, robot)
    assert isinstance(traj, kr.PathTrajectory)
    smp = _samples(traj)
    _within(smp, vel, acc)
    assert np.allclose(smp["q"][0], wp[0], atol=1e-12)
    assert np.allclose(smp["q"][-1], wp[-1], atol=1e-12)
    # the retimed path is the spline's curve: it passes through every waypoint
    arc = traj.problem.path
    assert isinstance(arc, ArcLengthPath)
    assert np.abs(arc.q(arc.arc_fraction(s)) - wp).max() < 1e-10


@pytest.mark.parametrize("seed,m", [(1, 5), (2, 10)])
def test_a_clamped_spline_on_the_ur5_holds_velocity_acceleration_and_torque(seed, m):
    robot, lim, acc = _ur5_limits()
    wp, s = _toppra_waypoints(seed, m, 6, UR5_HOME, 0.4)
    traj = kr.retime(kr.JointSpline(wp, s=s, bc_type="clamped"), robot, limits=lim)
    smp = _samples(traj)
    _within(smp, robot.velocity_limits, acc)
    _torques_within(robot, smp)


# ------------------------------------------------------------------ turning back
def test_three_waypoints_turning_back_at_the_middle_one():
    robot, vel, acc = _kinematic(3)
    a, b = np.array([0.1, 0.2, 0.3]), np.array([0.9, -0.4, 0.8])
    path = kr.JointSpline([a, b, a])
    (stop,) = find_stops(path)
    assert stop.kind == "turn" and stop.s == pytest.approx(0.5, abs=1e-12)
    traj = kr.retime(path, robot)
    assert isinstance(traj, ChainTrajectory) and len(traj.segments) == 2
    assert len(traj.chainset.sets) == 2  # the set of each piece
    smp = _samples(traj)
    _within(smp, vel, acc)
    t_mid = traj.offsets[1]
    assert np.abs(traj([t_mid])[0] - b).max() < 1e-12
    assert np.abs(traj([t_mid], 1)).max() < 1e-9  # at rest at the middle waypoint
    # on a line, each leg is the trapezoid of its slowest joint: 0.8 rad at 1 rad/s, 2 rad/s²
    assert traj.durations == pytest.approx([1.3, 1.3], rel=1e-6)
    # one trajectory: continuous across the turn, exported as one JointTrajectory
    doc = traj.to_joint_trajectory(0.01)
    times = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
             for p in doc["points"]]
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(traj.duration, abs=1e-9)
    q = np.array([p["positions"] for p in doc["points"]])
    assert np.abs(np.diff(q, axis=0)).max() < 0.02


def test_a_turning_path_with_a_duration_shares_it_by_the_fastest_durations():
    robot, _, _ = _kinematic(3)
    a, b = np.array([0.1, 0.2, 0.3]), np.array([0.9, -0.4, 0.8])
    c = a + 0.25 * (b - a)
    path = kr.JointSpline([a, b, c])
    fast = kr.retime(path, robot)
    slow = kr.retime(path, robot, duration=1.5 * fast.duration)
    assert slow.duration == pytest.approx(1.5 * fast.duration, rel=1e-6)
    assert slow.durations == pytest.approx(1.5 * fast.durations, rel=1e-6)
    with pytest.raises(kr.InfeasibleError, match="duration"):
        kr.retime(path, robot, duration=0.5 * fast.duration)


def test_the_ur5_turning_back_at_a_middle_waypoint():
    robot, lim, acc = _ur5_limits()
    b = UR5_HOME + np.array([0.5, 0.3, -0.4, 0.3, 0.2, -0.5])
    traj = kr.retime(kr.JointSpline([UR5_HOME, b, UR5_HOME]), robot, limits=lim)
    assert isinstance(traj, ChainTrajectory)
    smp = _samples(traj)
    _within(smp, robot.velocity_limits, acc)
    _torques_within(robot, smp)
    t_mid = traj.offsets[1]
    assert np.abs(traj([t_mid])[0] - b).max() < 1e-12
    assert np.abs(traj([t_mid], 1)).max() < 1e-9
    assert traj.torque([0.0, t_mid, traj.duration]).shape == (3, 6)


# ------------------------------------------------------------------ arc length
def _line_with_stops(a, b):
    """The line from a to b as q = a + (b − a) f(x), f = x − sin(4πx) / (4π): it comes
    to rest at both ends and at x = 1/2, and goes on in the same direction."""
    d = b - a
    w = 4.0 * np.pi
    return kr.path_from((lambda x: a + np.outer(x - np.sin(w * x) / w, d),
                         lambda x: np.outer(1.0 - np.cos(w * x), d),
                         lambda x: np.outer(w * np.sin(w * x), d)), (0.0, 1.0))


def test_arc_length_of_a_line_that_stops_is_the_line_at_constant_speed():
    a, b = np.array([0.2, -0.3, 0.5]), np.array([1.0, 0.4, -0.2])
    path = _line_with_stops(a, b)
    kinds = [st.kind for st in find_stops(path)]
    assert kinds == ["end", "continue", "end"]
    (arc,), _ = rest_pieces(path)
    s = np.concatenate([np.linspace(0.0, 1.0, 1001), [0.5 - 1e-9, 0.5, 0.5 + 1e-9, 1e-12]])
    q, dq, ddq = arc.evaluate(s)
    length = float(np.linalg.norm(b - a))
    assert arc.length == pytest.approx(length, rel=1e-13)
    assert np.abs(q - (a + np.outer(s, b - a))).max() < 1e-10
    assert np.abs(np.linalg.norm(dq, axis=1) - length).max() < 1e-10 * length
    assert np.abs(dq - (b - a)).max() < 1e-9
    assert np.abs(ddq).max() < 1e-6
    # the same geometric path: q of the new s is q of the old σ(s)
    assert np.abs(q - path.q(arc.sigma(s))).max() < 1e-10
    # ... so it retimes as the straight line does, passing the via-point in motion
    robot, _, _ = _kinematic(3)
    t_line = kr.retime(kr.JointLine(a, b), robot).duration
    traj = kr.retime(path, robot)
    assert traj.duration == pytest.approx(t_line, rel=1e-6)
    assert traj.sd([0.5 * traj.duration])[0] > 0.1


def test_arc_length_of_a_spline_is_its_length_to_quadrature_accuracy():
    wp, s = _toppra_waypoints(4, 6, 4)
    path = kr.JointSpline(wp, s=s, bc_type="clamped")
    arc = ArcLengthPath(path)
    x = np.linspace(0.0, 1.0, 23)
    sig = arc.sigma(x)
    for xi, si in zip(x, sig):
        ell = quad(lambda u: np.linalg.norm(path.dq([u])[0]), 0.0, si,
                   points=[p for p in s[1:-1] if p < si], epsabs=1e-13, epsrel=1e-13,
                   limit=200)[0]
        assert ell == pytest.approx(xi * arc.length, abs=1e-11 * arc.length)
    q, dq, _ = arc.evaluate(x)
    assert np.abs(q - path.q(sig)).max() < 1e-10
    speed = np.linalg.norm(dq, axis=1)
    assert np.abs(speed - arc.length).max() < 1e-10 * arc.length  # Assumption 1 holds
    assert arc.check_assumption1(0.99 * arc.length) == pytest.approx(arc.length, rel=1e-10)
    # q' and q'' are the derivatives of q (central differences away from the ends)
    h = 1e-6
    xi = np.linspace(0.05, 0.95, 19)
    assert np.abs((arc.q(xi + h) - arc.q(xi - h)) / (2 * h) - arc.dq(xi)).max() \
        < 1e-6 * arc.length
    assert np.abs((arc.dq(xi + h) - arc.dq(xi - h)) / (2 * h) - arc.ddq(xi)).max() \
        < 1e-5 * np.abs(arc.ddq(xi)).max()
    # the spline's knots are the new path's breakpoints, at their arc fractions
    assert arc.breakpoints() == pytest.approx(arc.arc_fraction(s[1:-1]), abs=1e-15)


# ------------------------------------------------------------------ stops and stays
def test_a_path_that_stops_and_stays_is_refused_by_assumption_1():
    a, b = np.array([0.0, 0.1]), np.array([0.8, -0.5])

    def f(x):
        u1, u2 = np.clip(x / 0.4, 0, 1), np.clip((x - 0.6) / 0.4, 0, 1)
        g = lambda u: u ** 3 * (10 - 15 * u + 6 * u * u)  # noqa: E731
        return 0.5 * g(u1) + 0.5 * g(u2)

    def df(x):
        u1, u2 = np.clip(x / 0.4, 0, 1), np.clip((x - 0.6) / 0.4, 0, 1)
        g1 = lambda u: 30 * u * u * (1 - u) ** 2  # noqa: E731
        return 0.5 * g1(u1) / 0.4 + 0.5 * g1(u2) / 0.4

    def ddf(x):
        u1, u2 = np.clip(x / 0.4, 0, 1), np.clip((x - 0.6) / 0.4, 0, 1)
        g2 = lambda u: 60 * u * (1 - u) * (1 - 2 * u)  # noqa: E731
        return 0.5 * g2(u1) / 0.16 + 0.5 * g2(u2) / 0.16

    path = kr.path_from((lambda x: a + np.outer(f(x), b - a), lambda x: np.outer(df(x), b - a),
                         lambda x: np.outer(ddf(x), b - a)), (0.0, 1.0), check=False)
    assert any(st.kind == "stay" for st in find_stops(path))
    robot, _, _ = _kinematic(2)
    with pytest.raises(kr.AssumptionError, match="Assumption 1 fails") as err:
        kr.retime(path, robot)
    assert err.value.field == "path"
