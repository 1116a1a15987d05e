"""A third candidate of C_u active inside one cell of the scan grid (stress corpus).

On the stress corpus's Panda path 6 (9 planner waypoints, uniform knots) the active
candidate of C_u goes 41 → 46 → 13 within one 5e-4 cell near s = 0.8267; only the first
kink was found, the piece between was classified with candidate 13, and the I_out of
candidate 46 (1.2e-4 wide, S ≈ +4e4) was labelled I_in: every closed loop from R_ε left X
there (``left_upper`` at s = 0.826735). Cells where the active candidate changes are
now searched on a sub-grid (``kinks._CELL_FRACTIONS``). (The UR10 chord-knot path 1 of
the same corpus, where C_u doubles within 1e-9 of s between planner stubs, failed the
same way at s = 0.856402 and now reaches; its closed loop takes 20 s, so it is run by
``benchmarks/stress_closed_loop.py``, not here.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.reachavoid.condition import classify_boundary, condition_s

DATA = Path(__file__).resolve().parent / "data"


def _problem(robot, name, knots):
    wp = np.loadtxt(DATA / name, delimiter=",", skiprows=1)
    return kr.Problem(kr.robots.load(robot), kr.JointSpline(wp, knots=knots))


@pytest.fixture(scope="module")
def panda6():
    problem = _problem("panda", "panda_hidden_switch_9_waypoints.csv", "uniform")
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.014675773538196275)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


def test_the_narrow_i_out_is_found(panda6):
    problem, _ = panda6
    assert condition_s(problem, "upper", [0.82678])[0] > 0.0  # an I_out point
    out = [iv for iv in classify_boundary(problem, "upper", 0.8247, 0.8287)
           if iv.s_lo <= 0.82678 <= iv.s_hi]
    assert [iv.kind for iv in out] == ["out"]
    assert out[0].s_hi - out[0].s_lo < 2e-4


def test_closed_loops_from_the_set_reach_the_target(panda6):
    problem, ras = panda6
    ctrl = ras.controller()
    for s0 in (ras.s_min, 0.7, 0.82):
        up, lo = float(ras.upper([s0])[0]), float(ras.lower([s0])[0])
        for sd0 in (up * (1 - 1e-4), 0.5 * (up + lo)):
            run = kr.simulate(problem, ctrl, [s0, sd0], ras.target)
            assert run.status == "reached", (s0, sd0, run.status, run.s[-1])


def _labels_agree_with_s(problem, lo, hi, n=4001):
    """Definition 5 against S itself: on n points of [lo, hi], away from the interval
    ends (1e-9), each point's interval is "out" exactly where S > 0."""
    ivs = classify_boundary(problem, "upper", lo, hi)
    x = np.linspace(lo, hi, n)[1:-1]
    ends = np.array([iv.s_lo for iv in ivs] + [ivs[-1].s_hi])
    far = np.abs(x[:, None] - ends[None, :]).min(axis=1) > 1e-9
    x = x[far]
    kind = np.array([next(iv.kind for iv in ivs if iv.s_lo <= v <= iv.s_hi) for v in x])
    S = condition_s(problem, "upper", x)
    bad = (kind == "out") != (S > 0.0)
    assert not bad.any(), f"labels disagree with S at s = {x[bad][:5]} (S = {S[bad][:5]})"


def test_labels_follow_s_across_the_hidden_switch(panda6):
    _labels_agree_with_s(panda6[0], 0.8247, 0.8287)
