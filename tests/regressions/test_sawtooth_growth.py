"""Runs of teeth in Algorithm 2 take a bounded number of trajectories
(tolerances.SAWTOOTH_GROWTH): each tooth that follows a tooth starts twice as far below
V^u as the one before (case ur5-runs-of-teeth in cases.py). Checked: few pieces; the
offsets of a run of teeth double; Z_u is the paper's away from the teeth; from every
tooth's start the full deceleration stays in X over the teeth to its right (the
argument of Theorem 1); each tooth is the backward trajectory of full deceleration from
its start, integrated independently. The case keeps the boundary slopes as they were
taken across knots (the teeth's cause, fixed: test_slope_at_knots.py), so the teeth
still arise here.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kinoreach as kr
from helpers import stress_case
from kinoreach.flow.extreme import ExtremeTrajectory
from kinoreach.tolerances import SAWTOOTH_GROWTH, SAWTOOTH_LENGTH

CASE = ("ur5/chord/m=39/path4/target0", 1e-4)


@pytest.fixture(scope="module")
def case():
    c = stress_case(777, 5, *CASE)
    c.problem.xset.breakpoints = np.empty(0)  # differences across knots, as they were
    return c.problem, c.target, c.eps


@pytest.fixture(scope="module")
def grown(case):
    problem, target, eps = case
    return kr.reach_avoid_set(problem, target, eps)


@pytest.fixture(scope="module")
def plain(case):
    """The same set with δ = ε at every start of line 21 (no growth)."""
    problem, target, eps = case
    alg2 = importlib.import_module("kinoreach.reachavoid.algorithm2")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(alg2, "SAWTOOTH_GROWTH", 1.0)
        return kr.reach_avoid_set(problem, target, eps)


def _teeth(ras):
    """The trajectories of Z_u that start on an I_out and meet V^u within
    SAWTOOTH_LENGTH: (start s, offset C_u(s) − ṡ at the start)."""
    out = []
    for p in ras.upper_sweep.pieces[1:]:
        if isinstance(p, ExtremeTrajectory) and p.end == "upper" \
                and p.s_start - p.s_end < SAWTOOTH_LENGTH:
            c_u = float(ras.problem.velocity_limit([p.s_start])[0])
            out.append((p.s_start, c_u - p.sd_start))
    return out


def test_a_run_of_teeth_takes_few_trajectories(grown, plain):
    assert len(_teeth(plain)) > 300  # the paper's δ = ε: one tooth per ~1e-8 of s
    assert len(grown.upper_sweep.pieces) < 120
    assert len(_teeth(grown)) < 60


def test_the_offsets_of_consecutive_teeth_grow(grown, case):
    eps = case[2]
    teeth = _teeth(grown)
    runs = 0
    for (s_a, d_a), (s_b, d_b) in zip(teeth, teeth[1:]):
        if s_b < s_a and s_a - s_b < SAWTOOTH_LENGTH:  # the next tooth of one run
            runs += 1
            # δ doubles (up to half the slice width; C_l = 0 here, so C_u / 2)
            c_u = float(grown.problem.velocity_limit([s_b])[0])
            expected = min(SAWTOOTH_GROWTH * d_a, 0.5 * c_u)
            assert d_b == pytest.approx(expected, rel=1e-6, abs=1e-3 * eps)
    assert runs >= 5


def test_the_set_differs_only_at_the_teeth(grown, plain):
    """Away from the runs of teeth Z_u is the paper's or below it; on them it stays
    inside X, at most half of C_u below it (neither set is pointwise inside the other
    there: each tooth meets C_u at its own left end)."""
    problem = grown.problem
    s = np.unique(np.concatenate([np.linspace(0.0, 1.0, 20001),
                                  [t[0] for t in _teeth(plain)]]))
    up_g, up_p = grown.upper(s), plain.upper(s)
    np.testing.assert_array_equal(grown.lower(s), plain.lower(s))
    far = np.ones(s.size, dtype=bool)
    for s0, _ in _teeth(plain) + _teeth(grown):
        far &= np.abs(s - s0) > 2e-6
    assert far.sum() > 19000
    # the trajectory that leaves a run starts from the run's last, grown offset: below
    # the paper's there, the same curve elsewhere
    assert np.all(up_g[far] <= up_p[far] * (1 + 1e-12))
    same = np.abs(up_g[far] - up_p[far]) <= 1e-9 * up_p[far]
    assert same.mean() > 0.99
    c_u = problem.velocity_limit(s)
    assert np.all(up_g <= c_u * (1 + 1e-9))
    assert np.all(up_g[~far] >= 0.5 * c_u[~far] * (1 - 1e-9))


def test_teeth_start_where_full_deceleration_stays_in_x(grown):
    """Theorem 1's argument for a run of teeth: from the start of every tooth the full
    deceleration (λ = 0, the controller on Z_u) runs forward below C_u over the teeth
    to its right, up to the start of the run's first tooth, arriving below it, or
    until it stops (integrated by DOP853 on D from the dynamics, independently of the
    set)."""
    problem = grown.problem
    teeth = _teeth(grown)
    runs, run = [], [teeth[0]]
    for a, b in zip(teeth, teeth[1:]):
        if b[0] < a[0] and a[0] - b[0] < SAWTOOTH_LENGTH:
            run.append(b)
        else:
            runs.append(run)
            run = [b]
    runs.append(run)

    def rhs(s, y):
        return [2.0 * problem.xset.accel_point(s, np.sqrt(max(y[0], 0.0)))[0]]

    def stops(s, y):  # full deceleration may stop the motion (ṡ = 0) on the way
        return y[0]

    stops.terminal = True
    checked = 0
    for run in (r for r in runs if len(r) > 1):
        s_first, d_first = run[0]
        sd_first = float(problem.velocity_limit([s_first])[0]) - d_first
        for s_k, d_k in run[1:]:
            sd_k = float(problem.velocity_limit([s_k])[0]) - d_k
            sol = solve_ivp(rhs, (s_k, s_first), [sd_k ** 2], method="DOP853", rtol=1e-12,
                            atol=1e-16, dense_output=True, events=stops)
            assert sol.success
            x = np.linspace(s_k, float(sol.t[-1]), 2001)
            y = sol.sol(x)[0]
            assert np.all(y <= problem.boundary_sq("upper", x) * (1 + 1e-9))
            if sol.status == 0:  # not stopped before it: arrives below the run's start
                assert np.sqrt(y[-1]) < sd_first
            checked += 1
    assert checked >= 5


def test_each_tooth_is_a_trajectory_of_full_deceleration(grown):
    problem = grown.problem
    checked = 0
    for p in grown.upper_sweep.pieces[1:]:
        if not (isinstance(p, ExtremeTrajectory) and p.s_start - p.s_end < SAWTOOTH_LENGTH):
            continue

        def rhs(s, y):
            return [2.0 * problem.xset.accel_point(s, np.sqrt(max(y[0], 0.0)))[0]]

        sol = solve_ivp(rhs, (p.s_start, p.s_end), [p.sd_start ** 2], method="DOP853",
                        rtol=1e-12, atol=1e-16, dense_output=True)
        assert sol.success
        x = np.linspace(p.s_end, p.s_start, 7)
        ref = np.sqrt(np.maximum(sol.sol(x)[0], 0.0))
        # ṡ² ~ 3e-5 here: the default atol 1e-10 on ṡ² allows ~3e-6 of it
        np.testing.assert_allclose(p.sd(x), ref, rtol=1e-5)
        checked += 1
    assert checked >= 5
