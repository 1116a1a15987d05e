"""simulate always ends, in bounded wall time, in the right status or a named error
(issue #10): coming to rest at the target, non-finite controllers and arguments,
starts outside X, t_max <= 0, a bound on the work of one run."""

from __future__ import annotations

import math
import signal
from contextlib import contextmanager

import numpy as np
import pytest

import kinoreach as kr
from conftest import UR5_Q0
from helpers import arm2r, check_sound

#: wall-time guard of one call (the new code needs a few seconds on a loaded machine;
#: the old one never returned for the rest target and the NaN controller)
WALL = 90

REST = kr.Target(s=0.9, sd_min=0.0, sd_max=0.0)
README = kr.Target(s=0.9, sd_min=2.0, sd_max=4.0)


@contextmanager
def bounded(seconds: int = WALL):
    """Fail (instead of hanging CI) if the block runs longer than ``seconds``."""
    def expire(signum, frame):
        raise TimeoutError(f"simulate did not return within {seconds} s")
    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def rest_cases(ur5_problem):
    """(problem, controller) of the README's UR5 path with the rest target, gravity on
    and off."""
    flat = kr.Problem(kr.robots.ur5(gravity=False), kr.JointLine(UR5_Q0, np.zeros(6)),
                      joint_velocity_limits=None)
    return {g: (p, kr.reach_avoid_set(p, REST, eps=0.01).controller())
            for g, p in ((True, ur5_problem), (False, flat))}


@pytest.fixture(scope="module")
def readme_ctrl(ur5_problem):
    return kr.reach_avoid_set(ur5_problem, README, eps=0.01).controller()


@pytest.mark.parametrize("gravity", [True, False])
def test_coming_to_rest_at_the_target_reaches_it(rest_cases, gravity):
    problem, ctrl = rest_cases[gravity]
    with bounded():
        run = kr.simulate(problem, ctrl, [0.1, 1.0], REST)
    assert run.status == "reached" and run.reached
    assert run.s[-1] == pytest.approx(0.9, abs=1e-12)
    assert 0.0 <= run.sd[-1] <= 1e-6  # ṡ² at c within atol = 1e-12 of 0
    tau_scale = np.abs(run.tau_max).max()
    assert run.max_torque_violation() <= 1e-6 * tau_scale
    # inside X all the way, and slowing down to rest over the last samples
    c_l, c_u = problem.constraint_bounds(run.s)
    assert np.all(run.sd <= c_u * (1 + 1e-6)) and np.all(run.sd >= c_l - 1e-6)
    assert np.all(np.diff(run.sd[-20:]) < 0)
    # the samples are one consistent motion across the switch to the s-integration:
    # ds/dt matches ṡ (central differences, O(dt²) with ṡ̈ bounded)
    mid = np.gradient(run.s, run.t)[1:-1]
    assert np.allclose(mid, run.sd[1:-1], rtol=0, atol=2e-4 * np.abs(run.sd).max())
    # and the time to rest from the last samples matches a constant-deceleration stop:
    # ṡ(t_k) ≈ |ṡ̈| (t_final − t_k)
    k = run.t.size - 5
    assert run.sd[k] == pytest.approx(-run.sdd[k] * (run.t_final - run.t[k]), rel=0.05)


def test_states_of_a_rest_set_come_to_rest_at_the_target():
    """Theorem 1 with X_T = {(c, 0)}: sampled states of R_eps (on both boundaries and
    inside) of the planar 2R arm all reach, within the torque limits."""
    problem = arm2r()
    target = kr.Target(0.95, 0.0, 0.0)
    ras = kr.reach_avoid_set(problem, target, eps=0.01)
    with bounded():
        runs = check_sound(problem, ras, n_states=5, seed=3)
    assert all(r.s[-1] == 0.95 and r.sd[-1] <= 1e-6 for r in runs)


def test_readme_run_is_unchanged(ur5_problem, readme_ctrl):
    """The README example (target [2, 4]) still reaches with the same final state as
    the pure time integration (old value 2.2466618877482114, t_final 0.3922703119717787).

    The final state depends on the set through the controller's tables: sets computed
    at rtol 1e-10, 1e-12 and 1e-13 (boundaries within 2e-10 of each other) gave final
    ṡ of 2.2466618878, 2.2466618855 and 2.2466619004 with the DOP853 trajectories and
    2.2466618809 and 2.2466618847 with the exact frozen-row integration (issue #13),
    so the final state is pinned to 2e-8 relative, the spread of those runs."""
    with bounded():
        run = kr.simulate(ur5_problem, readme_ctrl, [0.1, 2.0], README)
    assert run.status == "reached"
    assert run.sd[-1] == pytest.approx(2.2466618877482114, rel=2e-8)
    assert run.t_final == pytest.approx(0.3922703119717787, rel=2e-8)
    assert run.s[-1] == 0.9


def test_nan_controller_is_an_error_naming_it(ur5_problem):
    with bounded(), pytest.raises(kr.InvalidInputError, match="controller") as err:
        kr.simulate(ur5_problem, lambda s, sd: float("nan"), [0.1, 2.0], README)
    assert err.value.field == "controller" and "nan" in str(err.value)


def test_controller_turning_nan_midway_is_an_error(ur5_problem, readme_ctrl):
    def ctrl(s, sd):
        return readme_ctrl(s, sd) if np.all(np.asarray(s) < 0.5) else math.nan
    with bounded(), pytest.raises(kr.InvalidInputError, match="controller"):
        kr.simulate(ur5_problem, ctrl, [0.1, 2.0], README)


@pytest.mark.parametrize("lam", [1.5, -0.2, math.inf])
def test_controller_outside_0_1_is_an_error(ur5_problem, lam):
    with bounded(), pytest.raises(kr.InvalidInputError, match="lambda") as err:
        kr.simulate(ur5_problem, lambda s, sd: lam, [0.1, 2.0], README)
    assert err.value.field == "controller"


def test_controller_rounding_past_1_is_clipped(ur5_problem):
    """λ = 1 + 1e-13 is rounding: clipped, the run is the one of λ = 1."""
    with bounded():
        a = kr.simulate(ur5_problem, lambda s, sd: 1.0 + 1e-13, [0.1, 1.0], README)
        b = kr.simulate(ur5_problem, kr.ConstantController(1.0), [0.1, 1.0], README)
    assert a.status == b.status and a.t_final == b.t_final
    assert np.array_equal(a.lam, b.lam) and a.lam.max() == 1.0


@pytest.mark.parametrize("kwargs, field", [
    (dict(t_max=math.nan), "t_max"), (dict(t_max=-1.0), "t_max"), (dict(t_max=0.0), "t_max"),
    (dict(t_max=math.inf), "t_max"), (dict(dt=math.nan), "dt"), (dict(dt=0.0), "dt"),
    (dict(dt=1e-12), "dt"), (dict(rtol=math.nan), "rtol"), (dict(rtol=0.0), "rtol"),
    (dict(atol=-1.0), "atol"), (dict(leave_tol=math.nan), "leave_tol"),
    (dict(leave_tol=-1e-6), "leave_tol"), (dict(max_step=0.0), "max_step"),
    (dict(max_step=math.nan), "max_step"), (dict(max_evaluations=0), "max_evaluations"),
    (dict(max_evaluations=1.5), "max_evaluations"), (dict(max_evaluations=True), "max_evaluations"),
])
def test_bad_arguments_are_named(ur5_problem, readme_ctrl, kwargs, field):
    with bounded(), pytest.raises(kr.InvalidInputError) as err:
        kr.simulate(ur5_problem, readme_ctrl, [0.1, 2.0], README, **kwargs)
    assert err.value.field == field and str(err.value).startswith(field)


@pytest.mark.parametrize("x0", [[0.1, math.nan], [math.inf, 1.0], [0.1], [0.95, 1.0],
                                [-0.1, 1.0], [0.1, -1.0]])
def test_bad_start_is_named(ur5_problem, readme_ctrl, x0):
    with pytest.raises(kr.InvalidInputError) as err:
        kr.simulate(ur5_problem, readme_ctrl, x0, README)
    assert err.value.field == "x0"


@pytest.mark.parametrize("args, field", [
    (("problem", "ctrl", README), "problem"), (("P", 3.0, README), "controller"),
    (("P", "ctrl", (0.9, 2.0, 4.0)), "target")])
def test_bad_objects_are_named(ur5_problem, readme_ctrl, args, field):
    problem = ur5_problem if args[0] == "P" else args[0]
    ctrl = readme_ctrl if args[1] == "ctrl" else args[1]
    with pytest.raises(kr.InvalidInputError) as err:
        kr.simulate(problem, ctrl, [0.1, 2.0], args[2])
    assert err.value.field == field


@pytest.mark.parametrize("sd0", [4.5, 5.5])
def test_start_above_c_u_is_infeasible(ur5_problem, readme_ctrl, sd0):
    """(0.1, 4.5) used to report "reached" with 80 N·m of torque violation, (0.1, 5.5) an
    IntegrationError; both starts are above C_u(0.1) = 4.38."""
    c_u = ur5_problem.velocity_limit([0.1])[0]
    assert sd0 > c_u
    with bounded(), pytest.raises(kr.InfeasibleError, match=r"x0: .*C_u\(0.1\) = 4.38"):
        kr.simulate(ur5_problem, readme_ctrl, [0.1, sd0], README)


def test_start_just_inside_c_u_runs(ur5_problem):
    """A start on C_u (inside X) is accepted; full deceleration stays in X."""
    c_u = ur5_problem.velocity_limit([0.1])[0]
    with bounded():
        run = kr.simulate(ur5_problem, kr.ConstantController(0.0), [0.1, c_u], README)
    assert run.status in ("missed", "left_upper", "left_lower")


def test_reached_means_every_sample_in_x_within_the_torque_limits(ur5_problem, readme_ctrl):
    with bounded():
        run = kr.simulate(ur5_problem, readme_ctrl, [0.1, 2.0], README)
    assert run.reached
    c_l, c_u = ur5_problem.constraint_bounds(run.s)
    assert np.all(run.sd <= c_u * (1 + 1e-6)) and np.all(run.sd >= c_l)
    assert run.max_torque_violation() <= 1e-6 * np.abs(run.tau_max).max()


def test_the_sample_check_flags_the_first_sample_outside_x(ur5_problem, readme_ctrl):
    """The after-the-fact check (the backstop of the events) on a reached run's samples
    perturbed once: above C_u, below C_l, a torque past its limit."""
    from kinoreach.motion.closed_loop import _first_violation
    run = kr.simulate(ur5_problem, readme_ctrl, [0.1, 2.0], README)
    smp = ur5_problem.sample(run.s)
    args = (run.tau, run.tau_min, run.tau_max, 1e-6)
    assert _first_violation(ur5_problem, smp, run.s, run.sd, *args) is None
    c_u = ur5_problem.velocity_limit(run.s)
    k = run.s.size // 2
    sd = run.sd.copy()
    sd[k] = c_u[k] * (1 + 1e-5)
    assert _first_violation(ur5_problem, smp, run.s, sd, *args) == (k, "left_upper")
    sd[k - 3] = -1e-3
    assert _first_violation(ur5_problem, smp, run.s, sd, *args) == (k - 3, "left_lower")
    tau = run.tau.copy()
    tau[k + 1, 2] = run.tau_max[k + 1, 2] + 1e-3 * np.abs(run.tau_max).max()
    assert _first_violation(ur5_problem, smp, run.s, run.sd, tau, *args[1:]) == (k + 1, "torque_limit")


@pytest.mark.parametrize("name", ["ur5_line", "panda_20"])
def test_the_rows_settle_inside_x_only_inside(name):
    """The sample check evaluates C_l, C_u only where the rows do not show a state
    inside X (D well below A, rows without inertia within their bounds, state limits
    away). Such states are inside by C_l, C_u: on a fine grid with UR5's zero-inertia
    points, and on the Panda case, whose locked fingers and joint acceleration rows
    have no inertia everywhere and whose joint velocity limits are state limits; just
    outside C_u and C_l none is; and inside, most states are settled by the rows."""
    import importlib
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import corpus

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    problem = corpus.build(corpus.case_by_name(name)).problem()
    rng = np.random.default_rng(3)
    s = np.concatenate([np.linspace(0.0, 1.0, 100001), rng.uniform(0.0, 1.0, 20000)])
    c_l, c_u = problem.constraint_bounds(s)

    def settled(sd):
        smp = problem.sample(s)
        D_i, A_i = problem.accel_candidates_at(smp, sd)
        return sim._inside_by_rows(problem, smp, sd, D_i, A_i)

    for sd in (c_u * (1.0 + 1e-9), c_l * (1.0 - 1e-9) - 1e-12, -c_u):
        assert not settled(sd).any()
    sd = c_l + rng.uniform(0.0, 1.0, s.size) * (c_u - c_l)
    inside = settled(sd)
    assert inside.mean() > 0.9
    assert np.all((sd[inside] <= c_u[inside]) & (sd[inside] >= c_l[inside]))


def test_evaluation_budget_bounds_a_run(ur5_problem, readme_ctrl):
    with bounded(), pytest.raises(kr.IntegrationError, match="max_evaluations: .* 200 "):
        kr.simulate(ur5_problem, readme_ctrl, [0.1, 2.0], README, max_evaluations=200)


def test_timeout_status(ur5_problem, readme_ctrl):
    with bounded():
        run = kr.simulate(ur5_problem, readme_ctrl, [0.1, 2.0], README, t_max=0.1)
    assert run.status == "timeout" and run.t_final == pytest.approx(0.1, abs=1e-12)
    assert not run.reached


def test_constant_controller_rejects_levels_outside_0_1():
    for bad in (1.5, -0.1, math.nan):
        with pytest.raises(kr.InvalidInputError):
            kr.ConstantController(bad)
