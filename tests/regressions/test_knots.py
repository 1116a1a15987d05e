"""Definition 5 split at the path's knots (docs/paper_map.md, Definition 5 and departure 17).

A cubic spline's knots are kinks of C_u: q''' jumps there, so the slopes of M, C, g and
of C_u do, and S of condition (21) jumps. Definition 5 is split at the knots, S taken
with the one-sided slopes on each side. Checked against values computed independently:
RNEA (no dynamics cache) and one-sided differences of C_u inside each spline piece
(cases xarm7-one-sided-slopes-at-knots, labels-at-knots, xarm7-i_in-between-close-knots,
panda-i_out-on-a-short-spline-piece in cases.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kinoreach as kr
from kinoreach.model.dynamics import project
from kinoreach.reachavoid import BoundaryStretch
from kinoreach.xset.candidates import accel_bound

DATA = Path(__file__).resolve().parents[1] / "data"
TARGET = kr.Target(s=1.0, sd_min=0.0, sd_max=0.042347471959082554)
EPS = 1e-4
#: two I_in runs between close knots, which Definition 5 decided across the knots labels
#: I_out (Algorithm 2 then follows them as offset stretches C_u − δ, departure 17)
FORMER_OFFSETS = ((0.38737245242751644, 0.3874283420921902),
                  (0.5714325404852880, 0.571432662362664))


def _c_upper(problem: kr.Problem, s) -> np.ndarray:
    """C_u from RNEA, not from the dynamics cache."""
    smp = project(problem.model, problem.data, problem.path, np.asarray(s, dtype=float))
    return np.sqrt(np.maximum(problem.xset.candidates.bounds_sq(smp)[1], 0.0))


def _one_sided(problem: kr.Problem, s: float, h: float) -> tuple[float, float]:
    """(C_u(s), its one-sided slope) by a second-order difference with step h (< 0:
    from the left), from RNEA."""
    c = _c_upper(problem, [s, s + h, s + 2 * h])
    return float(c[0]), float((-3 * c[0] + 4 * c[1] - c[2]) / (2 * h))


def _s_independent(problem: kr.Problem, s: float, h: float) -> float:
    """S = D(s, C_u) − C_u C_u' (condition (21) on V^u) with the slope from the side of h."""
    c, m = _one_sided(problem, s, h)
    smp = project(problem.model, problem.data, problem.path, np.array([s]))
    D = accel_bound(problem.rows.sample(smp), np.array([c]), problem.rows, "D")[0]
    return float(D - m * c)


@pytest.fixture(scope="module")
def sawtooth():
    """The stress corpus's xArm7 chord-knot path 4 (tests/regressions/test_offset_stretch.py)."""
    wp = np.loadtxt(DATA / "xarm7_sawtooth_30_waypoints.csv", delimiter=",", skiprows=1)
    path = kr.JointSpline(wp, knots="chord")
    problem = kr.Problem(kr.robots.load("xarm7"), path, joint_velocity_limits=None)
    return problem, path.knots, kr.reach_avoid_set(problem, TARGET, EPS)


@pytest.fixture(scope="module")
def panda22():
    """The stress corpus's panda chord-knot path 22 (tests/regressions/test_planner_paths.py)."""
    wp = np.loadtxt(DATA / "panda_chord_31_waypoints.csv", delimiter=",", skiprows=1)
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    path = kr.JointSpline(wp, s=d / d[-1])
    problem = kr.Problem(kr.robots.load("panda", full=True), path, joint_velocity_limits=None)
    target = kr.Target(0.3838331873382636, 0.14582846599888483, 0.38441147836674444)
    return problem, path.knots, target, kr.reach_avoid_set(problem, target, EPS)


def test_one_sided_slopes_at_knots_are_those_of_each_spline_piece(sawtooth):
    """boundary_slope(…, "left") at a knot is the slope of the piece left of it, not of
    the dynamics cache's panel right of the knot."""
    problem, knots, _ = sawtooth
    kinked = 0
    for i in range(1, knots.size - 1):
        b = float(knots[i])
        for direction, gap in (("left", b - knots[i - 1]), ("right", knots[i + 1] - b)):
            h = min(1e-8, gap / 100) * (-1 if direction == "left" else 1)
            _, fd = _one_sided(problem, b, h)
            m = float(problem.boundary_slope("upper", [b], direction)[0])
            assert abs(m - fd) <= 2e-3 * (1 + abs(fd)), (b, direction, m, fd)
        left, right = problem.boundary_slope("upper", [b, b], "left")[0], \
            problem.boundary_slope("upper", [b], "right")[0]
        kinked += bool(abs(left - right) > 0.1 * (1 + abs(right)))
    assert kinked >= 20  # C_u has a kink at most of the 28 knots


def _labels_at_knots(problem: kr.Problem, knots: np.ndarray, intervals) -> int:
    """Check the kind of the intervals either side of every knot inside them against
    the sign of S computed from each side; returns how many sides were checked."""
    lo, hi = intervals[0].s_lo, intervals[-1].s_hi
    checked, wrong, inner = 0, [], []
    for i in range(1, knots.size - 1):
        b = float(knots[i])
        if not lo < b < hi:
            continue
        inner.append(b)
        for direction, gap in (("left", b - knots[i - 1]), ("right", knots[i + 1] - b)):
            h = min(1e-9, gap / 1000) * (-1 if direction == "left" else 1)
            S = _s_independent(problem, b, h)
            S_check = _s_independent(problem, b, h / 4)
            if abs(S) < 1e-6 * (1 + abs(S_check)) or abs(S - S_check) > 1e-3 * (1 + abs(S)):
                continue  # S ~ 0 or the difference not converged: no sign to test
            side = [iv for iv in intervals if (iv.s_lo < b <= iv.s_hi if direction == "left"
                                               else iv.s_lo <= b < iv.s_hi)]
            assert len(side) == 1
            if side[0].kind != ("out" if S > 0 else "in"):
                wrong.append((b, direction, S, side[0]))
            checked += 1
    assert not wrong
    ends = {iv.s_hi for iv in intervals}
    assert all(b in ends for b in inner)  # each knot ends an interval
    return checked


def test_labels_at_knots_follow_the_sign_of_S_on_each_side(sawtooth, panda22):
    problem, knots, ras = sawtooth
    assert _labels_at_knots(problem, knots, ras.upper_sweep.intervals) >= 40
    problem, knots, _, ras = panda22
    assert _labels_at_knots(problem, knots, ras.upper_sweep.intervals) >= 10


def test_z_u_follows_v_between_close_knots(sawtooth):
    """The two I_in runs between knots 6.3e-5 and 6.9e-7 apart: Z_u = C_u there, not
    an offset stretch δ below it."""
    problem, _, ras = sawtooth
    assert len(ras.upper_sweep.pieces) < 100
    assert not [p for p in ras.upper_sweep.pieces if isinstance(p, BoundaryStretch) and p.offset]
    for lo, hi in FORMER_OFFSETS:
        s = np.linspace(lo, hi, 101)[1:-1]
        np.testing.assert_allclose(ras.upper(s), np.sqrt(problem.boundary_sq("upper", s)),
                                   rtol=0, atol=1e-12)


def test_full_deceleration_from_v_stays_in_x_between_close_knots(sawtooth):
    """From states on C_u there, ṡ² under u = D (λ = 0, the controller on Z_u) stays
    below C_u² up to the stretch's end: DOP853 at rtol 1e-12 on D and C_u from RNEA."""
    problem, _, _ = sawtooth
    worst = -np.inf
    for lo, hi in FORMER_OFFSETS:
        for s0 in np.linspace(lo, hi, 21)[:-1]:
            def rhs(x, y):
                smp = project(problem.model, problem.data, problem.path, np.array([x]))
                sd = np.sqrt(np.maximum(y, 0.0))
                return [2.0 * accel_bound(problem.rows.sample(smp), sd, problem.rows, "D")[0]]

            sol = solve_ivp(rhs, (s0, hi), [_c_upper(problem, [s0])[0] ** 2], method="DOP853",
                            rtol=1e-12, atol=1e-15, dense_output=True)
            x = np.linspace(s0, sol.t[-1], 200)
            c = _c_upper(problem, x)
            worst = max(worst, float(np.max((np.sqrt(np.maximum(sol.sol(x)[0], 0.0)) - c) / c)))
    assert worst <= 1e-10


def test_closed_loop_from_v_between_close_knots_reaches_the_target(sawtooth):
    problem, _, ras = sawtooth
    ctrl = ras.controller()
    for lo, hi in FORMER_OFFSETS:
        s0 = 0.5 * (lo + hi)
        c_u = float(np.sqrt(problem.boundary_sq("upper", [s0])[0]))
        lo_ = float(ras.lower([s0])[0])
        for sd0 in (c_u * (1 - 1e-9), c_u - 0.5 * EPS, 0.5 * (c_u + lo_)):
            assert ras.contains(s0, sd0)  # the first two lie above C_u − δ
            run = kr.simulate(problem, ctrl, [s0, sd0], TARGET)
            assert run.reached, (s0, sd0, run.status)
            c_l, c_up = problem.constraint_bounds(run.s)
            assert np.all(run.sd <= c_up * (1 + 1e-6))
            assert run.max_torque_violation() <= 1e-6 * np.abs(run.tau_max).max()


def test_an_i_out_on_a_short_spline_piece_is_found(panda22):
    """Panda path 22: on the spline piece [k1, k2] (4.7e-7 long) C_u rises by 6.6e-3
    within 4.7e-10 of k1 and then dives to 0.011 at k2, with S > 0 (I_out) on all but
    the first 3.9e-11 of it: Algorithm 2 steps off V^u at k2, Z_u passes below the
    dive, and closed loops from left of k1 reach the target."""
    problem, knots, target, ras = panda22
    k1 = 0.16764680717663505
    k2 = float(knots[np.searchsorted(knots, k1) + 1])
    assert k2 - k1 < 5e-7
    out = [iv for iv in ras.upper_sweep.intervals if iv.kind == "out" and iv.s_hi == k2]
    assert out and out[0].s_lo - k1 < 1e-10
    for f in (0.01, 0.5, 0.99):
        assert _s_independent(problem, k1 + f * (k2 - k1), 1e-12) > 0
    s = k1 + np.linspace(0.0, 1.0, 51) * (k2 - k1)
    assert np.all(ras.upper(s) <= np.sqrt(problem.boundary_sq("upper", s)) * (1 + 1e-12))
    assert float(ras.upper([k1 - 1e-6])[0]) < 0.02
    ctrl = ras.controller()
    for s0 in (k1 - 1e-6, 0.15):
        up, lo = float(ras.upper([s0])[0]), float(ras.lower([s0])[0])
        for sd0 in (up * (1 - 1e-4), 0.5 * (up + lo)):
            run = kr.simulate(problem, ctrl, [s0, sd0], target)
            assert run.reached, (s0, sd0, run.status, run.s[-1])
