"""Acceleration bounds and the constraint set X against toppra and brute force."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import kinoreach as kr
from oracle.toppra_oracle import ToppraPath, feasible_sd_max, torque_constraint


def brute_accel_bounds(a, b, c, F, g, sd):
    """D, A from toppra's canonical form F (a u + b sd² + c) <= g, row by row."""
    lo, hi = -np.inf, np.inf
    coef = F @ a
    rhs = g - F @ (b * sd * sd + c)
    for k in range(len(coef)):
        if abs(coef[k]) < 1e-12 * np.abs(a).max():
            continue
        bound = rhs[k] / coef[k]
        if coef[k] > 0:
            hi = min(hi, bound)
        else:
            lo = max(lo, bound)
    return lo, hi


def test_accel_bounds_match_toppra_canonical_form(ur5_problem):
    rng = np.random.default_rng(1)
    s = rng.uniform(0, 1, 200)
    cu = ur5_problem.velocity_limit(s)
    sd = rng.uniform(0, 1.2, 200) * cu
    D, A = ur5_problem.accel_bounds(s, sd)
    con = torque_constraint(ur5_problem)
    for k in range(len(s)):
        a, b, c, F, g, _, _ = con.compute_constraint_params(ToppraPath(ur5_problem.path),
                                                            np.array([s[k]]))
        lo, hi = brute_accel_bounds(a[0], b[0], c[0], F, g, sd[k])
        assert D[k] == pytest.approx(lo, rel=1e-9, abs=1e-9)
        assert A[k] == pytest.approx(hi, rel=1e-9, abs=1e-9)
    # inside X the interval is non-empty, above C_u it is empty
    inside = sd < cu * (1 - 1e-9)
    assert np.all(D[inside] <= A[inside])
    assert np.all(D[sd > cu * (1 + 1e-6)] > A[sd > cu * (1 + 1e-6)])


def test_velocity_limit_matches_toppra_ur5(ur5_problem):
    grid, sd_max = feasible_sd_max(ur5_problem, 4000)
    cu = ur5_problem.velocity_limit(grid)
    np.testing.assert_allclose(cu, sd_max, rtol=2e-3)


def test_velocity_limit_matches_toppra_spline_xarm7():
    robot = kr.robots.load("xarm7")
    rng = np.random.default_rng(3)
    lo, hi = robot.position_limits
    wp = rng.uniform(0.4 * lo, 0.4 * hi, size=(5, robot.nv))
    problem = kr.Problem(robot, kr.JointSpline(wp), joint_velocity_limits=None)
    grid, sd_max = feasible_sd_max(problem, 3000)
    np.testing.assert_allclose(problem.velocity_limit(grid), sd_max, rtol=2e-3)


def test_velocity_limit_is_the_edge_of_d_le_a(ur5_problem):
    """Closed form to 1e-9: D <= A just below C_u and D > A just above."""
    s = np.linspace(0.0, 1.0, 301)
    cu = ur5_problem.velocity_limit(s)
    D, A = ur5_problem.accel_bounds(s, cu * (1 - 1e-9))
    assert np.all(D <= A + 1e-9 * np.abs(A))
    D, A = ur5_problem.accel_bounds(s, cu * (1 + 1e-9))
    assert np.all(D >= A - 1e-9 * np.abs(A))


@pytest.mark.parametrize("joint, s0", [(4, 0.237), (4, 0.41), (5, 0.235)])
def test_ur5_zero_inertia_points(ur5_problem, joint, s0):
    s = np.linspace(s0 - 0.01, s0 + 0.01, 4001)
    M, _, _ = ur5_problem.path_dynamics(s)
    flips = np.flatnonzero(np.sign(M[1:, joint]) != np.sign(M[:-1, joint]))
    assert flips.size == 1, "M_i changes sign once here"
    cu = ur5_problem.velocity_limit(s)
    assert np.all(np.isfinite(cu)) and np.all(cu > 0)
    for frac in (0.0, 0.5, 0.999):
        D, A = ur5_problem.accel_bounds(s, frac * cu)
        assert np.all(np.isfinite(D)) and np.all(np.isfinite(A))
    # C_u through the zero-inertia point agrees with toppra, which solves an LP
    _, sd_max = feasible_sd_max(ur5_problem, 20000)
    grid = np.linspace(0, 1, 20001)
    near = np.abs(grid - s0) < 0.01
    np.testing.assert_allclose(ur5_problem.velocity_limit(grid[near]), sd_max[near], rtol=1e-6)
    # exactly at the zero crossing: the state-only constraint of joint i binds or not,
    # never NaN; the bound is continuous across it
    from scipy.optimize import brentq
    z = brentq(lambda x: ur5_problem.path_dynamics([x])[0][0, joint], s[flips[0]], s[flips[0] + 1],
               xtol=1e-15)
    c3 = ur5_problem.velocity_limit([z - 1e-7, z, z + 1e-7])
    assert np.all(np.isfinite(c3)) and np.ptp(c3) < 1e-3 * c3[1]


def test_kinks_and_one_sided_slopes(ur5_problem):
    kinks = ur5_problem.kinks()
    assert kinks.size >= 3
    left = ur5_problem.active_constraint(kinks - 1e-7)
    right = ur5_problem.active_constraint(kinks + 1e-7)
    assert all(a != b for a, b in zip(left, right))
    h = 1e-5
    for k in kinks[:5]:
        c = ur5_problem.velocity_limit([k - h, k, k + h])
        mr = ur5_problem.boundary_slope("upper", [k], "right")[0]
        ml = ur5_problem.boundary_slope("upper", [k], "left")[0]
        assert mr == pytest.approx((c[2] - c[1]) / h, rel=1e-2, abs=1e-3)
        assert ml == pytest.approx((c[1] - c[0]) / h, rel=1e-2, abs=1e-3)


def test_extra_limits_closed_forms(ur5):
    path = kr.JointLine([0.5, -1.0, 1.0, 0.2, 0.3, 0.1], [1.0, -0.5, 0.2, 0.0, 0.8, 0.4])
    base = kr.Problem(ur5, path, joint_velocity_limits=None)
    e_max, v_ee = 5.0, 0.4
    p = kr.Problem(ur5, path, joint_velocity_limits=[0.5] * 6,
                   extra_limits=[kr.KineticEnergyLimit(e_max),
                                 kr.EndEffectorSpeedLimit("tool0", v_ee),
                                 kr.VelocityCurve([[0, 3.0], [0.5, 0.3], [1.0, 3.0]])])
    s = np.linspace(0, 1, 41)
    cu = p.velocity_limit(s)
    smp = base.sample(s)
    ke = np.sqrt(2 * e_max / np.einsum("ij,ij->i", smp.dq, smp.M))
    jv = 0.5 / np.abs(path.dq(s)).max(axis=1)
    import pinocchio as pin
    model, data = ur5.model, ur5.model.createData()
    fid = model.getFrameId("tool0")
    ee = []
    for _k, sk in enumerate(s):
        q0, q1 = path.q([sk - 1e-6])[0], path.q([sk + 1e-6])[0]
        pin.framesForwardKinematics(model, data, q0)
        x0 = data.oMf[fid].translation.copy()
        pin.framesForwardKinematics(model, data, q1)
        x1 = data.oMf[fid].translation.copy()
        ee.append(v_ee / (np.linalg.norm(x1 - x0) / 2e-6))
    table = np.interp(s, [0, 0.5, 1.0], [3.0, 0.3, 3.0])
    expected = np.minimum.reduce([base.velocity_limit(s), ke, jv, np.array(ee), table])
    np.testing.assert_allclose(cu, expected, rtol=1e-6)
    assert p.active_constraint([0.5])[0] == "velocity_curve"
    assert np.min(np.abs(p.kinks() - 0.5)) < 1e-12, "the table's corner is a kink of C_u"


def test_lower_curve_and_empty_set(ur5):
    path = kr.JointLine([0.5, -1.0, 1.0, 0.2, 0.3, 0.1], [1.0, -0.5, 0.2, 0.0, 0.8, 0.4])
    p = kr.Problem(ur5, path, extra_limits=[kr.VelocityCurve(lambda s: 0.2 + 0 * s, "lower")],
                   joint_velocity_limits=None)
    np.testing.assert_allclose(p.lower_limit([0.1, 0.7]), 0.2)
    p = kr.Problem(ur5, path, extra_limits=[
        kr.VelocityCurve(lambda s: 0.5 + 0 * s, "lower"),
        kr.VelocityCurve([[0, 1.0], [0.5, 0.1], [1, 1.0]])], joint_velocity_limits=None)
    with pytest.raises(kr.InfeasibleError, match="X is empty at s = "):
        p.velocity_limit(np.linspace(0, 1, 101))


def test_torque_speed_curve_velocity_limit(ur5):
    path = kr.JointLine([0.5, -1.0, 1.0, 0.2, 0.3, 0.1], [1.0, -0.5, 0.2, 0.0, 0.8, 0.4])
    stall = kr.robots.UR5_TORQUE_LIMITS
    w0 = np.full(6, 3.0)
    p = kr.Problem(ur5, path, torque_limits=kr.TorqueSpeedCurve(stall, w0), joint_velocity_limits=None)
    const = kr.Problem(ur5, path, joint_velocity_limits=None)
    s = np.linspace(0, 1, 21)
    cu = p.velocity_limit(s)
    assert np.all(cu < const.velocity_limit(s))
    D, A = p.accel_bounds(s, cu * (1 - 1e-9))
    assert np.all(D <= A + 1e-6)
    D, A = p.accel_bounds(s, cu * (1 + 1e-7))
    assert np.all(D > A - 1e-6)
    # the curve is the same as a callable with the same formula

    def fn(q, dq):
        return (-stall * np.clip(1 - np.abs(dq) / w0, 0, 1),
                stall * np.clip(1 - np.abs(dq) / w0, 0, 1))

    pc = kr.Problem(ur5, path, torque_limits=fn, joint_velocity_limits=None)
    np.testing.assert_allclose(pc.velocity_limit(s), cu, rtol=1e-12)


@pytest.mark.parametrize("call, field", [
    (lambda p: p.velocity_limit([0.1, np.nan]), "s"),
    (lambda p: p.accel_bounds([0.1], [[1.0, 2.0]]), "sd"),
    (lambda p: p.path_dynamics("abc"), "s"),
])
def test_bad_state_inputs(ur5_problem, call, field):
    with pytest.raises(kr.InvalidInputError, match=f"^{field}:"):
        call(ur5_problem)


@given(e=st.floats(-5, 0))
def test_nonpositive_energy_refused(e):
    with pytest.raises(kr.InvalidInputError, match="limits.kinetic_energy"):
        kr.KineticEnergyLimit(e)


@given(s=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20), y=st.floats(-5.0, 80.0),
       robot=st.sampled_from(["ur5", "planar2r"]))
def test_point_forms_match_the_array_forms(ur5, s, y, robot):
    """The integrators' plain-Python hot paths equal the vectorised formulas."""
    from kinoreach.xset.candidates import accel_candidates, torque_sq_bounds, torque_sq_bounds_point
    if robot == "ur5":
        problem = kr.Problem(ur5, kr.JointLine([0.3, -1.2, 1.0, 0.4, 0.8, -0.6], np.zeros(6)),
                             joint_velocity_limits=None)
    else:
        problem = kr.Problem(kr.robots.planar2r(), kr.JointLine([0.3, 0.2], [1.4, -0.9]),
                             joint_velocity_limits=None)
    smp = problem.sample(s)
    tmin, tmax = problem.torque.tau_min, problem.torque.tau_max
    up, lo = torque_sq_bounds(smp, tmin, tmax)
    D, A = accel_candidates(smp, np.full(len(s), np.sqrt(max(y, 0.0))), problem.torque)
    for k, sk in enumerate(s):
        y_lo, y_hi = torque_sq_bounds_point(smp.M[k].tolist(), smp.C[k].tolist(),
                                            smp.g[k].tolist(), tmin.tolist(), tmax.tolist())
        assert y_lo == pytest.approx(lo[k], rel=1e-13) and y_hi == pytest.approx(up[k].min(), rel=1e-13)
        Dp, Ap = problem.xset.accel_candidates_point(sk, max(y, 0.0))
        np.testing.assert_allclose(Dp, D[k], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(Ap, A[k], rtol=1e-9, atol=1e-9)
        for j in range(problem.robot.nv):
            assert problem.xset.joint_accel_point(sk, max(y, 0.0), j) == (Dp[j], Ap[j])


def test_known_candidate_equals_the_envelope_inside_pieces(ur5_problem):
    """candidate_with_slope (one pair) = boundary_with_slope (all pairs) off the kinks."""
    s = np.linspace(0.01, 0.99, 400)
    kinks = ur5_problem.kinks()
    s = s[np.min(np.abs(s[:, None] - kinks[None, :]), axis=1) > 1e-4]
    k = ur5_problem.xset.candidates.columns(ur5_problem.sample(s)).upper.argmin(axis=1)
    assert ur5_problem.xset.knows_candidate("upper", s, k)
    _, c, m = ur5_problem.xset.candidate_with_slope("upper", s, k)
    _, c_ref, m_ref = ur5_problem.boundary_with_slope("upper", s)
    np.testing.assert_allclose(c, c_ref, rtol=1e-12)
    np.testing.assert_allclose(m, m_ref, rtol=1e-9, atol=1e-9)


def test_kink_at_a_zero_inertia_point_is_the_zero_of_m(ur5_problem):
    """The active pair changes from torque[1|4] to torque[4|3] where M_4 = 0."""
    from scipy.optimize import brentq
    z = brentq(lambda x: ur5_problem.path_dynamics([x])[0][0, 4], 0.236, 0.238, xtol=1e-15)
    kinks = ur5_problem.kinks("upper", (0.2, 0.3))
    assert np.min(np.abs(kinks - z)) < 1e-12
