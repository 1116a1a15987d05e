"""Extreme trajectories: the frozen-joint segments against an unfrozen reference."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kinoreach as kr
from kinoreach.flow.backward import integrate_backward
from kinoreach.xset.candidates import accel_candidates


def reference(problem, s0, y0, s1, lam):
    """dy/ds = 2 u with max D_i / min A_i at every evaluation, DOP853 at 1e-12."""
    def fun(s, y):
        D, A = problem.xset.accel_point(s, np.sqrt(max(y[0], 0.0)))
        return [2.0 * (D + lam * (A - D))]
    return solve_ivp(fun, (s0, s1), [y0], method="DOP853", rtol=1e-12, atol=1e-12,
                     dense_output=True).sol


@pytest.mark.parametrize("s0, lam, switches", [(0.5382982607004587, 0.0, 2), (0.9, 1.0, 0)])
def test_frozen_segments_match_the_max_min_flow(ur5_problem, s0, lam, switches):
    """The UR5 extension from the right end of [0.26, 0.54] (λ = 0) crosses two
    switches of the joint attaining D; T_l* from (0.9, 2) (λ = 1) runs into ṡ = 0,
    where y is continued below 0, with one joint attaining A."""
    sd0 = ur5_problem.velocity_limit([s0])[0] - 1e-4 if lam == 0.0 else 2.0
    tr = integrate_backward(ur5_problem, s0, sd0, lam, 0.0)
    assert tr.end == ("upper" if lam == 0.0 else "lower")
    ref = reference(ur5_problem, s0, sd0 * sd0, tr.s_end, lam)
    s = np.linspace(tr.s_end, s0, 400)
    np.testing.assert_allclose(tr.sd(s) ** 2, ref(s)[0], rtol=1e-8, atol=1e-8)
    # the case is what it says: the joint attaining the bound in use switches so often
    smp = ur5_problem.sample(s)
    D, A = accel_candidates(smp, np.sqrt(np.maximum(ref(s)[0], 0.0)), ur5_problem.torque)
    active = D.argmax(axis=1) if lam == 0.0 else A.argmin(axis=1)
    assert np.count_nonzero(np.diff(active)) == switches


def test_a_start_on_the_upper_boundary_that_leaves_x_ends_there(ur5_problem):
    """On V^u inside an I_in of the UR5 (S < 0 at s = 0.1: forward, the extreme input
    enters X) the backward flow leaves X at once; inside the I_out [0, 0.0616] it
    runs on inside X."""
    from kinoreach.reachavoid import condition_s
    for s0, leaves in ((0.1, True), (0.05, False)):
        assert (condition_s(ur5_problem, "upper", [s0])[0] < 0) == leaves
        cu = ur5_problem.velocity_limit([s0])[0]
        tr = integrate_backward(ur5_problem, s0, cu, 0.0, 0.0)
        assert (tr.s_end == s0) == leaves
        assert tr.end == "upper" or not leaves


def test_round_off_velocity_limits_are_unbounded():
    """C(1) = 0 exactly for this 2R path (the RNEA gives ~1e-16): C_u(1) was 3.4e8 from
    round-off, and is unbounded under the β floor; just before, it is finite."""
    robot = kr.robots.planar2r(lengths=(0.4, 0.3), masses=(0.5, 1.0), gravity=False,
                               torque_limits=(15.0, 5.0))
    problem = kr.Problem(robot, kr.JointSpline([(0.0, 1.0), (1.0, 1.0), (0.0, 0.0)]),
                         alpha0=0.2, joint_velocity_limits=None)
    cu = problem.velocity_limit([0.99, 1.0])
    assert np.isfinite(cu[0]) and cu[0] < 1e3 and np.isinf(cu[1])
    with pytest.raises(kr.InvalidInputError, match="sd0"):
        integrate_backward(problem, 1.0, float(cu[1]), 0.0, 0.0)


@pytest.fixture(scope="module")
def ur5_spline(ur5):
    """The UR5 on a cubic spline through 9 random-walk waypoints (7 interior knots)."""
    rng = np.random.default_rng(3)
    q0 = np.array([np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3])
    wp = np.cumsum(rng.normal(0, 0.3, (9, 6)), axis=0) * 0.5 + q0
    return kr.Problem(ur5, kr.JointSpline(wp), check_position_limits=False, joint_velocity_limits=None)


def test_plain_float_cache_points_match_the_vector_evaluation(ur5_spline):
    """DynamicsCache.point_list (the frozen right-hand side) agrees with the vectorised
    Horner of DynamicsCache.values to rounding, in any order of s (the remembered
    panel must not stick), and inertia_bound bounds max_i |M_i| on every panel."""
    cache = ur5_spline.dynamics_cache
    nv = cache.nv
    rng = np.random.default_rng(0)
    s = np.concatenate([rng.uniform(cache.s_lo, cache.s_hi, 300), cache.starts,
                        [cache.s_lo, cache.s_hi]])
    cols = (3 * nv + 2, 4 * nv + 2, 5 * nv + 2, 0, nv + 5)
    exact = cache.values(s)
    scale = np.abs(exact).max(axis=0)
    for order in (np.arange(s.size), np.argsort(s), np.argsort(-s)):
        got = np.array([cache.point_list(float(s[i]), cols) for i in order])
        np.testing.assert_allclose(got, exact[order][:, list(cols)],
                                   rtol=0, atol=1e-14 * scale[list(cols)].max())
    dense = np.linspace(cache.s_lo, cache.s_hi, 20001)
    M = np.abs(cache.sample(dense).M).max(axis=1)
    bound = np.array([cache.inertia_bound(float(x)) for x in dense])
    assert np.all(M <= bound)
    assert np.all(bound <= 10.0 * M.max())  # a bound, but not a useless one


def test_joint_accelerations_match_the_candidates_at_a_zero_inertia_point(ur5_spline):
    """The frozen joint's (D_i, A_i) are those of accel_candidates_point, also where
    |M_i| drops below the zero-inertia guard (both give (-inf, inf) there)."""
    from scipy.optimize import brentq
    xs, cache = ur5_spline.xset, ur5_spline.dynamics_cache
    s = np.linspace(0.0, 1.0, 4001)
    M = cache.sample(s).M
    k, j = map(int, np.argwhere(M[:-1] * M[1:] < 0)[0])
    root = brentq(lambda x: cache.sample(np.array([x])).M[0, j], s[k], s[k + 1], xtol=1e-15)
    pts = np.append(np.linspace(0.0, 1.0, 257), root)
    hits = 0
    for x in pts:
        for y in (0.0, 1.3, -0.2):
            D, A = xs.accel_candidates_point(float(x), y)
            for i in range(cache.nv):
                d, a = xs.joint_accel_point(float(x), y, i)
                np.testing.assert_allclose([d, a], [D[i], A[i]], rtol=1e-12)
                hits += math.isinf(d)
    assert hits >= 3  # the root of M_j was found zero-inertia at each y


def test_trajectories_restart_at_the_knots_of_a_spline(ur5_spline):
    """A segment ends at each knot of the path (the third derivative of q jumps
    there): the knots are steps of the trajectories, which match the unfrozen
    reference across them."""
    knots = ur5_spline.path.breakpoints()
    crossed = 0
    for s0 in (0.9, 0.77, 0.4, 0.27):
        sd0 = float(ur5_spline.velocity_limit([s0])[0]) * 0.5
        tr = integrate_backward(ur5_spline, s0, sd0, 0.0, 0.0)
        inside = knots[(knots > tr.s_end) & (knots < s0)]
        crossed += inside.size
        assert np.all(np.isin(inside, tr.s_steps))
        ref = reference(ur5_spline, s0, sd0 * sd0, tr.s_end, 0.0)
        s = np.linspace(tr.s_end, s0, 2000)
        np.testing.assert_allclose(tr.sd(s) ** 2, ref(s)[0], rtol=1e-8, atol=1e-8)
    assert crossed >= 3
