"""Trajectories from the reach-avoid set: fastest against toppra's time-optimal
duration, durations on demand, torques by Pinocchio's RNEA, and the JointTrajectory
export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import kinoreach as kr
import kinoreach.motion.profiles as trj
from oracle.toppra_oracle import instance

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
UR10_CSV = Path(__file__).resolve().parents[2] / "examples" / "ur10_50_waypoints.csv"
XARM_WAYPOINTS = np.array([[0.0, 0.2, 0.0, 1.0, 0.0, 0.8, 0.0],
                           [0.8, 0.5, -0.4, 1.4, 0.5, 1.0, 0.3],
                           [1.5, 0.1, -0.8, 1.9, 1.0, 0.6, 0.9],
                           [2.0, -0.3, -0.5, 1.2, 0.4, 0.9, 1.5]])
REST = kr.Target(1.0, 0.0, 0.0)
#: fastest against toppra's converged duration (the brief's 1e-3; the ε dips of
#: Algorithm 2 at switch points cost ~ε/ṡ there, and toppra's extrapolated duration
#: is good to ~1e-5)
DURATION_VS_TOPPRA = 1e-3
#: torques recomputed by RNEA may exceed the limits by this fraction
RNEA_RTOL = 1e-6


def toppra_duration(problem, n, velocity=None):
    """toppra's time-optimal rest-to-rest duration on an n-interval grid (constant
    path acceleration per interval: Δt = 2 Δs / (ṡ_i + ṡ_{i+1}))."""
    import toppra.constraint as tc

    extra = () if velocity is None else (tc.JointVelocityConstraint(np.c_[-velocity, velocity]),)
    inst, grid = instance(problem, n, extra=extra)
    _, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    return float(np.sum(2.0 * np.diff(grid) / (sd[1:] + sd[:-1])))


def toppra_converged(problem, velocity=None, n=4000):
    """Richardson extrapolation of toppra's O(1/N) duration from N = n and 2n."""
    t1, t2 = toppra_duration(problem, n, velocity), toppra_duration(problem, 2 * n, velocity)
    return 2.0 * t2 - t1, abs(t2 - t1)


def ur10_problem():
    wp = np.loadtxt(UR10_CSV, delimiter=",", skiprows=1)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    return kr.Problem(kr.robots.load("ur10"), kr.JointSpline(wp, s=chord / chord[-1]),
                      joint_velocity_limits="robot")


@pytest.fixture(scope="module")
def cases():
    ur5 = kr.Problem(kr.robots.ur5(), kr.JointLine(UR5_Q0, np.zeros(6)), joint_velocity_limits=None)
    xarm = kr.Problem(kr.robots.load("xarm7"), kr.JointSpline(XARM_WAYPOINTS),
                      joint_velocity_limits="robot")
    out = {}
    for name, problem, vel in (("ur5", ur5, None), ("ur10", ur10_problem(), "robot"),
                               ("xarm7", xarm, "robot")):
        ras = kr.reach_avoid_set(problem, REST, eps=1e-4)
        out[name] = (problem, ras, trj.fastest(ras, [0.0, 0.0]),
                     None if vel is None else problem.robot.velocity_limits)
    return out


def rnea_excess(problem, q, qd, qdd):
    model = problem.robot.model
    data = model.createData()
    tau = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd)])
    lo, hi = problem.robot.torque_limits
    return float((np.maximum(tau - hi, lo - tau) / np.maximum(np.abs(lo), np.abs(hi))).max())


# ----------------------------------------------------------------- fastest vs toppra
@pytest.mark.parametrize("name", ["ur5", "ur10", "xarm7"])
def test_fastest_matches_toppra(cases, name):
    problem, _, fast, vel = cases[name]
    ref, change = toppra_converged(problem, vel)
    assert change < 1e-4 * ref  # toppra's own grid refinement has converged
    assert abs(fast.duration / ref - 1.0) < DURATION_VS_TOPPRA, (fast.duration, ref)
    if name == "ur10":  # the figure: toppra takes 0.7625 s
        assert abs(fast.duration - 0.7625) < 1e-3


@pytest.mark.parametrize("name", ["ur5", "ur10", "xarm7"])
def test_fastest_in_set_and_within_torque_limits_by_rnea(cases, name):
    problem, ras, fast, vel = cases[name]
    smp = fast.sample(2e-3)
    assert ras.contains(smp["s"], smp["sd"]).all()
    assert rnea_excess(problem, smp["q"], smp["qd"], smp["qdd"]) < RNEA_RTOL
    # the joint values are the path's: q = q(s), qd = q' sd, qdd = q' sdd + q'' sd^2
    q, qd, qdd = (fast(smp["t"], order=k) for k in (0, 1, 2))
    assert np.allclose(q, problem.path.q(smp["s"]), atol=1e-12)
    assert np.allclose(qd, smp["qd"], atol=1e-12) and np.allclose(qdd, smp["qdd"], atol=1e-9)
    assert np.allclose(fast.torque(smp["t"]), smp["tau"], atol=1e-9)
    # the bang-bang structure: some joint is at its torque limit almost everywhere
    # (or a joint at its velocity limit), so the profile cannot be sped up
    lo, hi = problem.robot.torque_limits
    at_torque = np.any(np.isclose(smp["tau"], hi, rtol=1e-6) | np.isclose(smp["tau"], lo, rtol=1e-6),
                       axis=1)
    at_speed = np.zeros_like(at_torque) if vel is None else \
        np.any(np.abs(smp["qd"]) >= vel * (1 - 1e-6), axis=1)
    assert np.mean(at_torque | at_speed) > 0.97
    if vel is not None:
        assert np.all(np.abs(smp["qd"]) <= vel * (1 + 1e-9))
    assert smp["sd"][0] == 0.0 and abs(smp["sd"][-1]) < 1e-6  # rest to rest


def test_fastest_time_matches_integration_in_time(cases):
    """t = ∫ ds/sd along the first λ = 1 arc against integrating s̈ = A(s, ṡ) in time
    from rest (no ∫ ds/sd, no quadrature)."""
    problem, _, fast, _ = cases["ur5"]

    def rhs(t, x):
        return [x[1], problem.xset.accel_point(x[0], max(x[1], 0.0))[1]]

    t1 = 0.02  # well before the first switch (λ = 1 from rest)
    sol = solve_ivp(rhs, (0.0, t1), [0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14,
                    dense_output=True)
    t = np.linspace(0.0, t1, 9)
    assert np.allclose(fast.s(t), sol.sol(t)[0], rtol=1e-8, atol=1e-12)
    assert np.allclose(fast.sd(t), sol.sol(t)[1], rtol=1e-7, atol=1e-10)


def test_time_optimal_one_call(cases):
    problem, _, fast, _ = cases["ur5"]
    again = kr.time_optimal(problem)
    assert abs(again.duration - fast.duration) < 1e-9 * fast.duration
    # between given speeds: from a moving start into the paper's target
    moving = kr.time_optimal(problem, x0=(0.1, 2.0), target=kr.Target(0.9, 2.0, 4.0))
    assert moving.sd(0.0)[0] == pytest.approx(2.0)
    assert 2.0 - 1e-9 <= moving.sd(moving.duration)[0] <= 4.0 + 1e-9
    assert moving.s(moving.duration)[0] == pytest.approx(0.9)


# ----------------------------------------------------------------- given durations
@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_trajectory_meets_durations_in_set(cases, name):
    problem, ras, fast, _ = cases[name]
    for factor in (1.1, 1.5, 3.0):
        T = factor * fast.duration
        traj = trj.trajectory(ras, [0.0, 0.0], duration=T)
        assert abs(traj.duration / T - 1.0) < 1e-6
        smp = traj.sample(2e-3)
        assert ras.contains(smp["s"], smp["sd"]).all()
        assert rnea_excess(problem, smp["q"], smp["qd"], smp["qdd"]) < RNEA_RTOL
        assert smp["s"][-1] == pytest.approx(1.0) and smp["sd"][-1] < 1e-6
        # slower than the fastest at every s (the blend lies below it)
        assert np.all(smp["sd"] <= fast.exact(smp["s"])[0] * (1 + 1e-12) + 1e-12)


def test_trajectory_range_and_errors(cases):
    _, ras, fast, _ = cases["ur5"]
    t_fast, t_slow = trj.duration_range(ras, [0.0, 0.0])
    assert t_fast == pytest.approx(fast.duration, rel=1e-9)
    assert t_slow == np.inf  # C_l = 0: the set lets the arm stop on the way
    with pytest.raises(kr.InfeasibleError, match=r"outside the range.*\["):
        trj.trajectory(ras, [0.0, 0.0], duration=0.9 * t_fast)
    with pytest.raises(kr.InfeasibleError, match="not in R_eps"):
        trj.fastest(ras, [0.5, 1.1 * float(ras.upper(0.5)[0])])
    with pytest.raises(kr.InvalidInputError):
        trj.fastest(ras, [0.5])


def test_bounded_range_near_target(ur5_problem):
    """Z_l > 0 near the paper's target: the slowest trajectory cannot stop, so the
    longest duration is finite and durations beyond it are refused."""
    ras = kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), eps=0.01)
    s0 = 0.8
    lo, up = float(ras.lower(s0)[0]), float(ras.upper(s0)[0])
    assert lo > 0
    x0 = [s0, 0.5 * (lo + up)]
    t_fast, t_slow = trj.duration_range(ras, x0)
    assert t_fast < t_slow < np.inf
    for T in (t_fast, 0.5 * (t_fast + t_slow), t_slow):
        traj = trj.trajectory(ras, x0, duration=T)
        assert abs(traj.duration / T - 1.0) < 1e-6
        smp = traj.sample(1e-3)
        assert ras.contains(smp["s"], smp["sd"]).all()
        assert 2.0 - 1e-9 <= smp["sd"][-1] <= 4.0 + 1e-9
    with pytest.raises(kr.InfeasibleError, match="outside the range"):
        trj.trajectory(ras, x0, duration=1.01 * t_slow)


# ----------------------------------------------------------------- PathTrajectory
def test_path_trajectory_reproduces_quintic(ur5_problem):
    """s(t) a quintic: the Hermite interpolant of its samples is exact."""
    T = 2.0
    tn = np.linspace(0.0, T, 5)
    tau = tn / T
    s = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
    sd = (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4) / T
    sdd = (60 * tau - 180 * tau ** 2 + 120 * tau ** 3) / T ** 2
    traj = trj.PathTrajectory.from_samples(ur5_problem, tn, s, sd, sdd)
    t = np.linspace(0.0, T, 37)
    u = t / T
    assert np.allclose(traj.s(t), 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5, atol=1e-14)
    assert np.allclose(traj.sdd(t), (60 * u - 180 * u ** 2 + 120 * u ** 3) / T ** 2, atol=1e-12)
    assert traj.duration == T
    assert traj(t, order=1).shape == (t.size, 6)
    with pytest.raises(AttributeError):
        traj.duration = 3.0  # frozen
    with pytest.raises(ValueError):
        traj.t[0] = 1.0  # read-only arrays
    with pytest.raises(kr.InvalidInputError, match="^t:"):
        traj.s([T + 0.1])
    with pytest.raises(kr.InvalidInputError, match="^t:"):
        trj.PathTrajectory.from_samples(ur5_problem, tn[::-1], s, sd, sdd)


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_joint_trajectory_round_trip(cases, tmp_path, suffix):
    problem, _, fast, _ = cases["ur5"]
    doc = fast.to_joint_trajectory(dt=0.01)
    assert doc["joint_names"] == list(problem.robot.joint_names)
    ns = [p["time_from_start"]["sec"] * 10 ** 9 + p["time_from_start"]["nanosec"]
          for p in doc["points"]]
    assert np.all(np.diff(ns) > 0) and ns[0] == 0
    assert all(0 <= p["time_from_start"]["nanosec"] < 10 ** 9 for p in doc["points"])
    assert abs(ns[-1] * 1e-9 - fast.duration) < 1e-9
    path = tmp_path / f"traj{suffix}"
    (fast.write_json if suffix == ".json" else fast.write_yaml)(path, dt=0.01)
    back = kr.read_joint_trajectory(path)
    smp = fast.sample(0.01)
    assert back["joint_names"] == tuple(problem.robot.joint_names)
    assert np.allclose(back["t"], smp["t"], atol=1e-9)
    for key, ref in (("positions", "q"), ("velocities", "qd"), ("accelerations", "qdd"),
                     ("effort", "tau")):
        assert np.array_equal(back[key], smp[ref])  # floats round-trip exactly
    if suffix == ".json":
        assert json.loads(path.read_text())["points"][0]["time_from_start"] == \
            {"sec": 0, "nanosec": 0}
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write left no temporary file


# ----------------------------------------------------------------- other starts
def test_fastest_beats_closed_loop_from_states_of_the_set(ur5_problem):
    """From states of R_ε (inside, on Z_l, on Z_u) the fastest trajectory reaches X_T
    no later than the Theorem 1 closed loop (safe but slow), and a slower one of a
    requested duration exists."""
    target = kr.Target(0.9, 2.0, 4.0)
    ras = kr.reach_avoid_set(ur5_problem, target, eps=0.01)
    ctrl = ras.controller()
    for s0, frac in ((0.12, 1.0), (0.44, 0.0), (0.64, 0.5)):
        lo, up = float(ras.lower(s0)[0]), float(ras.upper(s0)[0])
        x0 = [s0, lo + frac * (up - lo)]
        fast = trj.fastest(ras, x0)
        run = kr.simulate(ur5_problem, ctrl, [s0, min(x0[1], up * (1 - 1e-8))], target)
        assert run.reached
        assert fast.duration <= run.t_final * (1 + 1e-9)
        assert fast.s(fast.duration)[0] == pytest.approx(0.9)
        t_fast, t_slow = trj.duration_range(ras, x0)
        T = min(1.5 * t_fast, t_slow)
        slow = trj.trajectory(ras, x0, duration=T)
        assert abs(slow.duration / T - 1.0) < 1e-6
        smp = slow.sample(1e-3)
        assert ras.contains(smp["s"], smp["sd"]).all()


def test_slowest_from_a_state_on_an_unstable_piece_of_z_u():
    """UR10, torque limits only: from a state on the λ = 0 piece of Z_u that ends at a
    zero-inertia point, the forward λ = 0 flow is unstable (integrated again it runs
    off to ṡ² ~ 1e29); the slowest profile follows the piece itself."""
    problem = ur10_problem()
    problem = kr.Problem(problem.robot, problem.path, joint_velocity_limits=None)  # without velocity limits
    ras = kr.reach_avoid_set(problem, kr.Target(1.0, 0.0, 0.01), eps=0.01)
    s0 = 0.2880350878270627
    x0 = [s0, float(ras.upper(s0)[0])]
    t_fast, _ = trj.duration_range(ras, x0)
    slow = trj.trajectory(ras, x0, duration=2.0 * t_fast)
    smp = slow.sample(1e-3)
    assert ras.contains(smp["s"], smp["sd"]).all()
    assert rnea_excess(problem, smp["q"], smp["qd"], smp["qdd"]) < RNEA_RTOL
