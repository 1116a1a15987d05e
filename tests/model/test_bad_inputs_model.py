"""Bad or degenerate inputs to the model layer (issue #10, items 7-11, 13, 16): each
ends quickly in a correct result or a documented kinoreach error."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize_scalar

import kinoreach as kr
from kinoreach.model.dynamics import DynamicsCache, project
from kinoreach.model.path import Path

# ----------------------------------------------------------------- 7: Assumption 1


def test_assumption1_zero_speed_between_grid_points_is_found():
    # q' = 0 at s = 0.5000411, between the points of a 2001-point grid
    wp = [[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]]
    path = kr.JointSpline(wp, s=[0.0, 0.50012345, 1.0])
    with pytest.raises(kr.AssumptionError, match=r"path: .*s = 0\.50004") as info:
        kr.Problem(kr.robots.planar2r(), path, joint_velocity_limits=None)
    assert info.value.field == "path"
    # the same on the generic check (dense grid + bounded refinement)
    with pytest.raises(kr.AssumptionError, match=r"s = 0\.50004"):
        Path.check_assumption1(path)


def test_assumption1_spline_minimum_is_exact():
    rng = np.random.default_rng(1)
    path = kr.JointSpline(rng.normal(size=(6, 3)), s=np.r_[0, np.sort(rng.uniform(size=4)), 1])
    found = path.check_assumption1()
    s = np.linspace(0.0, 1.0, 100_001)
    norms = np.linalg.norm(path.dq(s), axis=1)
    k = int(np.argmin(norms))
    res = minimize_scalar(lambda x: np.linalg.norm(path.dq([x])[0]), method="bounded",
                          bounds=(s[max(k - 1, 0)], s[min(k + 1, s.size - 1)]),
                          options={"xatol": 1e-14})
    assert found <= norms[k]  # the exact minimum is never above a sample
    assert found == pytest.approx(res.fun, rel=1e-12)
    assert Path.check_assumption1(path) == pytest.approx(found, rel=1e-9, abs=1e-12)


def test_assumption1_line_and_point():
    assert kr.JointLine([0.0, 1.0], [3.0, 5.0]).check_assumption1() == pytest.approx(5.0)
    with pytest.raises(kr.AssumptionError, match="path: .*JointLine.*= 0 <"):
        kr.JointLine([0.5, 0.5], [0.5, 0.5]).check_assumption1()


@pytest.mark.parametrize("bc", ["natural", "clamped", "not-a-knot"])
def test_spline_boundary_condition_is_used(bc):
    from scipy.interpolate import CubicSpline

    wp = np.random.default_rng(2).normal(size=(6, 2))
    s = np.linspace(0.0, 1.0, 57)
    ref = CubicSpline(np.linspace(0.0, 1.0, 6), wp, bc_type=bc, axis=0)
    np.testing.assert_allclose(kr.JointSpline(wp, bc_type=bc).ddq(s), ref(s, 2), atol=1e-12)
    with pytest.raises(kr.InvalidInputError, match="path.bc_type"):
        kr.JointSpline(wp, bc_type="periodic-ish")


class _StopPath(Path):
    """A generic path (no exact check) with q' = 0 at s0, between grid points:
    q_j(s) = (s - s0)^3, so q' = 3 (s - s0)^2."""

    nv = 2

    def __init__(self, s0: float) -> None:
        self.s0 = s0

    def _q(self, s):
        return np.stack([(s - self.s0) ** 3, 2 * (s - self.s0) ** 3], axis=1)

    def _dq(self, s):
        return np.stack([3 * (s - self.s0) ** 2, 6 * (s - self.s0) ** 2], axis=1)

    def _ddq(self, s):
        return np.stack([6 * (s - self.s0), 12 * (s - self.s0)], axis=1)


def test_assumption1_generic_path_refines_between_grid_points():
    # on the grid the smallest |q'| is 3 sqrt(5) (2.3e-4)^2 ~ 3.5e-7 < 1e-6 already;
    # a grid offset of 4.9e-4 gives 1.6e-6 > alpha0 and only refinement finds the zero
    s0 = 0.3 + 0.49e-3
    with pytest.raises(kr.AssumptionError, match=r"s = 0\.30049"):
        _StopPath(s0).check_assumption1()


# ----------------------------------------------------------------- 8: PlanarArc branch
ARC = {"lengths": (1, 1), "center": (-1, 0), "radius": 0.3, "theta_start": -1.0,
       "theta_end": 1.3}


def _fk2r(q, l1=1.0, l2=1.0):
    return np.c_[l1 * np.cos(q[:, 0]) + l2 * np.cos(q[:, 0] + q[:, 1]),
                 l1 * np.sin(q[:, 0]) + l2 * np.sin(q[:, 0] + q[:, 1])]


def test_planar_arc_is_continuous_across_minus_x_axis():
    path = kr.PlanarArc(**ARC)
    s = np.linspace(0.0, 1.0, 20001)
    q, dq, _ = path.evaluate(s)
    # finite differences of q match q' (no 2 pi jump), and the tip is on the arc
    np.testing.assert_allclose(np.diff(q, axis=0) / np.diff(s)[:, None],
                               0.5 * (dq[1:] + dq[:-1]), atol=1e-4)
    th = ARC["theta_start"] + (ARC["theta_end"] - ARC["theta_start"]) * s
    tip = np.array(ARC["center"]) + ARC["radius"] * np.c_[np.cos(th), np.sin(th)]
    np.testing.assert_allclose(_fk2r(q), tip, atol=1e-12)
    # the branch at s = 0 is arctan2's
    assert -np.pi < q[0, 0] + np.arctan2(np.sin(q[0, 1]), 1 + np.cos(q[0, 1])) <= np.pi


def test_planar_arc_problem_sample_and_closed_loop_torques():
    robot = kr.robots.planar2r()
    path = kr.PlanarArc(**ARC)
    problem = kr.Problem(robot, path, joint_velocity_limits=None)
    s = np.linspace(0.0, 1.0, 4001)
    smp = problem.sample(s)
    assert np.abs(np.diff(smp.q, axis=0)).max() < 1e-2
    cache = problem.dynamics_cache
    assert cache is not None and cache.converged and cache.max_error <= 1e-10
    target = kr.Target(0.6, 0.5, 1.5)
    ras = kr.reach_avoid_set(problem, target, eps=1e-2)
    traj = kr.simulate(problem, ras.controller(), (0.0, 0.5 * float(ras.upper(np.array([0.0]))[0])), target)
    assert traj.reached
    np.testing.assert_allclose(traj.q, path.q(traj.s), atol=1e-12)
    assert np.abs(np.diff(traj.q, axis=0)).max() < 0.05
    data = robot.model.createData()
    rnea = np.array([pin.rnea(robot.model, data, q, v, a)
                     for q, v, a in zip(traj.q, traj.dq, traj.ddq)])
    np.testing.assert_allclose(traj.tau, rnea, rtol=1e-7, atol=1e-7 * np.abs(rnea).max())


class _JumpPath(Path):
    """A path whose q jumps by 2 pi at s = 0.37 (q' is the same on both sides)."""

    nv = 2

    def _q(self, s):
        return np.stack([s + 2 * np.pi * (s > 0.37), 0.5 + 0.2 * s], axis=1)

    def _dq(self, s):
        return np.tile([1.0, 0.2], (s.shape[0], 1))

    def _ddq(self, s):
        return np.zeros((s.shape[0], 2))


def test_dynamics_cache_missing_its_tolerance_is_not_used():
    robot = kr.robots.planar2r()
    path = _JumpPath()
    problem = kr.Problem(robot, path, joint_velocity_limits=None)
    s = np.linspace(0.0, 1.0, 1001)
    exact = project(robot.model, robot.model.createData(), path, s)
    smp = problem.sample(s)
    for name in ("q", "M", "C", "g"):
        np.testing.assert_allclose(getattr(smp, name), getattr(exact, name), rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    ref = kr.Problem(robot, path, cache_tol=None, joint_velocity_limits=None)
    for sk in (0.2, 0.37 + 1e-4, 0.5):
        assert problem.xset.accel_point(sk, 0.7) == pytest.approx(ref.xset.accel_point(sk, 0.7),
                                                             rel=1e-12)
    cache = DynamicsCache(robot.model, robot.model.createData(), path, max_panels=256)
    assert not cache.converged and cache.max_error > cache.tol


# ----------------------------------------------------------------- 9: C_u = inf figures
PENDULUM_URDF = """<robot name="pendulum">
  <link name="base"/><link name="l1">
   <inertial><mass value="1"/><origin xyz="0 0 -0.5"/>
   <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
   <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
</robot>"""


def _unbounded_case(kind, tmp_path, ur5):
    if kind == "pendulum":
        urdf = tmp_path / "pendulum.urdf"
        urdf.write_text(PENDULUM_URDF)
        return kr.Problem(kr.Robot.from_urdf(urdf), kr.JointLine([-1.0], [1.0]), joint_velocity_limits=None)
    if kind == "ur5_wrist3":
        q0 = np.array([np.pi / 2, -np.pi / 2, np.pi / 3, -np.pi / 2, -np.pi / 2, 0.0])
        q1 = q0.copy()
        q1[5] = 2.0
        return kr.Problem(ur5, kr.JointLine(q0, q1), joint_velocity_limits=None)
    # a straight 2R arm turning about joint 1 without gravity: C(s) = g(s) = 0
    return kr.Problem(kr.robots.planar2r(gravity=False), kr.JointLine([0.3, 0.0], [1.4, 0.0]),
                      joint_velocity_limits=None)


@pytest.mark.parametrize("kind", ["pendulum", "ur5_wrist3", "planar2r_no_gravity"])
def test_figures_with_unbounded_upper_limit(kind, tmp_path, ur5):
    from kinoreach.io import plot

    problem = _unbounded_case(kind, tmp_path, ur5)
    _, c_u = problem.constraint_bounds(np.linspace(0.0, 1.0, 101))
    assert np.all(np.isinf(c_u))  # the case: C_u = inf on the whole path
    target = kr.Target(0.8, 0.5, 1.0)
    ras = kr.reach_avoid_set(problem, target, eps=1e-2)
    traj = kr.simulate(problem, ras.controller(), (0.0, 0.6), target)
    top = max(float(np.max(ras.polylines()["upper"])), float(traj.sd.max()))
    fig = plot.phase_plane(ras, traj)
    ax = fig.axes[0]
    _, hi = ax.get_ylim()
    assert np.isfinite(hi) and top < hi < 10 * top  # the whole set, not a blank plot
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "C_u" in texts and "infty" in texts and "whole path" in texts
    for f in (fig, plot.triptych(ras, traj), plot.time_histories(traj)):
        f.savefig(tmp_path / "fig.png", dpi=30)  # draws: finite limits everywhere
        for a in f.axes:
            if a.get_visible() and a.name != "3d":
                assert np.all(np.isfinite(a.get_ylim())) and np.all(np.isfinite(a.get_xlim()))


# ----------------------------------------------------------------- 10: robots without limits
def test_load_robot_without_effort_limits_needs_torque_limits():
    with pytest.raises(kr.InvalidInputError, match=r"^robot\.torque_limits: .*joint1") as info:
        kr.robots.load("double_pendulum")
    assert info.value.field == "robot.torque_limits"
    robot = kr.robots.load("double_pendulum", torque_limits=([-3.0, -2.0], [3.0, 2.0]),
                           velocity_limits=[4.0, 5.0])
    np.testing.assert_array_equal(robot.torque_limits[1], [3.0, 2.0])
    np.testing.assert_array_equal(robot.velocity_limits, [4.0, 5.0])
    # the URDF's lower = upper = 0 placeholders are no position limits
    assert np.all(np.isinf(robot.position_limits[0])) and np.all(np.isinf(robot.position_limits[1]))
    problem = kr.Problem(robot, kr.JointLine([0.2, 0.1], [0.9, -0.4]), joint_velocity_limits=None)
    target = kr.Target(0.8, 0.2, 0.6)
    ras = kr.reach_avoid_set(problem, target, eps=1e-2)
    traj = kr.simulate(problem, ras.controller(), (0.0, 0.5 * ras.x_d[1]), target)
    assert traj.reached and traj.max_torque_violation() <= 1e-6
    np.testing.assert_array_equal(traj.tau_max[0], [3.0, 2.0])


def test_load_passes_limits_to_builtin_robots():
    r = kr.robots.load("ur5", torque_limits=(-np.full(6, 9.0), np.full(6, 9.0)))
    np.testing.assert_array_equal(r.torque_limits[1], np.full(6, 9.0))
    r = kr.robots.load("planar2r", torque_limits=(3.0, 4.0), velocity_limits=(1.0, 2.0))
    np.testing.assert_array_equal(r.torque_limits[0], [-3.0, -4.0])
    np.testing.assert_array_equal(r.velocity_limits, [1.0, 2.0])


# ----------------------------------------------------------------- 11: the caller's model
def test_from_model_does_not_change_the_callers_model():
    model = kr.robots.planar2r().model
    before = model.gravity.linear.copy()
    robot = kr.Robot.from_model(model, ([-1.0, -1.0], [1.0, 1.0]), gravity=False)
    np.testing.assert_array_equal(model.gravity.linear, before)
    np.testing.assert_array_equal(robot.model.gravity.linear, np.zeros(3))
    q = np.array([0.3, 0.4])
    g = pin.rnea(model, model.createData(), q, np.zeros(2), np.zeros(2))
    assert np.abs(g).max() > 1.0  # the caller still has gravity
    assert robot.model is not model


# ----------------------------------------------------------------- 13: urdfdom stderr
def test_bad_urdf_parser_text_is_in_the_one_error(tmp_path, capfd):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text("<robot name='x'><link name='a'/><link name='b'/><joint name='j' "
                    "type='revolute'><parent link='a'/><child link='b'/></joint></robot>")
    capfd.readouterr()
    with pytest.raises(kr.InvalidInputError, match=r"^urdf: cannot parse") as info:
        kr.Robot.from_urdf(urdf)
    out, err = capfd.readouterr()
    assert err == "" and out == ""
    assert "does not specify limits" in str(info.value)
    assert info.value.field == "urdf"


# ----------------------------------------------------------------- 16: no joints, crossed limits
def test_urdf_with_only_fixed_joints(tmp_path):
    urdf = tmp_path / "fixed.urdf"
    urdf.write_text("<robot name='fixed'><link name='a'/><link name='b'/><joint name='j' "
                    "type='fixed'><parent link='a'/><child link='b'/></joint></robot>")
    with pytest.raises(kr.InvalidInputError, match=r"^robot\.model: .*no movable joints") as info:
        kr.Robot.from_urdf(urdf, torque_limits=([], []))
    assert info.value.field == "robot.model"
    with pytest.raises(kr.InvalidInputError, match="no movable joints"):
        kr.Robot(model=pin.Model(), torque_limits=(np.empty(0), np.empty(0)),
                 velocity_limits=np.empty(0))


def test_torque_callable_with_min_above_max():
    robot = kr.robots.planar2r()
    path = kr.JointLine([0.3, 0.2], [1.4, -0.9])

    def crossed(q, dq):
        hi = np.full(q.shape, 5.0)
        hi[:, 1] = np.where(q[:, 0] > 1.0, -6.0, 5.0)  # crossed on part of the path
        return -np.full(q.shape, 5.0), hi

    with pytest.raises(kr.InvalidInputError,
                       match=r"^torque_limits: .*tau_min > tau_max for joint 1") as info:
        problem = kr.Problem(robot, path, torque_limits=crossed, joint_velocity_limits=None)
        kr.reach_avoid_set(problem, kr.Target(0.8, 0.5, 1.0), eps=1e-2)
    assert "nan" not in str(info.value).lower()
    assert info.value.field == "torque_limits"


def test_torque_callable_with_min_equal_max_message_has_no_nan():
    robot = kr.robots.planar2r()
    path = kr.JointLine([0.3, 0.2], [1.4, -0.9])

    def pinned(q, dq):  # tau_min = tau_max = 5: gravity cannot be held, X is empty
        return np.full(q.shape, 5.0), np.full(q.shape, 5.0)

    with pytest.raises(kr.InfeasibleError, match="X is empty at s") as info:
        kr.reach_avoid_set(kr.Problem(robot, path, torque_limits=pinned, joint_velocity_limits=None),
                           kr.Target(0.8, 0.5, 1.0), eps=1e-2)
    assert "nan" not in str(info.value).lower()
