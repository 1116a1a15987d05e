"""Paths from real sources (issue #11): knot rules and boundary conditions of
JointSpline, waypoints from CSV / arrays matched to a robot's joints, adapters of
SciPy and toppra paths and callables (the domain mapped to s in [0, 1]), and the
public Path protocol."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import Akima1DInterpolator, CubicSpline, PchipInterpolator, make_interp_spline

import kinoreach as kr

#: the 50 UR10 waypoints of shared/paths (a copy next to the example)
UR10_CSV = Path(__file__).parents[2] / "examples" / "ur10_50_waypoints.csv"
RNG = np.random.default_rng(11)


@pytest.fixture(scope="module")
def ur10():
    return kr.robots.load("ur10")


@pytest.fixture(scope="module")
def ur10_waypoints():
    data = np.genfromtxt(UR10_CSV, delimiter=",", names=True)
    return list(data.dtype.names), np.column_stack([data[n] for n in data.dtype.names])


# ----------------------------------------------------------------- knots and bc_type
def test_knot_rules_match_hand_computation():
    wp = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0], [9.0, 13.0]])  # steps 5, 1, 10
    np.testing.assert_array_equal(kr.JointSpline(wp).knots, [0, 1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(kr.JointSpline(wp, knots="chord").knots, [0, 5 / 16, 6 / 16, 1],
                               rtol=0, atol=1e-15)
    r = np.sqrt([5.0, 1.0, 10.0])
    np.testing.assert_allclose(kr.JointSpline(wp, knots="centripetal").knots,
                               np.r_[0, np.cumsum(r)] / r.sum(), rtol=0, atol=1e-15)
    # the spline passes through the waypoints at its knots
    p = kr.JointSpline(wp, knots="chord")
    np.testing.assert_allclose(p.q(p.knots), wp, atol=1e-12)
    # knots= array and the older s= give the same spline
    s = [0.0, 0.2, 0.7, 1.0]
    a, b = kr.JointSpline(wp, knots=s), kr.JointSpline(wp, s=s)
    x = np.linspace(0, 1, 33)
    np.testing.assert_array_equal(a.q(x), b.q(x))
    assert a.knot_rule == "array"


@pytest.mark.parametrize("kwargs, field", [
    ({"knots": "arc"}, "path.knots"),
    ({"knots": [0.0, 0.5, 0.4, 1.0]}, "path.knots"),
    ({"s": [0.0, 0.5, 1.0]}, "path.s"),
    ({"knots": "chord", "s": [0.0, 0.2, 0.7, 1.0]}, "path.s"),
])
def test_bad_knots_name_their_field(kwargs, field):
    wp = RNG.normal(size=(4, 2))
    with pytest.raises(kr.InvalidInputError) as info:
        kr.JointSpline(wp, **kwargs)
    assert info.value.field == field and str(info.value).startswith(field)


def test_chord_knots_drop_repeated_waypoints():
    """A repeated waypoint (a zero chord) is dropped, not a refusal: the spline is the
    one without it (issue #25; tests/model/test_path_inputs.py has the other knot rules)."""
    wp = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 0.0]])
    p = kr.JointSpline(wp, knots="chord")
    q = kr.JointSpline(wp[[0, 1, 3]], knots="chord")
    assert p.dropped_waypoints == (2,)
    np.testing.assert_array_equal(p.knots, q.knots)
    s = np.linspace(0.0, 1.0, 101)
    np.testing.assert_array_equal(p.q(s), q.q(s))


@pytest.mark.parametrize("m", [2, 3, 6])
def test_clamped_spline_has_zero_end_slopes(m):
    wp = RNG.normal(size=(m, 3))
    p = kr.JointSpline(wp, bc_type="clamped")
    np.testing.assert_allclose(p.dq([0.0, 1.0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(p.q(p.knots), wp, atol=1e-12)
    # and it is not the natural spline (whose ends have q'' = 0 instead)
    assert np.abs(p.ddq([0.0, 1.0])).max() > 1e-3
    assert np.abs(kr.JointSpline(wp, bc_type="natural").ddq([0.0, 1.0])).max() < 1e-10


# ----------------------------------------------------------------- CSV and arrays
def _write_csv(path, names, wp, order):
    lines = [",".join(names[j] for j in order)]
    lines += [",".join(repr(float(v)) for v in row[order]) for row in wp]
    path.write_text("\n".join(lines) + "\n")


def test_csv_columns_are_matched_to_the_robot_joint_order(tmp_path, ur10, ur10_waypoints):
    names, wp = ur10_waypoints
    assert names == list(ur10.joint_names) and wp.shape == (50, 6)
    shuffled = tmp_path / "shuffled.csv"
    order = np.array([3, 0, 5, 1, 4, 2])
    _write_csv(shuffled, names, wp, order)
    a = kr.JointSpline.from_csv(UR10_CSV, ur10, knots="chord")
    b = kr.JointSpline.from_csv(shuffled, ur10, knots="chord")
    s = np.linspace(0, 1, 501)
    np.testing.assert_array_equal(a.q(s), b.q(s))
    np.testing.assert_array_equal(a.waypoints, wp)
    assert b.joint_names == ur10.joint_names
    # chord knots: the cumulative joint-space distance of the waypoints, normalised
    step = np.sqrt(((wp[1:] - wp[:-1]) ** 2).sum(axis=1))
    np.testing.assert_allclose(a.knots, np.r_[0, np.cumsum(step)] / step.sum(), atol=1e-15)
    # the same reach-avoid set, and its controller drives the robot within its limits
    target = kr.Target(1.0, 0.0, 0.01)
    sets = [kr.reach_avoid_set(kr.Problem(ur10, p,
                                          joint_velocity_limits=None), target, eps=0.01) for p in (a, b)]
    np.testing.assert_array_equal(sets[0].upper(s), sets[1].upper(s))
    np.testing.assert_array_equal(sets[0].lower(s), sets[1].lower(s))
    ras = sets[0]
    x0 = (0.0, 0.5 * float(ras.upper(np.array([0.0]))[0]))
    run = kr.simulate(ras.problem, ras.controller(), x0, target, rtol=1e-8, atol=1e-10)
    assert run.reached and run.max_torque_violation() <= 1e-6
    np.testing.assert_allclose(run.q, a.q(run.s), atol=1e-12)


def test_csv_without_header_is_in_robot_order_and_arrays_too(tmp_path, ur10, ur10_waypoints):
    _, wp = ur10_waypoints
    plain = tmp_path / "plain.csv"
    plain.write_text("# planner output\n" + "\n".join(
        " ; ".join(repr(float(v)) for v in row) for row in wp) + "\n\n")
    npy = tmp_path / "wp.npy"
    np.save(npy, wp)
    ref = kr.JointSpline(wp, knots="chord")
    s = np.linspace(0, 1, 101)
    for p in (kr.JointSpline.from_csv(plain, ur10, knots="chord"),
              kr.JointSpline.from_array(npy, ur10, knots="chord"),
              kr.JointSpline.from_array(wp, ur10, knots="chord")):
        np.testing.assert_array_equal(p.q(s), ref.q(s))
        assert p.joint_names == ur10.joint_names
    with open(plain) as fh:  # an open file works as well
        np.testing.assert_array_equal(kr.JointSpline.from_csv(fh, ur10).waypoints, wp)


@pytest.mark.parametrize("text, match", [
    ("a,b\n1,2\n3,4\n", r"missing \['shoulder_pan_joint'.*unknown \['a', 'b'\]"),
    ("shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint\n"
     "1,2,3,4,5\n1,2,3,4,6\n", r"missing \['wrist_3_joint'\], unknown \[\]"),
    ("1,2,3,4,5,6\n1,2,nan,4,5,6\n", "line 2, column 3 .* not finite"),
    ("1,2,3,4,5,6\n1,2,x3,4,5,6\n", "line 2, column 3 .* not a number: 'x3'"),
    ("1,2,3,4,5,6\n1,2,3,4,5\n", "line 2 .* has 5 columns, expected 6"),
    ("1,2,3,4,5,6\n", "1 waypoint rows, a path needs at least 2"),
    ("1,2,3\n4,5,6\n", "has 3 columns but robot 'ur10' has 6 joints"),
    ("", "holds no waypoints"),
])
def test_bad_csv_files_name_the_field_and_the_problem(tmp_path, ur10, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(kr.InvalidInputError, match=match) as info:
        kr.JointSpline.from_csv(f, ur10)
    assert info.value.field == "path.waypoints_file"
    assert str(info.value).startswith("path.waypoints_file: ")


def test_missing_csv_and_bad_arrays(tmp_path, ur10):
    with pytest.raises(kr.InvalidInputError, match="path.waypoints_file: cannot read"):
        kr.JointSpline.from_csv(tmp_path / "nope.csv", ur10)
    with pytest.raises(kr.InvalidInputError, match="path.waypoints_file: cannot read"):
        kr.JointSpline.from_array(tmp_path / "nope.npy", ur10)
    with pytest.raises(kr.InvalidInputError, match="row 1, column 0 is not finite"):
        kr.JointSpline.from_array([[0.0] * 6, [np.inf] + [0.0] * 5], ur10)
    with pytest.raises(kr.InvalidInputError, match="4 columns but robot 'ur10' has 6"):
        kr.JointSpline.from_array(np.zeros((3, 4)), ur10)


# ----------------------------------------------------------------- adapters
def _waypoints(m=6, nv=2, seed=3):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform(0.1, 0.4, size=(m, nv)) * [1, -1][:nv], axis=0) + [0.3, 0.2][:nv]


def test_scipy_cubic_spline_on_a_user_domain_is_the_same_path():
    x = np.array([2.0, 2.7, 3.1, 4.4, 5.0, 6.0])  # a user parameter, e.g. seconds
    wp = _waypoints()
    cs = CubicSpline(x, wp)
    path = kr.path_from(cs)
    a, b = 2.0, 6.0
    assert path.domain == (a, b) and path.scale == b - a
    ref = kr.JointSpline(wp, knots=(x - a) / (b - a))
    s = np.linspace(-0.01, 1.01, 301)
    for f in ("q", "dq", "ddq"):
        np.testing.assert_allclose(getattr(path, f)(s), getattr(ref, f)(s), rtol=1e-12,
                                   atol=1e-12, err_msg=f)
    np.testing.assert_allclose(path.breakpoints(), ref.breakpoints(), atol=1e-15)
    # the same set on the same robot
    robot = kr.robots.planar2r()
    target = kr.Target(0.8, 0.2, 0.6)
    sets = [kr.reach_avoid_set(kr.Problem(robot, p,
                                          joint_velocity_limits=None), target, eps=0.01) for p in (path, ref)]
    ss = np.linspace(0, 0.8, 41)
    np.testing.assert_allclose(sets[0].upper(ss), sets[1].upper(ss), rtol=1e-8)
    # user units: x = a + scale s, xdot = scale sdot; then dq/dt = cs'(x) xdot
    problem = kr.Problem(robot, path, joint_velocity_limits=None)
    run = kr.simulate(problem, sets[0].controller(), (0.0, 0.3), target, rtol=1e-8, atol=1e-10)
    assert run.reached
    xs, xd = path.to_user(run.s, run.sd)
    np.testing.assert_allclose(run.q, cs(xs), atol=1e-12)
    np.testing.assert_allclose(run.dq, cs(xs, 1) * xd[:, None], rtol=1e-10, atol=1e-12)
    back = path.from_user(xs, xd)
    np.testing.assert_allclose(back[0], run.s, atol=1e-14)
    np.testing.assert_allclose(back[1], run.sd, rtol=1e-14)


def test_sub_domain_and_bad_domains():
    x = np.linspace(0, 5, 6)
    cs = CubicSpline(x, _waypoints())
    sub = kr.path_from(cs, domain=(1.0, 3.0))
    np.testing.assert_allclose(sub.q([0.0, 0.5, 1.0]), cs([1.0, 2.0, 3.0]), atol=1e-14)
    np.testing.assert_allclose(sub.breakpoints(), [0.5])
    for dom in ((3.0, 1.0), (-1.0, 2.0), (0.0, np.nan)):
        with pytest.raises(kr.InvalidInputError, match="path.domain"):
            kr.path_from(cs, domain=dom)


def test_bspline_and_toppra_paths():
    import toppra
    from toppra.interpolator import AbstractGeometricPath

    x = np.linspace(0, 2, 6)
    wp = _waypoints()
    b5 = make_interp_spline(x, wp, k=5)
    p = kr.path_from(b5)
    s = np.linspace(0, 1, 57)
    np.testing.assert_allclose(p.ddq(s), 4.0 * b5(2 * s, 2), rtol=1e-12, atol=1e-12)
    ts = toppra.SplineInterpolator(x, wp)
    pt = kr.path_from(ts)
    np.testing.assert_allclose(pt.q(s), CubicSpline(x, wp)(2 * s), atol=1e-14)
    assert pt.breakpoints().size == 4

    class Arc(AbstractGeometricPath):  # a user's own toppra path: q = (cos x, sin x)
        dof = 2
        path_interval = np.array([0.5, 1.5])

        def __call__(self, xs, order=0):
            xs = np.asarray(xs, dtype=float)
            base = [np.c_[np.cos(xs), np.sin(xs)], np.c_[-np.sin(xs), np.cos(xs)]]
            return base[order % 2] * (-1 if order == 2 else 1)

    pa = kr.path_from(Arc())
    xs = 0.5 + s
    np.testing.assert_allclose(pa.ddq(s), -np.c_[np.cos(xs), np.sin(xs)], atol=1e-14)
    assert pa.domain == (0.5, 1.5) and pa.breakpoints().size == 0


@pytest.mark.parametrize("make, match", [
    (lambda x, y: PchipInterpolator(x, y), "ddq of column .* jumps"),
    (lambda x, y: Akima1DInterpolator(x, y), "ddq of column .* jumps"),
    (lambda x, y: make_interp_spline(x, y, k=1), "degree 1.* only C0"),
    (lambda x, y: make_interp_spline(x, y, k=2), "degree 2.* only C1"),
])
def test_paths_that_are_not_c2_are_refused(make, match):
    x = np.linspace(0, 1, 7)
    y = np.random.default_rng(5).normal(size=(7, 2))
    with pytest.raises(kr.InvalidInputError, match=match) as info:
        kr.path_from(make(x, y))
    assert info.value.field == "path"


def test_a_bspline_with_a_double_knot_is_refused():
    from scipy.interpolate import BSpline

    t = np.r_[[0.0] * 4, 0.5, 0.5, [1.0] * 4]
    spl = BSpline(t, np.random.default_rng(1).normal(size=(6, 2)), 3)
    with pytest.raises(kr.InvalidInputError, match="only C1 at its knot x = 0.5"):
        kr.path_from(spl)


def test_callables_with_domain_and_checked_derivatives():
    w = 1.3

    def q(x):
        return np.c_[np.sin(w * x), x * x]

    def dq(x):
        return np.c_[w * np.cos(w * x), 2 * x]

    def ddq(x):
        return np.c_[-w * w * np.sin(w * x), 2 + 0 * x]

    p = kr.path_from((q, dq, ddq), domain=(1.0, 3.0))
    s = np.linspace(0, 1, 11)
    np.testing.assert_allclose(p.dq(s), 2.0 * dq(1 + 2 * s), rtol=1e-14)
    # outside [a, b] the callables are continued by their Taylor polynomial (C2 at a)
    h = -0.004
    q0, d0, dd0 = q(np.array([1.0]))[0], dq(np.array([1.0]))[0], ddq(np.array([1.0]))[0]
    np.testing.assert_allclose(p.q([h])[0], q0 + 2 * h * d0 + 0.5 * (2 * h) ** 2 * dd0, atol=1e-15)
    np.testing.assert_allclose(p.ddq([h])[0], 4 * dd0, atol=1e-15)
    with pytest.raises(kr.InvalidInputError, match="path.domain: three callables"):
        kr.path_from((q, dq, ddq))
    with pytest.raises(kr.InvalidInputError, match="path: ddq of callables does not match"):
        kr.path_from((q, dq, dq), domain=(1.0, 3.0))
    with pytest.raises(kr.InvalidInputError, match="path: cannot make a path from str"):
        kr.path_from("spline.csv")


# ----------------------------------------------------------------- the Path protocol
class UserLine(kr.Path):
    """A user's path through the public protocol only: evaluate (and nv)."""

    def __init__(self, a, b):
        self.a, self.b = np.asarray(a, float), np.asarray(b, float)
        self.nv = self.a.size

    def evaluate(self, s):
        n = s.shape[0]
        d = np.broadcast_to(self.b - self.a, (n, self.nv))
        return self.a + s[:, None] * (self.b - self.a), d.copy(), np.zeros((n, self.nv))


def test_user_path_through_evaluate_gives_the_joint_line_set():
    robot = kr.robots.planar2r()
    a, b = (0.3, 0.2), (1.4, -0.9)
    target = kr.Target(0.9, 0.3, 0.9)
    mine = kr.reach_avoid_set(kr.Problem(robot, UserLine(a, b), joint_velocity_limits=None), target, eps=0.01)
    ref = kr.reach_avoid_set(kr.Problem(robot, kr.JointLine(a, b),
                                        joint_velocity_limits=None), target, eps=0.01)
    s = np.linspace(0, 0.9, 31)
    np.testing.assert_allclose(mine.upper(s), ref.upper(s), rtol=1e-9)
    np.testing.assert_allclose(UserLine(a, b).q([0.5]), [[0.85, -0.35]])

    class NoEvaluate(kr.Path):
        nv = 1

    with pytest.raises(TypeError, match="evaluate"):
        NoEvaluate()
