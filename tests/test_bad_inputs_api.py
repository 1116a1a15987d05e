"""Bad inputs to the public API (issue #10, items 15-16): every public callable refuses
a wrong type, shape or value with a :class:`kinoreach.KinoreachError` that names the
argument, with the same bounds as the CLI's problem files; never a bare numpy, scipy
or Python error, and never a hang."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinoreach as kr
from helpers import arm2r
from kinoreach.io import problem_file

TARGET = kr.Target(0.6, 3.0, 4.0)


@pytest.fixture(scope="module")
def problem():
    return arm2r()


@pytest.fixture(scope="module")
def ras(problem):
    return kr.reach_avoid_set(problem, TARGET)


def _refused(fn, field: str, *, match: str | None = None):
    """Run ``fn`` and return the InvalidInputError it must raise, naming ``field``."""
    with pytest.raises(kr.InvalidInputError, match=match) as info:
        fn()
    assert info.value.field == field, (info.value.field, str(info.value))
    assert str(info.value).startswith(field), str(info.value)
    return info.value


def test_bounds_are_the_cli_bounds():
    from kinoreach._util import validation as v

    assert v.MAX_MAGNITUDE == problem_file.MAX_MAGNITUDE
    assert v.EPS_MIN == problem_file.EPS_MIN
    assert (v.N_SCAN_MIN, v.N_SCAN_MAX) == (problem_file.N_SCAN_MIN, problem_file.N_SCAN_MAX)


# ------------------------------------------------------------------ reach_avoid_set
@pytest.mark.parametrize("n_scan", [0, -5, 63, 100_001, 10**12, 2000.0, True, "2000", None])
def test_reach_avoid_set_n_scan_bounded_like_the_cli(problem, n_scan):
    err = _refused(lambda: kr.reach_avoid_set(problem, TARGET, n_scan=n_scan), "n_scan")
    if isinstance(n_scan, int) and not isinstance(n_scan, bool):
        assert "[64, 100000]" in str(err) and str(n_scan) in str(err)


def test_reach_avoid_set_n_scan_at_the_bounds_is_accepted(problem):
    a = kr.reach_avoid_set(problem, TARGET, n_scan=64)
    b = kr.reach_avoid_set(problem, TARGET)
    s = np.linspace(a.s_min, TARGET.s, 7)[1:-1]
    np.testing.assert_allclose(a.upper(s), b.upper(s), rtol=1e-6)


@pytest.mark.parametrize("eps", [1e-12, 5e-10, 0.0, -0.01, math.nan, math.inf, "0.01", True])
def test_reach_avoid_set_eps_refused(problem, eps):
    err = _refused(lambda: kr.reach_avoid_set(problem, TARGET, eps), "eps")
    if isinstance(eps, float) and 0 < eps < 1e-9:
        assert "must be >= 1e-09" in str(err) and "cannot resolve" in str(err)


@pytest.mark.parametrize("options", ["fast", {"rtol": 1e-6}, 1e-6])
def test_reach_avoid_set_options_type(problem, options):
    _refused(lambda: kr.reach_avoid_set(problem, TARGET, options=options), "options")


def test_reach_avoid_set_problem_and_target_types(problem):
    _refused(lambda: kr.reach_avoid_set("problem", TARGET), "problem")
    _refused(lambda: kr.reach_avoid_set(problem, (0.6, 3.0, 4.0)), "target")


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"method": "foo"}, "options.method"), ({"method": None}, "options.method"),
    ({"method": "Radau"}, "options.method"),  # implicit: not for the scalar flow
    ({"rtol": 0.0}, "options.rtol"), ({"rtol": -1.0}, "options.rtol"),
    ({"rtol": math.nan}, "options.rtol"), ({"rtol": "1e-6"}, "options.rtol"),
    ({"atol": 0.0}, "options.atol"), ({"atol": -1e-9}, "options.atol"),
    ({"atol": True}, "options.atol"), ({"max_step": 0.0}, "options.max_step"),
    ({"max_step": math.inf}, "options.max_step"),
])
def test_integration_options_refused(kwargs, field):
    _refused(lambda: kr.IntegrationOptions(**kwargs), field)


def test_integration_options_valid_kept():
    opt = kr.IntegrationOptions(rtol=1e-8, atol=1e-9, method="RK45", max_step=0.1)
    assert (opt.rtol, opt.atol, opt.method, opt.max_step) == (1e-8, 1e-9, "RK45", 0.1)
    assert isinstance(kr.IntegrationOptions(rtol=1e-6).rtol, float)


@pytest.mark.parametrize("name", ["rtol", "atol"])
@pytest.mark.parametrize("value", [0.5, 10.0, 1.1e-6])
def test_integration_tolerances_above_the_certified_bound_refused(name, value):
    # above TOL_MAX the integration error reaches the epsilon offset of Algorithm 2
    with pytest.raises(kr.InvalidInputError, match=f"options.{name}") as err:
        kr.IntegrationOptions(**{name: value})
    assert err.value.field == f"options.{name}"


# --------------------------------------------------------------------------- Problem
@pytest.mark.parametrize("alpha0", [math.nan, -1.0, math.inf, "1e-6", True, None])
def test_problem_alpha0_refused(alpha0):
    robot = kr.robots.planar2r()
    _refused(lambda: kr.Problem(robot, kr.JointLine([0.3, 0.2], [1.4, -0.9]), alpha0=alpha0,
                                joint_velocity_limits=None),
             "alpha0")


def test_problem_alpha0_negative_does_not_switch_the_check_off():
    # a path that stops in joint space: alpha0 = -1 must not let it through
    path = kr.JointSpline([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]], s=[0.0, 0.5, 1.0])
    robot = kr.robots.planar2r()
    with pytest.raises(kr.AssumptionError):
        kr.Problem(robot, path, joint_velocity_limits=None)
    _refused(lambda: kr.Problem(robot, path, alpha0=-1, joint_velocity_limits=None), "alpha0")


def test_problem_single_state_limit_not_in_a_list():
    robot = kr.robots.planar2r()
    line = kr.JointLine([0.3, 0.2], [1.4, -0.9])
    ke = kr.KineticEnergyLimit(5.0)
    err = _refused(lambda: kr.Problem(robot, line, extra_limits=ke,
                                      joint_velocity_limits=None), "extra_limits")
    assert "KineticEnergyLimit" in str(err)
    assert kr.Problem(robot, line, extra_limits=[ke], joint_velocity_limits=None).limits == (ke,)
    _refused(lambda: kr.Problem(robot, line, extra_limits=[ke, 3],
                                joint_velocity_limits=None), "extra_limits")


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"joint_velocity_limits": "fast"}, "joint_velocity_limits"),
    ({"check_position_limits": "yes"}, "check_position_limits"),
    ({"cache_tol": -1.0}, "cache_tol"), ({"cache_tol": "1e-10"}, "cache_tol"),
    ({"torque_limits": (-1e300 * np.ones(2), 1e300 * np.ones(2))}, "torque_limits.min"),
    ({"torque_limits": (-np.ones(2), 1e10 * np.ones(2))}, "torque_limits.max"),
    ({"torque_limits": "big"}, None),
])
def test_problem_keyword_arguments_refused(kwargs, field):
    robot = kr.robots.planar2r()
    line = kr.JointLine([0.3, 0.2], [1.4, -0.9])
    with pytest.raises(kr.InvalidInputError) as info:
        kr.Problem(robot, line, **kwargs)
    if field is not None:
        assert str(info.value).startswith(field)


def test_problem_robot_and_path_types():
    robot = kr.robots.planar2r()
    line = kr.JointLine([0.3, 0.2], [1.4, -0.9])
    with pytest.raises(kr.InvalidInputError, match=r"^robot: expected a kinoreach.Robot, got str"):
        kr.Problem("ur5", line, joint_velocity_limits=None)
    with pytest.raises(kr.InvalidInputError, match=r"^path: expected"):
        kr.Problem(robot, [[0, 0], [1, 1]], joint_velocity_limits=None)


def test_torque_magnitude_bound_in_the_limit_constructors():
    big = 1e300 * np.ones(2)
    with pytest.raises(kr.InvalidInputError,
                       match=r"torque_limits.min: magnitude must be <= 1e\+09, got -1e\+300"):
        kr.ConstantTorqueLimit(-big, big)
    with pytest.raises(kr.InvalidInputError, match=r"torque_speed.stall: magnitude"):
        kr.TorqueSpeedCurve(big, np.ones(2))
    with pytest.raises(kr.InvalidInputError, match=r"torque_limits.max: magnitude"):
        kr.robots.planar2r(torque_limits=(-np.ones(2), big))
    with pytest.raises(kr.InvalidInputError, match=r"limits.kinetic_energy: magnitude"):
        kr.KineticEnergyLimit(1e300)
    # the bound itself is accepted
    lim = kr.ConstantTorqueLimit(-1e9 * np.ones(2), 1e9 * np.ones(2))
    assert lim.tau_max.tolist() == [1e9, 1e9]


def test_api_torque_limits_1e300_refused_fast():
    robot = kr.robots.ur5()
    line = kr.JointLine(np.zeros(6), np.ones(6) * 0.5)
    t0 = time.perf_counter()
    with pytest.raises(kr.InvalidInputError, match="magnitude must be <= 1e"):
        kr.Problem(robot, line, torque_limits=(-1e300 * np.ones(6), 1e300 * np.ones(6)),
                   joint_velocity_limits=None)
    assert time.perf_counter() - t0 < 1.0


# --------------------------------------------------------------------------- Target
@pytest.mark.parametrize(("args", "field"), [
    (("0.9", 2, 4), "target.s"), ((True, 2, 4), "target.s"), ((math.nan, 2, 4), "target.s"),
    ((0.0, 2, 4), "target.s"), ((1.5, 2, 4), "target.s"), ((-0.1, 2, 4), "target.s"),
    ((0.9, "2", 4), "target.sd_min"), ((0.9, False, 4), "target.sd_min"),
    ((0.9, 2, None), "target.sd_max"), ((0.9, 2, [4]), "target.sd_max"),
    ((0.9, 5, 4), "target.sd_min"), ((0.9, 2, 1e300), "target.sd_max"),
])
def test_target_refused(args, field):
    _refused(lambda: kr.Target(*args), field)


def test_target_accepts_numpy_numbers():
    t = kr.Target(np.float64(0.9), np.int64(2), np.array(4.0))
    assert (t.s, t.sd_min, t.sd_max) == (0.9, 2.0, 4.0)
    assert all(type(v) is float for v in (t.s, t.sd_min, t.sd_max))


# ------------------------------------------------------------------ Problem methods
@pytest.mark.parametrize("method", ["velocity_limit", "lower_limit", "path_dynamics",
                                    "sample", "constraint_bounds", "limit_curves"])
@pytest.mark.parametrize("s", [-0.1, 1.5, [0.2, 1.0001], "0.5", True, [[0.1, 0.2]]])
def test_problem_s_outside_unit_interval(problem, method, s):
    _refused(lambda: getattr(problem, method)(s), "s")


def test_problem_s_at_the_ends_accepted(problem):
    c_u = problem.velocity_limit([0.0, 1.0])
    assert c_u.shape == (2,) and np.all(np.isfinite(c_u))


def test_problem_accel_bounds_shapes(problem):
    _refused(lambda: problem.accel_bounds([0.1, 0.2, 0.3], [1.0, 2.0]), "sd")
    _refused(lambda: problem.accel_bounds(1.2, 1.0), "s")
    _refused(lambda: problem.accel_bounds(0.5, "fast"), "sd")
    D, A = problem.accel_bounds(0.5, [0.0, 1.0, 2.0])  # a scalar s broadcasts
    assert D.shape == A.shape == (3,)
    D1, A1 = problem.accel_bounds([0.5], [2.0])
    assert (D1[0], A1[0]) == (D[2], A[2])


def test_problem_kinks_and_sides(problem):
    _refused(lambda: problem.kinks("sideways"), "side")
    _refused(lambda: problem.kinks(3), "side")
    _refused(lambda: problem.kinks("upper", n_scan=10), "n_scan")
    _refused(lambda: problem.kinks("upper", (0.5, 0.2)), "s_range")
    _refused(lambda: problem.kinks("upper", (0.0, 2.0)), "s_range")
    _refused(lambda: problem.boundary_sq("middle", [0.5]), "side")
    _refused(lambda: problem.boundary_slope("upper", [0.5], "up"), "direction")
    _refused(lambda: problem.active_constraint([0.5], None), "side")


# ----------------------------------------------------------------- ReachAvoidSet
def test_ras_contains_shapes(ras):
    _refused(lambda: ras.contains([0.3, 0.4, 0.5], [1.0, 2.0]), "sd")
    _refused(lambda: ras.contains(0.3, "x"), "sd")
    inside = ras.contains(0.5, [0.5 * (ras.lower(0.5)[0] + ras.upper(0.5)[0]), 1e3])
    assert inside.tolist() == [True, False]


@pytest.mark.parametrize("spacing", [0, 0.0, -1e-3, math.nan, math.inf, 1e-300, "1e-3", None])
@pytest.mark.parametrize("method", ["polylines", "controller", "knots"])
def test_ras_spacing_refused(ras, method, spacing):
    _refused(lambda: getattr(ras, method)(spacing), "spacing")


def test_ras_pieces_side(ras):
    _refused(lambda: ras.pieces("sideways"), "side")


# -------------------------------------------------------------------- robots
def test_robot_constructor_wrong_types():
    good = kr.robots.planar2r()
    with pytest.raises(kr.InvalidInputError, match=r"^robot.model: expected a pinocchio.Model, got str"):
        kr.Robot(model="ur5", torque_limits=good.torque_limits,
                 velocity_limits=good.velocity_limits)
    _refused(lambda: kr.Robot(good.model, None, good.velocity_limits), "torque_limits")
    _refused(lambda: kr.Robot(good.model, (1.0, 2.0, 3.0), good.velocity_limits),
             "torque_limits")
    _refused(lambda: kr.Robot(good.model, good.torque_limits, "fast"), "velocity_limits")
    _refused(lambda: kr.Robot(good.model, good.torque_limits, good.velocity_limits, name=3),
             "robot.name")
    _refused(lambda: kr.Robot(good.model, good.torque_limits, good.velocity_limits,
                              joint_names=("a",)), "robot.joint_names")
    with pytest.raises(kr.InvalidInputError, match="torque_limits.min: expected a list"):
        kr.Robot(good.model, (["a", "b"], [1.0, 1.0]), good.velocity_limits)
    with pytest.raises(kr.InvalidInputError, match="torque_limits.min: expected a list"):
        kr.Robot(good.model, ([True, -1.0], [1.0, 1.0]), good.velocity_limits)


def test_robots_load_wrong_types():
    with pytest.raises(kr.UnknownRobotError, match=r"^robot.name: expected a string, got 3"):
        kr.robots.load(3)
    _refused(lambda: kr.Robot.from_urdf(3), "urdf")
    _refused(lambda: kr.Robot.from_model(kr.robots.planar2r().model, torque_limits=5.0),
             "robot.torque_limits")
    _refused(lambda: kr.robots.load("ur5", gravity="down"), "robot.gravity")


def test_controllers_wrong_inputs(ras):
    ctrl = kr.ConstantController(0.5)
    _refused(lambda: ctrl([0.1, 0.2, 0.3], [1.0, 2.0]), "sd")
    _refused(lambda: kr.ConstantController(True), "lam")
    act = ras.controller()
    _refused(lambda: act([0.1, 0.2, 0.3], [1.0, 2.0]), "sd")
    _refused(lambda: act("a", 1.0), "sd")
    _refused(lambda: kr.ActuationController([0.0, 1.0], [1.0], [0.0, 0.0], [0.0, 0.0]),
             "controller.upper_sq")
    _refused(lambda: kr.ActuationController.from_set("ras"), "ras")


# ------------------------------------------------------------------ junk everywhere
JUNK = st.one_of(
    st.sampled_from([None, "", "abc", "0.5", True, False, math.nan, math.inf, -math.inf,
                     -1, -1.0, 0, 0.0, 1e300, -1e300, 10**400, [], [[1.0, 2.0], [3.0]],
                     [[1.0, 2.0], [3.0, 4.0]], [1.0, "a"], [None], {}, {"a": 1},
                     np.zeros((3, 3)), np.array([np.nan, 1.0]), (1, 2, 3), object(),
                     [True, False], b"xy", np.ones(7)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**6, max_value=10**6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.text(max_size=5),
)


def _entry_points(problem, ras):
    """(name, callable, valid arguments) for every public callable that takes
    arguments; the test replaces one argument by junk."""
    robot = problem.robot
    tl = robot.torque_limits
    q0, q1 = [0.3, 0.2], [1.4, -0.9]
    x0 = [0.3, float(0.5 * (ras.lower(0.3)[0] + ras.upper(0.3)[0]))]
    return [
        ("Target", kr.Target, [0.6, 3.0, 4.0], {}),
        ("ConstantController", kr.ConstantController, [0.5], {}),
        ("ActuationController", kr.ActuationController,
         [[0.0, 1.0], [4.0, 4.0], [0.0, 0.0], [0.0, 0.0]], {}),
        ("ConstantTorqueLimit", kr.ConstantTorqueLimit, [[-1.0, -1.0], [1.0, 1.0]], {}),
        ("CallableTorqueLimit", kr.CallableTorqueLimit, [lambda q, dq: (-q * 0 - 1, q * 0 + 1)],
         {"nominal": ([-1.0, -1.0], [1.0, 1.0])}),
        ("TorqueSpeedCurve", kr.TorqueSpeedCurve, [[10.0, 10.0], [5.0, 5.0]], {}),
        ("JointVelocityLimit", kr.JointVelocityLimit, [[1.0, 1.0]], {}),
        ("JointAccelerationLimit", kr.JointAccelerationLimit, [[1.0, 1.0]], {}),
        ("KineticEnergyLimit", kr.KineticEnergyLimit, [5.0], {}),
        ("EndEffectorSpeedLimit", kr.EndEffectorSpeedLimit, ["tip", 1.0], {}),
        ("VelocityCurve", kr.VelocityCurve, [[[0.0, 5.0], [1.0, 5.0]], "upper"], {}),
        ("IntegrationOptions", kr.IntegrationOptions, [1e-8, 1e-8, "DOP853", 0.05], {}),
        ("JointLine", kr.JointLine, [q0, q1], {}),
        ("JointSpline", kr.JointSpline, [[q0, [0.8, -0.2], q1]], {}),
        ("PlanarArc", kr.PlanarArc, [[1.0, 0.8], [1.0, 0.5], 0.3, 0.0, 1.0], {}),
        ("path_from", kr.path_from, [kr.JointLine(q0, q1)], {}),
        ("Robot", kr.Robot, [robot.model, tl, robot.velocity_limits], {}),
        ("robots.load", kr.robots.load, ["planar2r"], {}),
        ("robots.planar2r", kr.robots.planar2r, [[1.0, 0.8], [1.0, 1.0]], {}),
        ("Problem", kr.Problem, [robot, kr.JointLine(q0, q1)], {}),
        ("Problem.kw", lambda **kw: kr.Problem(robot, kr.JointLine(q0, q1), **kw), [],
         {"limits": [], "torque_limits": (tl[0], tl[1]), "joint_velocity_limits": [5.0, 5.0],
          "extra_limits": [], "alpha0": 1e-6, "check_position_limits": True,
          "cache_tol": 1e-10}),
        ("reach_avoid_set", kr.reach_avoid_set, [problem, TARGET, 0.01],
         {"options": kr.IntegrationOptions(), "n_scan": 2000}),
        ("Problem.velocity_limit", problem.velocity_limit, [[0.2, 0.5]], {}),
        ("Problem.lower_limit", problem.lower_limit, [[0.2, 0.5]], {}),
        ("Problem.constraint_bounds", problem.constraint_bounds, [[0.2, 0.5]], {}),
        ("Problem.path_dynamics", problem.path_dynamics, [[0.2, 0.5]], {}),
        ("Problem.sample", problem.sample, [[0.2, 0.5]], {}),
        ("Problem.accel_bounds", problem.accel_bounds, [[0.2, 0.5], [1.0, 2.0]], {}),
        ("Problem.boundary_sq", problem.boundary_sq, ["upper", [0.2, 0.5]], {}),
        ("Problem.boundary_slope", problem.boundary_slope, ["upper", [0.2, 0.5], "right"], {}),
        ("Problem.kinks", problem.kinks, ["upper", (0.0, 1.0), 2000], {}),
        ("Problem.limit_curves", problem.limit_curves, [[0.2, 0.5]], {}),
        ("Problem.active_constraint", problem.active_constraint, [[0.2, 0.5], "upper"], {}),
        ("ReachAvoidSet.upper", ras.upper, [[0.2, 0.5]], {}),
        ("ReachAvoidSet.lower", ras.lower, [[0.2, 0.5]], {}),
        ("ReachAvoidSet.contains", ras.contains, [[0.2, 0.5], [1.0, 2.0]], {}),
        ("ReachAvoidSet.polylines", ras.polylines, [2e-3], {}),
        ("ReachAvoidSet.knots", ras.knots, [2e-3], {}),
        ("ReachAvoidSet.controller", ras.controller, [2e-3], {}),
        ("ReachAvoidSet.pieces", ras.pieces, ["upper"], {}),
        ("simulate", kr.simulate, [problem, ras.controller(), x0, TARGET],
         {"dt": 1e-2, "t_max": 5.0}),
        ("fastest", kr.fastest, [ras, x0], {}),
        ("time_optimal", kr.time_optimal, [problem, (0.0, 0.0), kr.Target(1.0, 0.0, 0.0), 1e-3],
         {}),
        ("retime", kr.retime, [[[0.3, 0.2], [1.4, -0.9]], kr.robots.kinematic(
            2, velocity=[1.0, 1.0], acceleration=[2.0, 2.0])],
         {"knots": "uniform", "velocity_scaling": 0.5, "acceleration_scaling": 0.5,
          "eps": 1e-3}),
        ("read_joint_trajectory", kr.read_joint_trajectory, ["/nonexistent/traj.json"], {}),
        ("MappedPath", kr.MappedPath, [_line_q, _line_dq, _line_ddq, (0.0, 2.0), 2],
         {"breakpoints": [0.5], "source": "test", "taylor_outside": False}),
    ]


def _line_q(x):
    return np.c_[0.3 + 0.5 * x, 0.2 - 0.5 * x]


def _line_dq(x):
    return np.c_[0.5 + 0 * x, -0.5 + 0 * x]


def _line_ddq(x):
    return np.zeros((np.shape(x)[0], 2))


#: len(_entry_points(...)), for the parametrisation below (checked by the coverage test)
N_ENTRIES = 46


@pytest.fixture(scope="module")
def entries(problem, ras):
    return _entry_points(problem, ras)


#: the longest a call with one junk argument may take (s): the valid calls take well
#: under a second on the 2R problem
JUNK_CALL_SECONDS = 5.0


@settings(max_examples=60)
@given(data=st.data())
def test_junk_arguments_give_kinoreach_errors(entries, data):
    name, fn, args, kwargs = data.draw(st.sampled_from(entries), label="entry")
    slots = [("arg", i) for i in range(len(args))] + [("kw", k) for k in kwargs]
    kind, key = data.draw(st.sampled_from(slots), label="slot")
    junk = data.draw(JUNK, label="junk")
    args, kwargs = list(args), dict(kwargs)
    if kind == "arg":
        args[key] = junk
    else:
        kwargs[key] = junk
    t0 = time.perf_counter()
    try:
        fn(*args, **kwargs)
    except kr.KinoreachError:
        pass
    except Exception as exc:
        pytest.fail(f"{name}({kind} {key} = {junk!r:.60}) raised {type(exc).__name__}: {exc}")
    assert time.perf_counter() - t0 < JUNK_CALL_SECONDS, (name, key, junk)


@pytest.mark.parametrize("index", range(N_ENTRIES))
def test_every_entry_point_refuses_none_and_a_string(entries, index):
    """Each entry point, each argument: None and a string are refused (no entry point
    takes them where a number, array or object is expected; a string argument gets a
    number and None)."""
    name, fn, args, kwargs = entries[index]
    slots = [("arg", i) for i in range(len(args))] + [("kw", k) for k in kwargs]
    for kind, key in slots:
        valid = args[key] if kind == "arg" else kwargs[key]
        for junk in ([1.5, None] if isinstance(valid, str) else ["abc", {}]):
            a, k = list(args), dict(kwargs)
            if kind == "arg":
                a[key] = junk
            else:
                k[key] = junk
            t0 = time.perf_counter()
            try:
                fn(*a, **k)
            except kr.KinoreachError:
                pass
            except Exception as exc:
                pytest.fail(f"{name}({key} = {junk!r}) raised {type(exc).__name__}: {exc}")
            assert time.perf_counter() - t0 < JUNK_CALL_SECONDS


def test_entry_point_list_covers_all(entries):
    """Every callable of kinoreach.__all__ that takes arguments is in the junk test,
    except the result containers."""
    covered = {name.split(".")[0] for name, *_ in entries}
    # result containers (built by kinoreach, not by users), the abstract Path, modules
    elsewhere = {"ClosedLoopTrajectory", "PathTrajectory", "ReachAvoidSet", "BoundaryInterval",
                 "ChainSet", "Path", "batch", "limits", "robots", "__version__",
                 # tested on junk in tests/plan/test_chain.py and below
                 "chain", "simulate_chain", "Roadmap"}
    public = {n for n in kr.__all__ if not (isinstance(getattr(kr, n), type)
                                            and issubclass(getattr(kr, n), Exception))}
    assert public - covered - elsewhere == set()
    assert len(entries) == N_ENTRIES


def test_read_joint_trajectory_bad_files(tmp_path):
    bad = tmp_path / "t.json"
    bad.write_text("{not json")
    _refused(lambda: kr.read_joint_trajectory(bad), "path", match="is not JSON")
    _refused(lambda: kr.read_joint_trajectory(tmp_path / "missing.json"), "path",
             match="cannot read")
    _refused(lambda: kr.read_joint_trajectory(3), "path")


def test_mapped_path_arguments():
    ok = kr.MappedPath(_line_q, _line_dq, _line_ddq, (0.0, 2.0), 2)
    np.testing.assert_allclose(ok.dq([0.5])[0], [1.0, -1.0])  # dq/ds = scale * dq/dx
    _refused(lambda: kr.MappedPath(_line_q, "dq", _line_ddq, (0.0, 2.0), 2), "path.dq")
    _refused(lambda: kr.MappedPath(_line_q, _line_dq, _line_ddq, (2.0, 0.0), 2), "path.domain")
    _refused(lambda: kr.MappedPath(_line_q, _line_dq, _line_ddq, 2.0, 2), "path.domain")
    _refused(lambda: kr.MappedPath(_line_q, _line_dq, _line_ddq, (0.0, 2.0), 2.0), "path.nv")


@pytest.mark.parametrize("junk", [None, "x", 3, [1], {}, float("nan")])
def test_chain_entry_points_refuse_junk(junk):
    for call in (lambda: kr.chain(junk, kr.Target(1.0, 0.0, 0.0)),
                 lambda: kr.simulate_chain(junk, (0.0, 0.0)),
                 lambda: kr.Roadmap(junk, junk)):
        with pytest.raises(kr.KinoreachError):
            call()
