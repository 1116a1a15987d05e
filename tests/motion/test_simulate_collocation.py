"""simulate(method="collocation") (issue #13): the closed loop in s by Gauss collocation
on the controller's knots. Checked against DOP853 in time at a tighter tolerance than
its default (the independent reference), and for the same statuses, events, sample
checks and evaluation bound as method="time"."""

from __future__ import annotations

import math

import numpy as np
import pytest

import kinoreach as kr
from helpers import BOUNDARY_INSET, arm2r
from kinoreach.motion import _collocation, _collocation_field, _collocation_grid

README = kr.Target(s=0.9, sd_min=2.0, sd_max=4.0)
REST = kr.Target(s=0.9, sd_min=0.0, sd_max=0.0)


@pytest.fixture(scope="module")
def readme(ur5_problem):
    return kr.reach_avoid_set(ur5_problem, README, eps=0.01).controller()


@pytest.fixture(scope="module")
def reference(ur5_problem, readme):
    """The README run by DOP853 at rtol 1e-12 (its default is 1e-10)."""
    return kr.simulate(ur5_problem, readme, [0.1, 2.0], README, rtol=1e-12, atol=1e-14,
                       max_evaluations=10**7, method="time")


def test_readme_run_matches_a_tight_time_integration(ur5_problem, readme, reference):
    """Within 1e-9 of DOP853 at rtol 1e-12 in t_final and ṡ(c), and closer to it than
    DOP853 at its default rtol 1e-10 (which is ~5e-9 off in t_final)."""
    run = kr.simulate(ur5_problem, readme, [0.1, 2.0], README, method="collocation")
    default = kr.simulate(ur5_problem, readme, [0.1, 2.0], README, method="time")
    assert run.status == "reached" and run.s[-1] == 0.9
    for a, b, c in ((run.t_final, reference.t_final, default.t_final),
                    (run.sd[-1], reference.sd[-1], default.sd[-1])):
        assert abs(a - b) <= 1e-9 * abs(b)
        assert abs(a - b) < abs(c - b)
    # the whole motion: s at the same output times (both sampled every 1 ms)
    n = min(run.t.size, reference.t.size) - 1
    assert np.array_equal(run.t[:n], reference.t[:n])
    assert np.abs(run.s[:n] - reference.s[:n]).max() <= 1e-9
    assert np.abs(run.sd[:n] - reference.sd[:n]).max() <= 1e-8


def test_collocation_is_used_and_its_cost_follows_the_knots(ur5_problem, readme):
    """The run is integrated in s (not silently in time) with a bounded number of
    evaluations per grid interval: the controller's kinks never shrink a step."""
    calls = []
    real = _collocation.run

    def spy(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append(out)
        return out

    _collocation.run = spy
    try:
        run = kr.simulate(ur5_problem, readme, [0.1, 2.0], README, method="collocation")
    finally:
        _collocation.run = real
    assert len(calls) == 1 and calls[0][1].reason == "arc"
    phase = calls[0][0]
    assert phase.sol.s[0] == 0.1 and phase.sol.s[-1] == pytest.approx(0.9 - 1e-6, abs=1e-15)
    knots = np.count_nonzero((readme.s > 0.1) & (readme.s < 0.9))
    grid = max(knots, int(0.8 / _collocation_grid.H_MAX))
    assert phase.sol.s.size < 3 * grid
    # the evaluation budget counts stage evaluations: about 2 per interval
    bound = 6 * (knots + int(0.8 / _collocation_grid.H_MAX)) + 20_000
    kr.simulate(ur5_problem, readme, [0.1, 2.0], README, method="collocation",
                max_evaluations=bound)
    assert run.reached


def test_coming_to_rest_and_from_rest(ur5_problem):
    """Rest target: s = c exactly, ṡ(c) ≤ 1e-6, every sample in X and one consistent
    motion across the switches (time → s at ṡ = 0.02 from rest, s → the last stretch)."""
    ctrl = kr.reach_avoid_set(ur5_problem, REST, eps=0.01).controller()
    run = kr.simulate(ur5_problem, ctrl, [0.1, 0.0], REST, method="collocation")
    ref = kr.simulate(ur5_problem, ctrl, [0.1, 0.0], REST, method="time")
    assert run.status == ref.status == "reached"
    assert run.s[-1] == pytest.approx(0.9, abs=1e-12) and 0.0 <= run.sd[-1] <= 1e-6
    assert run.t_final == pytest.approx(ref.t_final, rel=1e-7)
    c_l, c_u = ur5_problem.constraint_bounds(run.s)
    assert np.all(run.sd <= c_u * (1 + 1e-6)) and np.all(run.sd >= c_l - 1e-6)
    mid = np.gradient(run.s, run.t)[1:-1]
    assert np.allclose(mid, run.sd[1:-1], rtol=0, atol=2e-4 * np.abs(run.sd).max())
    assert run.max_torque_violation() <= 1e-6 * np.abs(run.tau_max).max()


def test_timeout_and_budget_as_in_time(ur5_problem, readme, reference):
    run = kr.simulate(ur5_problem, readme, [0.1, 2.0], README, t_max=0.1,
                      method="collocation")
    assert run.status == "timeout" and run.t_final == pytest.approx(0.1, abs=1e-12)
    k = int(np.flatnonzero(np.isclose(reference.t, 0.1, rtol=0, atol=1e-12))[0])
    assert run.s[-1] == pytest.approx(reference.s[k], abs=1e-9)
    with pytest.raises(kr.IntegrationError, match="max_evaluations: .* 200 "):
        kr.simulate(ur5_problem, readme, [0.1, 2.0], README, max_evaluations=200,
                    method="collocation")


@pytest.mark.parametrize("s0", [0.3, 0.5])
def test_a_controller_of_a_stronger_robot_leaves_x_upward(ur5_problem, s0):
    """The Theorem 1 controller of the same path with 1.5x the torque limits, from
    0.99 C_u: the real robot goes above its C_u. left_upper, as in time, where the
    events of the time integration put it (ṡ = C_u (1 + leave_tol))."""
    lo, hi = ur5_problem.torque.tau_min, ur5_problem.torque.tau_max
    strong = kr.Problem(kr.robots.ur5(torque_limits=(1.5 * lo, 1.5 * hi)), ur5_problem.path,
                        joint_velocity_limits=None)
    ctrl = kr.reach_avoid_set(strong, README, eps=0.01).controller()
    x0 = [s0, 0.99 * float(ur5_problem.velocity_limit([s0])[0])]
    run = kr.simulate(ur5_problem, ctrl, x0, README, method="collocation")
    ref = kr.simulate(ur5_problem, ctrl, x0, README, method="time")
    assert ref.status == run.status == "left_upper" and not run.reached
    assert run.t_final == pytest.approx(ref.t_final, rel=1e-8)
    assert run.s[-1] == pytest.approx(ref.s[-1], abs=1e-9)
    n = run.t.size - 1
    assert np.abs(run.s[:n] - ref.s[:n]).max() <= 1e-8


def test_states_of_a_rest_set_reach_by_collocation():
    """Theorem 1 on the planar 2R arm: sampled states of R_eps (both boundaries and
    inside) reach X_T = {(c, 0)} within the torque limits."""
    problem = arm2r()
    target = kr.Target(0.95, 0.0, 0.0)
    ras = kr.reach_avoid_set(problem, target, eps=0.01)
    ctrl = ras.controller()
    rng = np.random.default_rng(5)
    for k in range(5):
        s0 = rng.uniform(ras.s_min + 1e-6, 0.8)
        up, lo = ras.upper([s0])[0], ras.lower([s0])[0]
        sd0 = lo + [0.0, 1.0, 0.5, rng.uniform(), rng.uniform()][k] * (up - lo)
        sd0 = min(max(sd0, lo + BOUNDARY_INSET * up), up * (1 - BOUNDARY_INSET))
        run = kr.simulate(problem, ctrl, [s0, sd0], target, method="collocation")
        assert run.reached, (s0, sd0, run.status)
        assert run.s[-1] == 0.95 and run.sd[-1] <= 1e-6
        assert run.max_torque_violation() <= 1e-6 * np.abs(run.tau_max).max()


def test_unknown_method_is_named(ur5_problem, readme):
    with pytest.raises(kr.InvalidInputError) as err:
        kr.simulate(ur5_problem, readme, [0.1, 2.0], README, method="rk4")
    assert err.value.field == "method" and str(err.value).startswith("method")


@pytest.mark.parametrize("name", ["ur10_chord", "xarm7_8"])
def test_planner_splines_match_a_tight_time_integration(name):
    """On the corpus's 50-waypoint UR10 spline (chord knots) and the 8-piece xArm7
    spline, from the middle of R_ε at s_min into X_T: t_final within 2e-10 (relative)
    and ṡ(c) within 1e-10 of DOP853 at rtol 1e-12 (observed 6e-11 and 5e-12; DOP853's
    own spread between rtol 1e-11 and 1e-13 is ~1e-10 there)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import corpus

    built = corpus.build(corpus.case_by_name(name))
    problem = built.problem()
    ras = kr.reach_avoid_set(problem, built.target, eps=1e-3)
    ctrl = ras.controller()
    s0 = ras.s_min
    x0 = [s0, 0.5 * float(ras.upper([s0])[0] + ras.lower([s0])[0])]
    ref = kr.simulate(problem, ctrl, x0, built.target, rtol=1e-12, atol=1e-14,
                      max_evaluations=10**7, method="time")
    run = kr.simulate(problem, ctrl, x0, built.target)
    assert ref.status == run.status == "reached"
    assert abs(run.t_final - ref.t_final) <= 2e-10 * ref.t_final
    assert abs(run.sd[-1] - ref.sd[-1]) <= 1e-10


def _corpus_controller(name):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import corpus

    built = corpus.build(corpus.case_by_name(name))
    problem = built.problem()
    ras = kr.reach_avoid_set(problem, built.target, eps=1e-3)
    return problem, ras.controller(), built.target


def test_from_rest_the_time_phase_hands_over_to_s(monkeypatch):
    """From rest on the UR10 chord-knot spline the run is one time phase up to
    ṡ = 2 SD_FLOOR, then s: DOP853's event puts that crossing a rounding below
    2 SD_FLOOR (0.019999999999994), which once sent every following time phase back
    at once, 63 times, and the whole motion was integrated in time."""
    import importlib

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    problem, ctrl, target = _corpus_controller("ur10_chord")
    calls = {"time": 0, "s": 0}
    real_time, real_s = sim._time_phase, _collocation.run

    def time_spy(*args, **kwargs):
        calls["time"] += 1
        return real_time(*args, **kwargs)

    def s_spy(*args, **kwargs):
        calls["s"] += 1
        return real_s(*args, **kwargs)

    monkeypatch.setattr(sim, "_time_phase", time_spy)
    monkeypatch.setattr(_collocation, "run", s_spy)
    run = kr.simulate(problem, ctrl, [0.0, 0.0], target)
    assert run.status == "reached"
    assert calls == {"time": 1, "s": 1}
    # as accurate as before: DOP853 at rtol 1e-12 is itself 1.4e-10 from rtol 1e-13
    # here, which the collocation run is within 2e-11 of
    ref = kr.simulate(problem, ctrl, [0.0, 0.0], target, method="time", rtol=1e-12,
                      atol=1e-14, max_evaluations=10**7)
    assert abs(run.t_final - ref.t_final) <= 5e-10 * ref.t_final


def test_an_s_phase_ending_before_its_first_interval_keeps_its_start_time(ur5_problem,
                                                                            readme):
    """An s-phase that stops at once (ṡ under SD_FLOOR at its first stages) hands back
    its own start (t0, s0, ṡ0), not t = 0."""
    import importlib

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    loop = sim._ClosedLoop(ur5_problem, readme, 10**6)
    sd0 = 0.5 * _collocation.SD_FLOOR
    phase, out = _collocation.run(ur5_problem, readme, loop, 3.25, 0.5, sd0, 0.9, 60.0,
                                  1e-9)
    assert phase is None
    assert (out.reason, out.t, out.s, out.sd) == ("slow", 3.25, 0.5, sd0)


@pytest.mark.parametrize("name", ["panda_20", "ur10_chord"])
def test_rows_from_the_cache_equal_the_sampled_rows(name):
    """The closed loop's rows from the cache's polynomials alone (torque rows; and the
    acceleration rows M = q', C = q'', g = 0 of the Panda case) are the rows of
    AffineRows.sample bit for bit, zero-inertia masks included."""
    import importlib

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    problem, ctrl, _ = _corpus_controller(name)
    field = _collocation_field._Field(problem, ctrl, sim._ClosedLoop(problem, ctrl, 10**9))
    assert field._mcg is not None
    rng = np.random.default_rng(7)
    starts = problem.dynamics_cache.starts
    s = np.sort(np.concatenate([rng.uniform(0.0, 1.0, 3000),
                                starts[(starts >= 0.0) & (starts <= 1.0)]]))
    fast = field._coefficients(s)
    field._mcg = None
    slow = field._coefficients(s)
    for a, b in zip(fast, slow):
        assert a.shape == b.shape
        assert np.array_equal(a, b)


def test_a_guess_past_a_coarse_end_below_zero_is_finite(monkeypatch):
    """The first guess ahead of a coarse solution whose last node value is below 0
    (the coarse grid overshot; seen with COARSE = 32 on the UR10 spline from rest) is
    finite: math.sqrt of it raised ValueError out of simulate. The run with that
    coarse grid reaches the target as the default one does."""
    import importlib

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    problem, ctrl, target = _corpus_controller("ur10_uniform")
    field = _collocation_field._Field(problem, ctrl, sim._ClosedLoop(problem, ctrl, 10**9))
    guess = _collocation._band_guess(field, np.linspace(0.5, 0.6, 101), 0.5, -1e-3, -0.2)
    assert np.all(np.isfinite(guess))
    base = kr.simulate(problem, ctrl, [0.0, 0.0], target)
    monkeypatch.setattr(_collocation, "COARSE", 32)
    run = kr.simulate(problem, ctrl, [0.0, 0.0], target)
    assert base.reached and run.reached
    assert run.t_final == pytest.approx(base.t_final, rel=1e-8)


def test_a_bound_with_a_pole_inside_an_interval_is_resolved(monkeypatch):
    """On the stress corpus's xArm7 spline (seed 4242, path 3) the active A_0 falls
    6200 → 2500 within 2e-5 of s next to a zero of a row's inertia (A_i ~ 1/M_i); one
    2-stage interval there put ṡ² 1.6e-5 off and t_final 1.7e-8 (a tight DOP853 run
    agrees with itself to 1e-10). Such intervals are split now: the s-phase's nodes
    across the stretch agree with DOP853 in s at rtol 1e-13 to 1e-6 (1.7e-7 is left in
    the dip after it, where y ~ 0.26 and F changes 30 % in one interval; t_final is then
    6e-11 off a DOP853 run at rtol 3e-14)."""
    import importlib

    from scipy.integrate import solve_ivp

    from helpers import stress_case

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    case = stress_case(4242, 4, "xarm7/uniform/m=18/path3/target0", 0.01)
    ctrl = kr.reach_avoid_set(case.problem, case.target, case.eps).controller()
    phases = []
    run = _collocation.run

    def spy(*args, **kwargs):
        phase, out = run(*args, **kwargs)
        phases.append(phase)
        return phase, out

    monkeypatch.setattr(sim._collocation, "run", spy)
    assert kr.simulate(case.problem, ctrl, [0.0, 0.0], case.target).reached
    sol = max((p for p in phases if p is not None), key=lambda p: p.sol.s.size).sol
    i0, i1 = np.searchsorted(sol.s, [0.0262, 0.0285])
    loop = sim._ClosedLoop(case.problem, ctrl, 10**9)
    ref = solve_ivp(lambda s, y: [2.0 * loop.accel(s, math.sqrt(max(y[0], 0.0)))],
                    (sol.s[i0], sol.s[i1]), [sol.y[i0]], method="DOP853", rtol=1e-13,
                    atol=1e-15, t_eval=sol.s[i0:i1 + 1])
    assert np.max(np.abs(ref.y[0] - sol.y[i0:i1 + 1]) / sol.y[i0:i1 + 1]) < 1e-6


def test_bounds_varying_like_a_pole_are_flagged():
    """_bounds_vary: same mode and D or A changing by more than 10 % of the smaller
    (1/M near a zero of M); not a sign change of a bound, not a change of mode."""
    mode = np.array([[4, 4], [4, 4], [4, 5], [4, 4]])
    D = np.array([[-1.0, -1.05], [-1.0, -1.0], [-1.0, -9.0], [-1.0, 1.0]])
    A = np.array([[6200.0, 2500.0], [5.0, 5.2], [5.0, 5.0], [5.0, 5.0]])
    assert _collocation_grid._bounds_vary(mode, D, A).tolist() == [True, False, False, False]
