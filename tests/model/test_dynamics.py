"""Projected path dynamics against a closed-form Lagrangian and against toppra."""

from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import kinoreach as kr
from kinoreach.model.dynamics import _stack, project
from oracle.toppra_oracle import ToppraPath, torque_constraint


def lagrangian_2r(q, dq, ddq, m, l, grav):
    """Closed-form M_L, Coriolis and gravity of a planar 2R arm of uniform rods."""
    m1, m2 = m
    l1, l2 = l
    c1, c2 = l1 / 2, l2 / 2
    i1, i2 = m1 * l1 ** 2 / 12, m2 * l2 ** 2 / 12
    cos2, sin2 = np.cos(q[1]), np.sin(q[1])
    M11 = m1 * c1 ** 2 + i1 + m2 * (l1 ** 2 + c2 ** 2 + 2 * l1 * c2 * cos2) + i2
    M12 = m2 * (c2 ** 2 + l1 * c2 * cos2) + i2
    M22 = m2 * c2 ** 2 + i2
    ML = np.array([[M11, M12], [M12, M22]])
    h = m2 * l1 * c2 * sin2
    cor = np.array([-h * (2 * dq[0] * dq[1] + dq[1] ** 2), h * dq[0] ** 2])
    g1 = (m1 * c1 + m2 * l1) * grav * np.cos(q[0]) + m2 * c2 * grav * np.cos(q[0] + q[1])
    g2 = m2 * c2 * grav * np.cos(q[0] + q[1])
    return ML, cor, np.array([g1, g2])


@given(m=st.tuples(st.floats(0.2, 5), st.floats(0.2, 5)),
       l=st.tuples(st.floats(0.2, 1.5), st.floats(0.2, 1.5)),
       gravity=st.booleans(),
       wp=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=3, max_size=5))
def test_2r_path_dynamics_match_closed_form(m, l, gravity, wp):
    robot = kr.robots.planar2r(lengths=l, masses=m, gravity=gravity)
    path = kr.JointSpline(np.array(wp))
    s = np.linspace(0, 1, 11)
    problem = kr.Problem(robot, path, check_position_limits=False, alpha0=0.0, joint_velocity_limits=None)
    M, C, g = problem.path_dynamics(s)
    q, dq, ddq = path.q(s), path.dq(s), path.ddq(s)
    for k in range(len(s)):
        ML, cor, gl = lagrangian_2r(q[k], dq[k], ddq[k], m, l, 9.81 if gravity else 0.0)
        np.testing.assert_allclose(M[k], ML @ dq[k], atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(C[k], ML @ ddq[k] + cor, atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(g[k], gl, atol=1e-10, rtol=1e-10)


def test_ur5_path_dynamics_equal_toppra_coefficients(ur5_problem):
    s = np.linspace(0, 1, 51)
    con = torque_constraint(ur5_problem)
    a, b, c, F, g, _, _ = con.compute_constraint_params(ToppraPath(ur5_problem.path), s)
    M, C, G = ur5_problem.path_dynamics(s)
    np.testing.assert_allclose(M, a, atol=1e-12)
    np.testing.assert_allclose(C, b, atol=1e-12)
    np.testing.assert_allclose(G, c, atol=1e-12)


def test_shapes(ur5_problem):
    M, C, g = ur5_problem.path_dynamics(np.linspace(0, 1, 7))
    assert M.shape == C.shape == g.shape == (7, 6)


def test_cache_converges_on_a_chord_spline_with_near_duplicate_waypoints():
    """The stress corpus's UR10 chord path 1 has a piece 2.4e-7 long between two
    near-duplicate waypoints: a cache that halves every panel never splits it (it
    reaches its panel limit above its tolerance, and every evaluation falls back to
    RNEA); halving only the panels above tol converges with a few dozen."""
    wp = np.loadtxt(Path(__file__).resolve().parents[1] / "data"
                    / "ur10_chord_stubs_31_waypoints.csv", delimiter=",", skiprows=1)
    robot = kr.robots.load("ur10")
    path = kr.JointSpline(wp, knots="chord")
    problem = kr.Problem(robot, path, joint_velocity_limits=None)
    cache = problem.dynamics_cache
    assert cache is not None and cache.converged
    assert cache.starts.size < 200 and problem.n_evaluations < 2000
    # against RNEA off the checked points, next to every knot too
    bps = path.breakpoints()
    s = np.concatenate([np.random.default_rng(1).uniform(0.0, 1.0, 3000),
                        bps + 1e-9, bps - 1e-9])
    exact = _stack(project(problem.model, problem.data, path, s))
    nv = robot.nv
    scale = np.repeat(np.abs(exact).reshape(-1, 6, nv).max(axis=(0, 2)), nv)
    assert (np.abs(cache.values(s) - exact) / scale).max() < 1e-9


def test_cache_halves_only_where_needed_and_keeps_its_tolerance():
    """On a 2R spline with a short piece the panels are finest there (a thousandth of
    the widest), and the converged cache meets its tolerance at random points (not
    only at its checks) to 10x."""
    robot = kr.robots.planar2r()
    wp = np.array([[0.0, 0.5], [0.6, 0.9], [0.6 + 1e-5, 0.9 + 2e-5], [1.4, 0.2], [2.0, 1.0]])
    path = kr.JointSpline(wp, knots="chord")
    problem = kr.Problem(robot, path, check_position_limits=False, alpha0=0.0, joint_velocity_limits=None)
    cache = problem.dynamics_cache
    assert cache is not None and cache.converged
    width = 2.0 * cache.half
    short = np.abs(cache.centres - path.breakpoints()[1]) < 1e-3
    assert width[short].min() < 1e-3 * width[~short].max()
    s = np.random.default_rng(2).uniform(0.0, 1.0, 4000)
    exact = _stack(project(problem.model, problem.data, path, s))
    scale = np.repeat(np.abs(exact).reshape(-1, 6, 2).max(axis=(0, 2)), 2)
    assert (np.abs(cache.values(s) - exact) / scale).max() < 10 * cache.tol
