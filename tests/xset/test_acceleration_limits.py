"""Joint acceleration limits (issue #11) and torque limits that cannot hold the arm
still (issue #10, item 11b).

q̈ = q' s̈ + q'' ṡ² is affine in s̈, so acceleration limits are more rows of eq. (1)
beside the torque rows. The oracle is toppra with collocated constraints: its feasible
set at a grid point is exactly the slice of X there.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

import kinoreach as kr
from helpers import check_sound
from oracle.toppra_oracle import collocated_feasible_sets

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
UR5_ACCEL = [3.0, 5.0, 8.0, 10.0, 12.0, 15.0]


@pytest.fixture(scope="module")
def ur5_accel(ur5):
    return kr.Problem(ur5, kr.JointLine(UR5_Q0, np.zeros(6)),
                      joint_acceleration_limits=UR5_ACCEL, joint_velocity_limits=None)


@pytest.fixture(scope="module")
def xarm_accel():
    robot = kr.robots.load("xarm7")
    rng = np.random.default_rng(3)
    lo, hi = robot.position_limits
    wp = rng.uniform(0.4 * lo, 0.4 * hi, size=(5, robot.nv))
    return kr.Problem(robot, kr.JointSpline(wp),
                      extra_limits=[kr.JointAccelerationLimit([5.0] * 7, [-4.0] * 7)],
                      joint_velocity_limits=None)


# ------------------------------------------------------------------ the limit object
@pytest.mark.parametrize("a_max, a_min, field", [
    ([1.0, 0.0], None, "limits.joint_acceleration.max"),
    ([1.0, -2.0], None, "limits.joint_acceleration.max"),
    ([1.0, np.inf], None, "limits.joint_acceleration.max"),
    ([1.0, np.nan], None, "limits.joint_acceleration.max"),
    ([1.0, 2.0], [-1.0, 0.0], "limits.joint_acceleration.min"),
    ([1.0, 2.0], [-1.0, 3.0], "limits.joint_acceleration.min"),
    ([1.0, 2.0], [-1.0], "limits.joint_acceleration.min"),
])
def test_bad_acceleration_limits_are_refused(a_max, a_min, field):
    with pytest.raises(kr.InvalidInputError) as err:
        kr.JointAccelerationLimit(a_max, a_min)
    assert err.value.field == field


def test_acceleration_limit_size_is_checked(ur5):
    with pytest.raises(kr.InvalidInputError, match="expected 6 values"):
        kr.Problem(ur5, kr.JointLine(UR5_Q0, np.zeros(6)), joint_acceleration_limits=[1.0] * 5,
                   joint_velocity_limits=None)


def test_default_min_and_describe(ur5_accel):
    lim = kr.JointAccelerationLimit([2.0, 3.0])
    np.testing.assert_array_equal(lim.a_min, [-2.0, -3.0])
    desc = ur5_accel.describe()["limits"]
    assert desc == [{"kind": "joint_acceleration", "min": [-a for a in UR5_ACCEL],
                     "max": UR5_ACCEL}]


def test_keyword_and_extra_limits_are_the_same_problem(ur5, ur5_accel):
    other = kr.Problem(ur5, kr.JointLine(UR5_Q0, np.zeros(6)),
                       extra_limits=[kr.JointAccelerationLimit(UR5_ACCEL)], joint_velocity_limits=None)
    s = np.linspace(0, 1, 101)
    np.testing.assert_array_equal(other.velocity_limit(s), ur5_accel.velocity_limit(s))


# ----------------------------------------------------------------- D, A and C_u
def test_accel_bounds_are_the_rows_brute_force(ur5_accel):
    """D, A against the rows solved one at a time: torques M s̈ + C ṡ² + g and joint
    accelerations q' s̈ + q'' ṡ² from RNEA and the path, independently of the rows."""
    rng = np.random.default_rng(4)
    s = rng.uniform(0, 1, 300)
    sd = rng.uniform(0, 1.1, 300) * ur5_accel.velocity_limit(s)
    D, A = ur5_accel.accel_bounds(s, sd)
    M, C, g = ur5_accel.path_dynamics(s)
    dq, ddq = ur5_accel.path.dq(s), ur5_accel.path.ddq(s)
    tmin, tmax = ur5_accel.torque.nominal()
    amax = np.array(UR5_ACCEL)
    coef = np.concatenate([M, dq], axis=1)
    rest = np.concatenate([C * sd[:, None] ** 2 + g, ddq * sd[:, None] ** 2], axis=1)
    lo = np.concatenate([np.broadcast_to(tmin, M.shape), np.broadcast_to(-amax, M.shape)], 1)
    hi = np.concatenate([np.broadcast_to(tmax, M.shape), np.broadcast_to(amax, M.shape)], 1)
    with np.errstate(divide="ignore"):
        b1, b2 = (lo - rest) / coef, (hi - rest) / coef
    np.testing.assert_allclose(D, np.minimum(b1, b2).max(axis=1), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(A, np.maximum(b1, b2).min(axis=1), rtol=1e-9, atol=1e-9)
    # the acceleration limits bind: D, A are tighter than with torques alone somewhere
    D0, A0 = kr.Problem(ur5_accel.robot, ur5_accel.path, joint_velocity_limits=None).accel_bounds(s, sd)
    assert np.any(A < A0 - 1e-6) and np.any(D > D0 + 1e-6)


@pytest.mark.parametrize("name", ["ur5_accel", "xarm_accel"])
def test_point_evaluations_agree_with_the_arrays(name, request):
    """The integrators' plain-Python rows (all of them, and one at a time) equal the
    vectorised ones."""
    problem = request.getfixturevalue(name)
    rng = np.random.default_rng(7)
    s = rng.uniform(0, 1, 40)
    sd = rng.uniform(0, 1.2, 40) * problem.velocity_limit(s)
    D, A = problem.accel_candidates_at(problem.sample(s), sd)
    assert D.shape == (40, 2 * problem.robot.nv)
    for k in range(s.size):
        Dk, Ak = problem.xset.accel_candidates_point(s[k], sd[k] ** 2)
        np.testing.assert_allclose(Dk, D[k], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(Ak, A[k], rtol=1e-9, atol=1e-9)
        for row in range(D.shape[1]):
            d, a = problem.xset.joint_accel_point(s[k], sd[k] ** 2, row)
            assert (d, a) == (Dk[row], Ak[row])
        lo_sq, up_sq = problem.xset.bounds_sq_point(s[k])
        lo, up = problem.constraint_bounds([s[k]])
        assert up_sq == pytest.approx(up[0] ** 2, rel=1e-9)
        assert lo_sq == pytest.approx(lo[0] ** 2, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", ["ur5_accel", "xarm_accel"])
def test_mvc_equals_toppra_collocated_feasible_sets(name, request):
    problem = request.getfixturevalue(name)
    grid, X = collocated_feasible_sets(problem, 2000)
    lo, up = problem.constraint_bounds(grid)
    np.testing.assert_allclose(up ** 2, X[:, 1], rtol=1e-6)
    np.testing.assert_allclose(lo ** 2, X[:, 0], rtol=1e-6, atol=1e-12)
    # the acceleration limits shape the curve: they are active, and lower it
    active = problem.active_constraint(grid)
    assert sum(a.startswith("accel[") for a in active) > 0.2 * grid.size
    free = kr.Problem(problem.robot, problem.path, joint_velocity_limits=None).velocity_limit(grid)
    assert np.all(up <= free * (1 + 1e-12)) and np.any(up < 0.9 * free)
    curves = problem.limit_curves(grid)
    np.testing.assert_allclose(curves["torque"], free, rtol=1e-12)
    np.testing.assert_allclose(np.minimum(curves["torque"], curves["joint_acceleration"]), up,
                               rtol=1e-12)


def test_zero_velocity_joint_is_a_state_constraint(xarm_accel):
    """Where q'_j = 0 the row of joint j is a_min ≤ q''_j ṡ² ≤ a_max: C_u there still
    equals toppra's (which sees the row with a tiny q'_j), and is continuous."""
    path = xarm_accel.path
    g = np.linspace(0, 1, 2001)
    dq = path.dq(g)
    zeros = []
    for j in range(path.nv):
        for k in np.flatnonzero(np.sign(dq[1:, j]) != np.sign(dq[:-1, j])):
            zeros.append(brentq(lambda x, j=j: path.dq(np.array([x]))[0, j], g[k], g[k + 1],
                                xtol=1e-15))
    assert len(zeros) >= 7
    pts = np.sort(np.concatenate([zeros, np.array(zeros) - 1e-7, np.array(zeros) + 1e-7]))
    _, X = collocated_feasible_sets(xarm_accel, 0, grid=pts)
    up = xarm_accel.velocity_limit(pts)
    np.testing.assert_allclose(up ** 2, X[:, 1], rtol=1e-6)
    triples = up.reshape(-1, 3)
    assert np.all(np.ptp(triples, axis=1) < 1e-4 * triples[:, 1])


def test_numeric_strategy_agrees_with_closed_form():
    """The numeric strategy (no cache, bisection for a torque-speed curve) and the
    closed form give the same X with acceleration rows."""
    robot = kr.robots.planar2r(torque_limits=(30.0, 12.0))
    path = kr.JointSpline([[0.3, 0.2], [0.9, -0.5], [1.4, -0.9]])
    acc = [6.0, 9.0]
    closed = kr.Problem(robot, path, joint_acceleration_limits=acc, joint_velocity_limits=None)
    curve = kr.Problem(robot, path, joint_acceleration_limits=acc,
                       torque_limits=kr.TorqueSpeedCurve([30.0, 12.0], [1e9, 1e9]),
                       joint_velocity_limits=None)
    assert type(closed.xset).__name__ == "ClosedFormRows"
    assert type(curve.xset).__name__ == "Numeric"
    s = np.linspace(0, 1, 201)
    np.testing.assert_allclose(curve.velocity_limit(s), closed.velocity_limit(s), rtol=1e-7)
    sd = 0.7 * closed.velocity_limit(s)
    for a, b in zip(curve.accel_bounds(s, sd), closed.accel_bounds(s, sd)):
        np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-9)
    # one-sided slopes: the closed form's exact ones against the numeric differences
    inner = s[5:-5]
    np.testing.assert_allclose(curve.boundary_slope("upper", inner),
                               closed.boundary_slope("upper", inner), rtol=1e-4, atol=1e-4)


# ------------------------------------------------------------------ closed loop
def test_acceleration_limited_set_is_sound(ur5_accel):
    target = kr.Target(0.9, 1.0, 2.5)
    ras = kr.reach_avoid_set(ur5_accel, target, eps=1e-3)
    runs = check_sound(ur5_accel, ras, n_states=5)
    amax = np.array(UR5_ACCEL)
    worst = 0.0
    for tr in runs:
        smp = ur5_accel.sample(tr.s)
        qdd = smp.joint_accelerations(tr.sd, tr.sdd)  # q' s̈ + q'' ṡ²
        np.testing.assert_allclose(qdd, tr.ddq, rtol=1e-9, atol=1e-9)
        # s̈ of the samples is what the integrator followed: ṡ is its integral (the
        # trapezoid rule at 1 kHz is exact to ~1e-5 here; ignoring the acceleration
        # rows in the integrator's own D, A gives errors above 0.5)
        drift = np.cumsum(np.diff(tr.sd) - 0.5 * (tr.sdd[1:] + tr.sdd[:-1]) * np.diff(tr.t))
        assert np.abs(drift).max() < 1e-4
        assert np.all(np.abs(qdd) <= amax * (1 + 1e-6)), np.abs(qdd / amax).max()
        worst = max(worst, float(np.abs(qdd / amax).max()))
    assert worst > 0.99, "the runs ride an acceleration limit"


# --------------------------------------------------- issue #10 item 11b: C_l > 0
def _planar_pair():
    path = kr.JointLine([0.6769, -0.6174], [1.4926, -1.5299])
    robot = kr.robots.planar2r(torque_limits=(40, 3.7306))
    constant = kr.Problem(robot, path, joint_velocity_limits=None)
    curve = kr.Problem(robot, path,
                       torque_limits=kr.TorqueSpeedCurve([40, 3.7306], [1e6, 1e6]),
                       joint_velocity_limits=None)
    return constant, curve


def test_torque_speed_curve_that_cannot_hold_still():
    constant, curve = _planar_pair()
    s = np.linspace(0, 1, 401)
    lo_c, up_c = constant.constraint_bounds(s)
    lo_v, up_v = curve.constraint_bounds(s)
    assert lo_c[-1] > 1.0, "the arm cannot hold still at the end of the path"
    np.testing.assert_allclose(lo_v, lo_c, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(up_v, up_c, rtol=1e-4)
    # C_l is the lowest feasible speed: D <= A just above it, D > A just below
    moving = lo_v > 0
    D, A = curve.accel_bounds(s[moving], lo_v[moving] * (1 + 1e-9))
    assert np.all(D <= A + 1e-9 * np.abs(A))
    D, A = curve.accel_bounds(s[moving], lo_v[moving] * (1 - 1e-6))
    assert np.all(D > A)

    target = kr.Target(0.95, 2.785, 4.129)
    ras_c = kr.reach_avoid_set(constant, target, eps=1e-3)
    ras_v = kr.reach_avoid_set(curve, target, eps=1e-3)
    assert ras_v.s_min == pytest.approx(ras_c.s_min, abs=1e-4)
    g = np.linspace(ras_c.s_min, target.s, 200)
    np.testing.assert_allclose(ras_v.upper(g), ras_c.upper(g), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(ras_v.lower(g), ras_c.lower(g), rtol=1e-4, atol=1e-4)
    check_sound(curve, ras_v, n_states=2)
    # and from just above the lower boundary where X itself starts above rest
    s0 = 0.92
    assert curve.lower_limit([s0])[0] > 0.5
    sd0 = ras_v.lower([s0])[0] * (1 + 1e-6)
    run = kr.simulate(curve, ras_v.controller(), [s0, sd0], target)
    assert run.reached, run.status
    assert np.all(run.sd >= curve.lower_limit(run.s) * (1 - 1e-9))
    assert run.max_torque_violation() <= 1e-6 * 40


def test_torque_speed_curve_with_no_feasible_speed_is_empty():
    path = kr.JointLine([0.6769, -0.6174], [1.4926, -1.5299])
    robot = kr.robots.planar2r(torque_limits=(0.5, 0.05))
    weak = kr.Problem(robot, path, torque_limits=kr.TorqueSpeedCurve([0.5, 0.05], [2.0, 2.0]),
                      joint_velocity_limits=None)
    with pytest.raises(kr.InfeasibleError, match="X is empty at s = .*admit no sd"):
        weak.constraint_bounds(np.linspace(0, 1, 11))


def test_corpus_panda_with_acceleration_limits_is_inside_toppras_set():
    """The benchmark's Panda spline with velocity and acceleration limits, where the
    active pair of C_u involves an acceleration row and keeps it across a grid cell
    (kinks.hidden_zero_inertia must look at the inertia of every row, not the torque
    rows' alone). Z_u lies inside toppra's controllable set (collocated torque,
    velocity and acceleration constraints, N = 16000, whose own error there is ~1.5e-4,
    O(h): 1.3e-3 at N = 1000, 5.3e-4 at 4000)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import bench_corpus
    import corpus

    built = corpus.build(corpus.case_by_name("panda_20"))
    problem = built.problem()
    assert problem.accel_limits and problem.limits  # acceleration and velocity limits
    ras = kr.reach_avoid_set(problem, built.target, eps=1e-3)
    grid = np.linspace(0.0, built.target.s, 16001)
    K = bench_corpus.toppra_upper(built, grid)
    z = ras.upper(grid)
    use = np.isfinite(z) & np.isfinite(K) & (grid < 0.99)
    assert use.mean() > 0.9
    assert np.max(z[use] - K[use]) <= 3e-4
