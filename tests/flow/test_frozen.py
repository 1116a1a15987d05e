"""The exact integration of frozen-row segments (kinoreach.flow._exact, issue #13).

Oracles: the closed-form solution of the linear equation y' = a y + b(s) on a path
where a is constant and b a cosine (the planar 2R arm with its shoulder moving and the
elbow row frozen), exact antiderivatives of polynomials, and DOP853 at rtol 1e-13 on
the unfrozen right-hand side (max D_i / min A_i, RNEA-free of the frozen code) along
random splines.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import kinoreach as kr
from kinoreach.flow import _exact as frozen
from kinoreach.flow import backward as flow

#: the exact segments are the NumPy reference engine's: run it, not the compiled one
REFERENCE = flow.IntegrationOptions(engine="python")

TAU = 12.0  # the elbow's limit; the shoulder's is so large that the elbow row binds
Q_START, Q_END, ELBOW = 0.3, 1.5, 0.8


@pytest.fixture(scope="module")
def shoulder_line() -> kr.Problem:
    robot = kr.robots.planar2r(torque_limits=(1e4, TAU))
    return kr.Problem(robot, kr.JointLine([Q_START, ELBOW], [Q_END, ELBOW]), joint_velocity_limits=None)


def closed_form(problem: kr.Problem, lam: float, s0: float, y0: float):
    """y(s) of dy/ds = 2[(1 − λ) D_1 + λ A_1] for the elbow row: M_1 and C_1 are
    constant along the shoulder's line and g_1 = G cos(q_0(s) + q_1), so
    y' = a y + β0 + β1 cos(ωs + φ) with a = −2 C_1 / M_1."""
    M, C, g = problem.path_dynamics(np.array([0.0]))
    m1, c1 = M[0, 1], C[0, 1]
    w, ph = Q_END - Q_START, Q_START + ELBOW
    G = g[0, 1] / math.cos(ph)
    a = -2.0 * c1 / m1
    beta0 = 2.0 * ((1.0 - lam) * -TAU + lam * TAU) / m1  # D uses τ_min, A τ_max (M_1 > 0)
    beta1 = -2.0 * G / m1
    S = beta1 * w / (w * w + a * a)
    R = -a * beta1 / (w * w + a * a)

    def particular(s):
        return -beta0 / a + R * np.cos(w * s + ph) + S * np.sin(w * s + ph)

    K = (y0 - particular(s0)) / math.exp(a * s0)
    return lambda s: particular(s) + K * np.exp(a * s), G


@pytest.mark.parametrize("lam, y0", [(0.0, 1.0), (0.5, 2.0), (1.0, 0.5)])
def test_frozen_segment_is_the_closed_form(shoulder_line, lam, y0):
    exact, G = closed_form(shoulder_line, lam, 0.9, y0)
    s_chk = np.linspace(0.0, 1.0, 7)
    g1 = shoulder_line.path_dynamics(s_chk)[2][:, 1]
    assert g1 == pytest.approx(G * np.cos(Q_START + (Q_END - Q_START) * s_chk + ELBOW),
                               abs=1e-12)  # the setup is what closed_form assumes
    seg = frozen.integrate_frozen(shoulder_line, lam, (1, 1), 0.9, 0.0, y0, 1e-10)
    s_end = float(seg.t[-1])
    s = np.linspace(s_end, 0.9, 101)
    y = seg.sol(s)[0]
    assert np.abs(y - exact(s)).max() <= 1e-12 * np.abs(exact(s)).max()
    if lam == 1.0:  # accelerating backwards ṡ falls to 0: the exit on V^l (C_l = 0)
        assert seg.status == 1 and seg.t_events[1].size == 1
        assert s_end == pytest.approx(brentq(exact, s_end - 0.05, 0.9, xtol=1e-15), abs=1e-12)
    else:
        assert seg.status == 0 and s_end == 0.0


def test_dense_output_is_the_same_bits_for_few_points_and_many(shoulder_line):
    """ChebyshevOutput evaluates up to SCALAR_POINTS points by its scalar recurrence
    and more as arrays: the two give the same floats (sub-panel ends, their middles
    and points outside the span included), so how the points of a call are grouped
    changes nothing."""
    seg = frozen.integrate_frozen(shoulder_line, 0.5, (1, 1), 0.9, 0.0, 2.0, 1e-10)
    dense = seg.sol.interpolants[0]
    assert isinstance(dense, frozen.ChebyshevOutput) and dense.lo.size > 1
    rng = np.random.default_rng(3)
    s = np.concatenate([dense.lo, dense.mid, rng.uniform(dense.t_min, dense.t_max, 400),
                        [dense.t_min - 1e-3, dense.t_max + 1e-3]])
    assert s.size > frozen.SCALAR_POINTS
    many = dense(s)[0]
    few = np.concatenate([dense(s[i:i + 3])[0] for i in range(0, s.size, 3)])
    one = np.array([dense(float(x))[0] for x in s])
    assert np.array_equal(many.view(np.int64), few.view(np.int64))
    assert np.array_equal(many.view(np.int64), one.view(np.int64))


def test_antiderivative_matrix_is_exact_for_polynomials():
    x, q, tinv = frozen._chebyshev(frozen.CHEB_POINTS)
    for k in range(frozen.CHEB_POINTS - 1):  # ∫_1^x t^k dt
        assert q @ x**k == pytest.approx((x ** (k + 1) - 1.0) / (k + 1), abs=1e-14)
    coef = tinv @ np.cos(3.0 * np.arccos(x))  # T_3 at the points: one coefficient
    assert coef == pytest.approx(np.eye(frozen.CHEB_POINTS)[3], abs=1e-14)


def reference(problem: kr.Problem, lam: float, s0: float, y0: float):
    """DOP853 at rtol 1e-13 on dy/ds = 2u with u from max D_i / min A_i at each point
    (no frozen rows), stopped where y leaves [C_l², C_u²]."""
    rhs = flow._segment(problem, lam, None)[0]

    def up(s, y):
        return y[0] - problem.xset.boundary_sq_point("upper", s)

    def lo(s, y):
        return y[0] - problem.xset.boundary_sq_point("lower", s)

    up.terminal = lo.terminal = True
    up.direction, lo.direction = 1.0, -1.0
    return solve_ivp(rhs, (s0, 0.0), [y0], method="DOP853", rtol=1e-13, atol=1e-13,
                     events=(up, lo), dense_output=True)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), lam=st.sampled_from([0.0, 0.5, 1.0]),
       frac=st.floats(0.05, 0.9), limits=st.sampled_from(["torque", "all"]))
def test_backward_trajectories_match_dop853(seed, lam, frac, limits):
    """integrate_backward (frozen rows, exact per panel) against the unfrozen DOP853
    reference on random 6-waypoint UR5 splines, with torque limits alone or with
    joint acceleration (frozen rows that are accelerations), velocity and kinetic
    energy limits too: the same trajectory to 1e-8 of the velocity scale, the same
    end, at the same s to 1e-7."""
    rng = np.random.default_rng(seed)
    q0 = np.array([np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3])
    wp = q0 + np.cumsum(rng.normal(0.0, 0.25, (6, 6)), axis=0)
    extra = {} if limits == "torque" else dict(
        joint_acceleration_limits=np.full(6, 8.0), joint_velocity_limits="robot",
        extra_limits=(kr.KineticEnergyLimit(40.0),))
    problem = kr.Problem(kr.robots.ur5(), kr.JointSpline(wp), check_position_limits=False,
                         **extra)
    assert frozen.applies(problem)
    s0 = 0.95
    y0 = frac * float(problem.boundary_sq("upper", [s0])[0])
    calls = []

    def spy(*args):
        seg = real(*args)
        calls.append(seg)
        return seg

    real = frozen.integrate_frozen
    frozen.integrate_frozen = spy
    try:
        tr = flow.integrate_backward(problem, s0, math.sqrt(y0), lam,
                                     options=REFERENCE)  # this file tests the reference
    finally:
        frozen.integrate_frozen = real
    ref = reference(problem, lam, s0, y0)
    ref_end = float(ref.t[-1])
    assert calls and any(c.t.size > 1 for c in calls)  # the exact integration ran
    assert tr.s_end == pytest.approx(ref_end, abs=1e-7)
    s = np.linspace(max(tr.s_end, ref_end), s0, 201)
    scale = max(y0, 1.0)
    assert np.abs(tr.sd(s) ** 2 - ref.sol(s)[0]).max() <= 1e-8 * scale


def _panda_walk(seed: int, n: int, **limits) -> kr.Problem:
    """A random-walk Panda spline (the review's generator, kept here verbatim)."""
    rng = np.random.default_rng(seed)
    robot = kr.robots.load("panda", full=True)
    q0 = rng.uniform(-1.5, 1.5, robot.nv)
    wp = q0 + np.cumsum(rng.normal(0.0, 0.3, (n, robot.nv)), axis=0)
    return kr.Problem(robot, kr.JointSpline(wp), check_position_limits=False, **limits)


def test_exit_on_a_small_upper_boundary_is_not_late():
    """With a kinetic-energy cap of 1e-4 J C_u² is ~4e-7: an absolute 1e-10 margin let
    y run above C_u² (by up to 2.4e-4 relative) and the exit came 1.35e-4 of s late.
    Now it is where DOP853 at rtol 1e-13 on the unfrozen right-hand side puts it."""
    problem = _panda_walk(420464, 33, joint_velocity_limits="robot",
                          joint_acceleration_limits=np.full(9, 30.0),
                          extra_limits=(kr.KineticEnergyLimit(1e-4),))
    s0, y0, lam = 0.8339686920172198, 4.1071110143321085e-07, 0.5
    options = flow.IntegrationOptions(rtol=1e-13, atol=1e-13, engine="python")
    tr = flow.integrate_backward(problem, s0, math.sqrt(y0), lam, 0.0, options)
    ref = reference(problem, lam, s0, y0)
    assert tr.end == "upper" and ref.status == 1
    assert tr.s_end == pytest.approx(float(ref.t[-1]), abs=1e-10)


def test_a_row_whose_b_is_rounding_noise_is_integrated_at_once():
    """λ = 0.5 with D and A from the same row (the Panda's base joint: g ≡ 0,
    symmetric limits) makes b = (τ_min + τ_max − 2 g_0) / M_0 pure rounding noise;
    its Chebyshev tails, measured against its own size, never passed, and the
    trajectory was handed back every 1e-11 of s (minutes). Now it runs to s = 0 in one
    frozen segment, as DOP853 does."""
    a = np.array([-0.028, 0.779, 0.868, -0.284, 0.143, -0.356, 0.189, -0.324, -0.217])
    b = np.array([1.807, 0.852, 0.966, -0.194, 0.209, -0.338, 0.128, -0.324, -0.184])
    problem = kr.Problem(kr.robots.load("panda", full=True), kr.JointLine(a, b),
                         check_position_limits=False, joint_velocity_limits=None)
    s0 = 0.5
    y0 = 0.2 * float(problem.boundary_sq("upper", [s0])[0])
    assert flow._mode(problem, 0.5, s0, y0) == (0, 0)
    seg = frozen.integrate_frozen(problem, 0.5, (0, 0), s0, 0.0, y0, 1e-10)
    assert seg.status == 0 and seg.t[-1] == 0.0
    ref = reference(problem, 0.5, s0, y0)
    s = np.linspace(0.0, s0, 101)
    assert np.abs(seg.sol(s)[0] - ref.sol(s)[0]).max() <= 1e-9 * y0
