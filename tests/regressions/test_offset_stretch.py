"""Offset stretches of Algorithm 2 (docs/paper_map.md, departure 17), the fallback where
its trajectories would saw-tooth, exercised on the labels of Definition 5 not split at
knots (``classify_boundary(..., at_breakpoints=False)``): few pieces, Γ = C_u − δ
forward-invariant under full deceleration (an independent DOP853 integration), closed
loops from it reach the target (cases xarm7-sawtooth-offset-stretch,
xarm7-offset-stretch-left-end, xarm7-left-limit-starts in cases.py)."""

from __future__ import annotations

import functools
import importlib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kinoreach as kr
from kinoreach.reachavoid import BoundaryStretch
from kinoreach.reachavoid.algorithm2 import _offset_viable
from kinoreach.reachavoid.condition import classify_boundary

WAYPOINTS = Path(__file__).resolve().parents[1] / "data" / "xarm7_sawtooth_30_waypoints.csv"
TARGET = kr.Target(s=1.0, sd_min=0.0, sd_max=0.042347471959082554)
EPS = 1e-4


@pytest.fixture(scope="module")
def unsplit():
    """Algorithm 2 on the labels of Definition 5 not split at the path's knots."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(importlib.import_module("kinoreach.reachavoid.algorithm2"), "classify_boundary",
                   functools.partial(classify_boundary, at_breakpoints=False))
        yield


@pytest.fixture(scope="module")
def sawtooth(unsplit):
    wp = np.loadtxt(WAYPOINTS, delimiter=",", skiprows=1)
    problem = kr.Problem(kr.robots.load("xarm7"), kr.JointSpline(wp, knots="chord"),
                         joint_velocity_limits=None)
    ras = kr.reach_avoid_set(problem, TARGET, EPS)
    offsets = [p for p in ras.upper_sweep.pieces
               if isinstance(p, BoundaryStretch) and p.offset > 0.0]
    return problem, ras, offsets


def test_the_sawtooth_is_one_offset_stretch(sawtooth):
    problem, ras, offsets = sawtooth
    assert len(ras.upper_sweep.pieces) < 100
    # one: [0.57143254, 0.57143266] is an I_in of candidate torque[joint1|joint3] up to
    # its kink to torque[joint1|joint4] at s = 0.5714327263 (xset/kinks.py,
    # _missed_switches), and Z_u follows V^u there
    assert len(offsets) == 1
    for p in offsets:
        assert p.offset == EPS and p.s_hi - p.s_lo > 1e-7
        # Z_u is Γ = C_u − δ there: within δ of V^u, δ below it
        s = np.linspace(p.s_lo, p.s_hi, 101)[1:-1]
        c_u = np.sqrt(problem.boundary_sq("upper", s))
        np.testing.assert_allclose(ras.upper(s), c_u - EPS, rtol=0, atol=1e-12)
        assert _offset_viable(problem, "upper", s, EPS).all()


def test_offset_stretches_are_forward_invariant_under_full_deceleration(sawtooth):
    """From states on Γ, ṡ² with u = D (λ = 0, the controller on Z_u) never rises above
    Γ up to the stretch's end: integrated by DOP853 at rtol 1e-12 on D from the
    dynamics (not on the viability test that chose the stretch)."""
    problem, _, offsets = sawtooth
    worst = -np.inf
    for p in offsets:
        for s0 in np.linspace(p.s_lo, p.s_hi, 31)[:-1]:
            y0 = (np.sqrt(problem.boundary_sq("upper", [s0])[0]) - p.offset) ** 2

            def rhs(x, y):
                D, _ = problem.accel_bounds(np.array([x]), np.sqrt(np.maximum(y, 0.0)))
                return [2.0 * D[0]]

            sol = solve_ivp(rhs, (s0, p.s_hi), [y0], method="DOP853", rtol=1e-12,
                            atol=1e-15, dense_output=True)
            x = np.linspace(s0, sol.t[-1], 400)
            gamma = np.sqrt(problem.boundary_sq("upper", x)) - p.offset
            worst = max(worst, float(np.max(np.sqrt(np.maximum(sol.sol(x)[0], 0.0)) - gamma)))
    assert worst <= 1e-12


def test_closed_loop_from_the_offset_stretch_reaches_the_target(sawtooth):
    problem, ras, offsets = sawtooth
    ctrl = ras.controller()
    for p in offsets:
        s0 = 0.5 * (p.s_lo + p.s_hi)
        up, lo = float(ras.upper([s0])[0]), float(ras.lower([s0])[0])
        for sd0 in (up * (1 - 1e-9), 0.5 * (up + lo)):
            run = kr.simulate(problem, ctrl, [s0, sd0], TARGET)
            assert run.reached, (s0, sd0, run.status)
            c_l, c_u = problem.constraint_bounds(run.s)
            assert np.all(run.sd <= c_u * (1 + 1e-6))
            assert run.max_torque_violation() <= 1e-6 * np.abs(run.tau_max).max()


def test_fastest_from_rest_crosses_the_left_end_of_an_offset_stretch(sawtooth):
    """fastest((0, 0)) verifies across the left end s_off of the offset stretch
    [0.38737245, 0.38742834]: Γ is so steep there (dΓ/ds ≈ 3e3) that Γ extrapolated over
    the 1e-13 by which _cover widens the stretch's closed end lies below the trajectory
    that starts at Γ(s_off) by more than contains()'s 1e-12 tolerance."""
    _, ras, _ = sawtooth
    ras.fastest((0.0, 0.0))


def test_left_limit_starts_take_the_offset_stretch_too(unsplit):
    """The stress corpus's xArm7 chord-knot path 19 (45 waypoints): at eps = 1e-5 every
    start of line 21 there uses C_u's left limit (C_u changes by more than 1 % of δ within
    1e-12 of s); both eps follow C_u − δ in few pieces (with Definition 5 split at knots
    there is no I_out there: an I_in between the knots 0.69227738 and 0.69227916)."""
    wp = np.loadtxt(Path(__file__).resolve().parents[1] / "data" / "xarm7_chord_45_waypoints.csv",
                    delimiter=",", skiprows=1)
    problem = kr.Problem(kr.robots.load("xarm7"), kr.JointSpline(wp, knots="chord"),
                         joint_velocity_limits=None)
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.049110073242475565)
    for eps in (1e-4, 1e-5):
        ras = kr.reach_avoid_set(problem, target, eps)
        assert len(ras.upper_sweep.pieces) < 200
        offsets = [p for p in ras.upper_sweep.pieces
                   if isinstance(p, BoundaryStretch) and p.offset > 0.0]
        assert offsets
        for p in offsets:
            s = np.linspace(p.s_lo, p.s_hi, 101)[1:-1]
            assert _offset_viable(problem, "upper", s, p.offset).all()
