"""The forward sweeps' own integrator and point evaluations against the reference:
the DOP853 of :mod:`kinoreach.motion._dop853` takes the steps scipy's ``solve_ivp``
takes (same points, same dense output, same event roots to rounding), and the
point evaluations of :mod:`kinoreach.motion._point` give the problem's (D, A) and
C_u², C_l²."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kinoreach as kr
from kinoreach.motion import _dop853
from kinoreach.motion._point import PointEval, point_eval


def _rhs(s: float, y: float) -> float:
    # a kink at s = 0.4 (as where an active row switches) and a y-dependence
    return 2.0 * (3.0 - 0.8 * y + (5.0 if s > 0.4 else 0.0) * math.sin(7.0 * s))


def _event(s: float, yv) -> float:
    return float(yv[0]) - (3.0 - 2.0 * s)


def test_the_same_steps_dense_output_and_event_root_as_scipy():
    ev = _event
    ev.terminal, ev.direction = True, 1.0  # type: ignore[attr-defined]
    ref = solve_ivp(lambda s, y: [_rhs(s, y[0])], (0.05, 1.0), [0.2], method="DOP853",
                    rtol=1e-10, atol=1e-10, max_step=0.05, events=[ev], dense_output=True)
    run = _dop853.integrate(_rhs, 0.2, (0.05, 1.0), events=(_event,), rtol=1e-10, atol=1e-10,
                            max_step=0.05)
    assert ref.status == 1 and run.reason == "event" and run.event == 0
    assert run.steps.size == ref.t.size > 10
    np.testing.assert_allclose(run.steps, ref.t, rtol=1e-13, atol=0)
    assert run.s_end == pytest.approx(float(ref.t_events[0][0]), rel=1e-13)
    s = np.linspace(0.05, run.s_end, 997)
    np.testing.assert_allclose(run.dense(s), ref.sol(s)[0], rtol=1e-13, atol=1e-15)


def test_runs_to_the_end_and_reports_a_step_size_failure():
    run = _dop853.integrate(_rhs, 0.2, (0.0, 0.3), rtol=1e-10, atol=1e-10)
    assert run.reason == "end" and run.s_end == 0.3
    ref = solve_ivp(lambda s, y: [_rhs(s, y[0])], (0.0, 0.3), [0.2], method="DOP853",
                    rtol=1e-10, atol=1e-10)
    assert float(run.dense(np.array([0.3]))[0]) == pytest.approx(ref.y[0, -1], rel=1e-12)
    blow = _dop853.integrate(lambda s, y: 1.0 / (0.5 - s) ** 3, 0.0, (0.0, 1.0),
                             rtol=1e-10, atol=1e-10)
    assert blow.reason == "failed" and blow.message and blow.s_end < 0.5


@pytest.fixture(scope="module")
def panda_problem():
    robot = kr.robots.load("panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    wp = q0 + np.array([[0.0] * 7, [0.2, 0.1, -0.1, 0.2, 0.1, -0.1, 0.3],
                        [0.4, -0.1, 0.1, 0.3, -0.2, 0.1, 0.5]])
    acc = kr.JointAccelerationLimit(np.full(7, 10.0))
    return kr.Problem(robot, kr.JointSpline(wp), joint_acceleration_limits=acc)


def test_point_evaluations_match_the_problem(panda_problem):
    fast, ref = point_eval(panda_problem), PointEval(panda_problem)
    rng = np.random.default_rng(5)
    for s, y in zip(rng.uniform(0.0, 1.0, 200), rng.uniform(0.0, 4.0, 200)):
        D, A = panda_problem.accel_bounds(np.array([s]), np.array([math.sqrt(y)]))
        for got in (fast.accel(s, y), ref.accel(s, y)):
            assert got[0] == pytest.approx(D[0], rel=1e-12, abs=1e-12)
            assert got[1] == pytest.approx(A[0], rel=1e-12, abs=1e-12)
        for side in ("upper", "lower"):
            want = float(panda_problem.boundary_sq(side, np.array([s]))[0])
            assert fast.boundary_sq(side, s) == pytest.approx(max(want, 0.0), rel=1e-12,
                                                              abs=1e-300)
    # below y = 0 (a trial stage), D and A continue affinely as the reference's do
    assert fast.accel(0.3, -1e-3) == ref.accel(0.3, -1e-3)


def test_the_fastest_trajectory_matches_the_reference_engine(panda_problem):
    """The sweep on floats with native points against solve_ivp with the problem's own
    point functions (``engine="python"``): the same profile to the integration
    tolerance."""
    ras = kr.reach_avoid_set(panda_problem, kr.Target(1.0, 0.0, 0.0), eps=1e-4)
    fast = ras.fastest([0.0, 0.0])
    ref = ras.fastest([0.0, 0.0], options=kr.IntegrationOptions(engine="python"))
    assert fast.duration == pytest.approx(ref.duration, rel=1e-9)
    t = np.linspace(0.0, min(fast.duration, ref.duration), 301)
    np.testing.assert_allclose(fast.sd(t), ref.sd(t), rtol=1e-6, atol=1e-8)


def test_the_boundary_at_many_points_matches_the_problem(panda_problem):
    fast = point_eval(panda_problem)
    s = np.linspace(0.0, 1.0, 1001)
    for side in ("upper", "lower"):
        want = np.maximum(panda_problem.boundary_sq(side, s), 0.0) if side == "lower" \
            else panda_problem.boundary_sq(side, s)
        np.testing.assert_allclose(fast.boundary_sq_many(side, s), want, rtol=1e-12, atol=0)


def test_where_c_l_vanishes_so_does_u_along_it(panda_problem):
    """Where C_l = 0 the slope formula gives u = C_l dC_l/ds = 0, which lets a profile
    along V^l skip the slope there."""
    if not kr.engine.available():
        pytest.skip("the shortcut is the native engine's")
    fast = point_eval(panda_problem)
    s = np.linspace(0.0, 1.0, 501)
    zero = fast.lower_zero(s)
    assert zero is not None and zero.any()
    np.testing.assert_array_equal(zero, panda_problem.boundary_sq("lower", s) == 0.0)
    _, c, m = panda_problem.boundary_with_slope("lower", s[zero], "right")
    assert np.all(c == 0.0) and np.all(np.isfinite(m)) and np.all(c * m == 0.0)
    assert PointEval(panda_problem).lower_zero(s) is None
