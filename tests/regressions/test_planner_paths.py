"""Planner-like splines with near-stops (issue #10, item 6): where ‖q'‖ nearly vanishes,
M_i = M(q) q' are all tiny and some M_i crosses zero, so D_i and A_i sweep decades
within 1e-8 of s and C_u has dips narrower than the boundary table (cases
ur10-mode-probe-at-a-near-stop, ur10-near-stops, ur10-dips-at-zeros-of-inertia,
xarm7-stub-dip, panda-start-below-the-left-limit in cases.py). A slower stress corpus
is benchmarks/stress_planner_paths.py.
"""

from __future__ import annotations

from pathlib import Path as FsPath

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline
from scipy.optimize import brentq

import kinoreach as kr
from helpers import BOUNDARY_INSET
from kinoreach.flow import backward as flow
from kinoreach.flow.extreme import ExtremeTrajectory
from kinoreach.reachavoid.algorithm2 import _start_off_boundary
from kinoreach.tolerances import LEFT_LIMIT_STEP

UR10_CSV = FsPath(__file__).resolve().parents[2] / "examples" / "ur10_50_waypoints.csv"
XARM7_CSV = FsPath(__file__).parents[1] / "data" / "xarm7_stub_23_waypoints.csv"
TARGET = kr.Target(1.0, 0.0, 0.01)

needs_csv = pytest.mark.skipif(not UR10_CSV.exists(), reason="the UR10 path copy is missing")


class QuinticSpline(kr.Path):
    """A quintic B-spline through waypoints (scipy make_interp_spline, k = 5)."""

    def __init__(self, waypoints: np.ndarray) -> None:
        wp = np.asarray(waypoints, dtype=float)
        self.nv = wp.shape[1]
        self._b = make_interp_spline(np.linspace(0.0, 1.0, wp.shape[0]), wp, k=5, axis=0)
        self._d1, self._d2 = self._b.derivative(1), self._b.derivative(2)
        t = self._b.t
        self._bp = np.unique(t[(t > 0.0) & (t < 1.0)])

    def breakpoints(self) -> np.ndarray:
        return self._bp.copy()

    def _q(self, s):
        return self._b(s)

    def _dq(self, s):
        return self._d1(s)

    def _ddq(self, s):
        return self._d2(s)


def load(csv: FsPath) -> np.ndarray:
    return np.loadtxt(csv, delimiter=",", skiprows=1)


@pytest.fixture(scope="module")
def ur10_problem():
    return kr.Problem(kr.robots.load("ur10"), kr.JointSpline(load(UR10_CSV)), joint_velocity_limits=None)


@pytest.fixture(scope="module")
def ur10_zeros(ur10_problem):
    return zero_inertia_points(ur10_problem)


@pytest.fixture(scope="module")
def ur10_sets(ur10_problem):
    """R_eps of the UR10 path by eps, computed once for the module."""
    cache: dict[float, kr.ReachAvoidSet] = {}

    def get(eps: float) -> kr.ReachAvoidSet:
        if eps not in cache:
            cache[eps] = kr.reach_avoid_set(ur10_problem, TARGET, eps)
        return cache[eps]
    return get


def zero_inertia_points(problem: kr.Problem, n: int = 20001) -> np.ndarray:
    """Sign changes of every M_m on a fine grid, refined by Brent's method: found
    independently of the library's tables and integrator steps."""
    s = np.linspace(0.0, 1.0, n)
    M = problem.sample(s).M
    k, m = np.nonzero(M[:-1] * M[1:] < 0.0)
    return np.array([brentq(lambda x, j=j: problem.xset.sample_point(x).M[0, j], s[i], s[i + 1],
                            xtol=1e-15) for i, j in zip(k, m)])


def assert_trajectories_inside(problem: kr.Problem, ras: kr.ReachAvoidSet,
                               extra: np.ndarray) -> None:
    """Every integrated piece of Z_u and Z_l lies in X at the zero-inertia points
    ``extra`` it spans and on a dense grid (a dip stepped over would show here)."""
    for side in ("upper", "lower"):
        for p in ras.pieces(side):
            if not isinstance(p, ExtremeTrajectory) or p.s_hi - p.s_lo < 1e-12:
                continue
            s = np.concatenate([np.linspace(p.s_lo, p.s_hi, 401),
                                extra[(extra > p.s_lo) & (extra < p.s_hi)]])
            y = p.sd(s) ** 2
            up, lo = problem.boundary_sq("upper", s), problem.boundary_sq("lower", s)
            assert np.all(y <= up * (1 + 1e-8) + 1e-12), \
                f"{side} piece above C_u at s = {s[np.argmax(y - up)]:.12f}"
            assert np.all(y >= lo - 1e-8 * np.maximum(up, 1.0))


@needs_csv
def test_mode_probe_does_not_jump_over_the_active_joint(ur10_problem):
    # the start of Algorithm 2's trajectory at eps = 1e-3, on the zero inertia of joint 0
    s, y = 0.8249479274550449, 0.6045720630354317
    D, _ = ur10_problem.xset.accel_candidates_point(s, y)
    assert int(np.argmax(D)) == 1 and D[1] - sorted(D)[-2] > 1e5  # no tie: joint 1 leads
    kD, _ = flow._mode(ur10_problem, 0.0, s, y)
    assert kD == 1  # a fixed 1e-8 probe finds joint 0 (D_0 = -2.7e13 here)


@needs_csv
@pytest.mark.parametrize("eps", [1e-3, 1e-4])
def test_ur10_csv_solves(ur10_problem, ur10_sets, eps):
    ras = ur10_sets(eps)
    assert ras.s_min == 0.0
    zeros = zero_inertia_points(ur10_problem)
    assert zeros.size > 10  # the near-stops are there
    assert_trajectories_inside(ur10_problem, ras, zeros)
    # the eps offset of Algorithm 2 at the first stall point: Z_u starts eps below C_u
    s_star = 0.8249479274550449
    if eps == 1e-3:
        piece = next(p for p in ras.pieces("upper") if isinstance(p, ExtremeTrajectory)
                     and abs(p.s_hi - s_star) < 1e-9)
        c_up = float(np.sqrt(ur10_problem.boundary_sq("upper", [piece.s_hi])[0]))
        assert piece.sd_start == pytest.approx(c_up - eps, abs=1e-12)


@needs_csv
def test_ur10_csv_closed_loop_through_the_last_near_stop(ur10_problem, ur10_sets):
    """States before the near-stop at s ≈ 0.9885 reach the target in closed loop
    within the torque limits (an integrator that steps into the dip there stalls)."""
    ras = ur10_sets(1e-4)
    ctrl = ras.controller()
    for s0, frac in ((0.9882, 0.0), (0.9882, 1.0)):
        up, lo = ras.upper([s0])[0], ras.lower([s0])[0]
        sd0 = min(max(lo + frac * (up - lo), lo + BOUNDARY_INSET * up), up * (1 - BOUNDARY_INSET))
        tr = kr.simulate(ur10_problem, ctrl, [s0, sd0], TARGET)
        assert tr.reached, (s0, sd0, tr.status)
        assert tr.max_torque_violation() <= 1e-6 * np.abs(tr.tau_max).max()


@needs_csv
def test_ur10_csv_no_boundary_stretch_where_s_is_positive(ur10_problem, ur10_sets):
    from kinoreach.reachavoid import condition_s
    ras = ur10_sets(1e-3)
    for iv in ras.intervals["upper"]:
        if iv.kind == "in" and iv.s_lo < 0.8634 < iv.s_hi:  # the stretch of the dip
            s = np.linspace(iv.s_lo, iv.s_hi, 20002)[1:-1]
            S = condition_s(ur10_problem, "upper", s)
            assert np.all(S <= 1e-9 * np.maximum(np.abs(S), 1.0).max()), \
                f"S > 0 inside I_in [{iv.s_lo:.10f}, {iv.s_hi:.10f}]"


@needs_csv
@pytest.mark.parametrize("eps", [1e-6])
def test_ur10_quintic_bspline_solves(eps):
    problem = kr.Problem(kr.robots.load("ur10"), QuinticSpline(load(UR10_CSV)), joint_velocity_limits=None)
    ras = kr.reach_avoid_set(problem, TARGET, eps)
    assert ras.s_min == 0.0
    assert_trajectories_inside(problem, ras, zero_inertia_points(problem))


def test_xarm7_stub_path_does_not_step_over_a_dip():
    """A random planner walk (benchmarks/stress_planner_paths.py, path 3) with
    near-duplicate waypoints: the backward trajectory from s = 1 must not pass over the
    C_u dip at the zero inertia of joint 0 near s = 0.2457 between steps (switching to
    joint 0 above C_u there finds D_0 = +1e9 > A, and the integrator stalls)."""
    problem = kr.Problem(kr.robots.load("xarm7"), kr.JointSpline(load(XARM7_CSV)), joint_velocity_limits=None)
    ras = kr.reach_avoid_set(problem, TARGET, 1e-2)
    zeros = zero_inertia_points(problem)
    near = zeros[np.abs(zeros - 0.2457) < 1e-3]
    assert near.size >= 1
    assert_trajectories_inside(problem, ras, zeros)
    # Z_u ends on V^u right of that dip (Algorithm 2 takes over there), not beyond it
    first = ras.pieces("upper")[0]
    assert isinstance(first, ExtremeTrajectory) and first.end == "upper"


@needs_csv
def test_ur10_csv_set_inside_toppra_controllable_set(ur10_problem, ur10_sets, ur10_zeros):
    """Z_u lies inside toppra's controllable set (an independent grid method) except
    within two grid cells of a zero-inertia point: there C_u dips over less than a cell
    and toppra's collocation is off by O(1) (at s = 0.825 its sd_max is 1.03, 1.96, 4.63
    for N = 16000, 32000, 64000; C_u = 4.63). Elsewhere toppra's O(h) error is removed
    by Richardson extrapolation, with twice the N-to-2N change as its remaining error."""
    from oracle.toppra_oracle import controllable_sets
    ras = ur10_sets(1e-3)
    n = 16000
    g, _, hi1 = controllable_sets(ur10_problem, n, TARGET.s, TARGET.sd_min, TARGET.sd_max)
    _, _, hi2 = controllable_sets(ur10_problem, 2 * n, TARGET.s, TARGET.sd_min, TARGET.sd_max)
    ext, err = 2 * hi2[::2] ** 2 - hi1 ** 2, np.abs(hi2[::2] ** 2 - hi1 ** 2)
    h = g[1] - g[0]
    near = np.min(np.abs(g[:, None] - ur10_zeros[None, :]), axis=1) < 2 * h
    m = (g < TARGET.s) & (g >= ras.s_min) & ~near
    assert m.sum() > 0.9 * n
    margin = ext[m] - ras.upper(g[m]) ** 2 + 2 * err[m] + 1e-6
    assert np.all(margin >= 0), \
        f"Z_u above toppra's set at s = {g[m][np.argmin(margin)]:.6f}: {margin.min():.3g}"
    lo_ok = ras.lower(g[m]) ** 2 >= 0.0  # toppra's lower set is 0 on this path
    assert lo_ok.all()


@needs_csv
def test_ur10_csv_closed_loops_cross_the_dip_at_the_zero_inertia_point(ur10_problem):
    """Closed loops from states at rest (on C_l = 0, like (0.573, 0)) and sampled states
    left of the dip at s* = 0.8633049809 reach a target just right of it (with Z_u on C_u
    down into the dip they leave X through the top)."""
    target = kr.Target(0.8665, 0.0, 0.01)
    ras = kr.reach_avoid_set(ur10_problem, target, 1e-3)
    ctrl = ras.controller()
    rng = np.random.default_rng(5)
    states = [(0.84, 0.0), (0.86, 0.0), (0.86, 1.0)] + \
        [(float(rng.uniform(0.85, 0.866)), float(rng.uniform())) for _ in range(2)]
    for s0, frac in states:
        up, lo = ras.upper([s0])[0], ras.lower([s0])[0]
        sd0 = min(max(lo + frac * (up - lo), lo + BOUNDARY_INSET * up), up * (1 - BOUNDARY_INSET))
        tr = kr.simulate(ur10_problem, ctrl, [s0, sd0], target)
        assert tr.reached, (s0, sd0, tr.status, tr.s[-1])
        assert tr.max_torque_violation() <= 1e-6 * np.abs(tr.tau_max).max()


def test_panda_chord_knots_algorithm_2_starts_below_the_left_limit():
    """A chord-knot spline (benchmarks/stress_planner_paths.py, path 22) with knots
    4.7e-7 apart: C_u rises by 1.4e-3 within 1e-13 right of the knot
    s_k = 0.16764680717663505, more than ε = 1e-4, so a start at C_u(s_k + 1e-14) − ε is
    above C_u just left of s_k and T_b makes no progress from it. A start of line 21
    inside that rise takes the left limit of C_u; at the knot itself C_u's value from
    the left. (That this knot piece is an I_out, and what the set does there, is in
    tests/regressions/test_knots.py.)"""
    wp = np.loadtxt(FsPath(__file__).parents[1] / "data" / "panda_chord_31_waypoints.csv",
                    delimiter=",", skiprows=1)
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    problem = kr.Problem(kr.robots.load("panda", full=True), kr.JointSpline(wp, s=d / d[-1]),
                         joint_velocity_limits=None)
    knot = 0.16764680717663505
    left, at = np.sqrt(problem.boundary_sq("upper", [knot - 1e-12, knot + 1e-13]))
    assert at - left > 2e-4  # the step is larger than eps
    eps = 1e-4
    q = knot + 5e-13
    sd, delta = _start_off_boundary(problem, "upper", q, eps)
    c_q, c_left = np.sqrt(problem.boundary_sq("upper", [q, q - LEFT_LIMIT_STEP]))
    assert delta == eps and c_q - c_left > 1e-6
    assert sd == pytest.approx(c_left - eps, abs=1e-15)
    traj = flow.integrate_backward(problem, q, sd, 0.0, 0.0)
    assert traj.s_lo < knot - 1e-6  # progress
    sd, _ = _start_off_boundary(problem, "upper", knot, eps)
    assert sd == pytest.approx(left - eps, abs=1e-9)
    ras = kr.reach_avoid_set(problem, kr.Target(0.3838331873382636, 0.14582846599888483,
                                                      0.38441147836674444), eps)
    assert ras.s_min == 0.0
    assert_trajectories_inside(problem, ras, zero_inertia_points(problem))
