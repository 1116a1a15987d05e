"""Algorithm 1: the six situations of Fig. 2, each reached on a 2R arm, and the
dispatch of lines 7-21 (which boundary Algorithm 2 extends, and down to where)."""

import dataclasses
import itertools

import numpy as np
import pytest

import kinoreach as kr
from helpers import arm2r
from kinoreach.reachavoid import SITUATIONS, Situation, extend_boundaries

S_F = 0.45
TARGET_2R = kr.Target(0.6, 3.0, 4.0)


def _bump_problem():
    """A lower curve with a bump that T_u* meets (x_d on V^l, Situation 1)."""
    base = arm2r()
    plain = kr.reach_avoid_set(base, TARGET_2R, eps=1e-3)
    z_u, c_u = plain.upper([S_F])[0], base.velocity_limit([S_F])[0]
    peak = z_u + 0.3 * (c_u - z_u)
    bump = kr.VelocityCurve([[0, 0], [S_F - 0.05, 0], [S_F, peak], [S_F + 0.05, 0], [1, 0]],
                            side="lower")
    return arm2r(limits=[bump]), TARGET_2R


def _plain(c, lo_frac, hi_frac):
    problem = arm2r()
    cu = problem.velocity_limit([c])[0]
    return problem, kr.Target(c, lo_frac * cu, hi_frac * cu)


# one constructed case per situation (found by scanning targets on the plain 2R arm)
CASES = {
    Situation.BOTH_ON_LOWER: _bump_problem,
    Situation.BOTH_ON_UPPER: lambda: _plain(0.1, 0.9, 0.999),
    Situation.LOWER_ONLY: lambda: _plain(0.3, 0.1, 0.2),
    Situation.UPPER_ONLY: lambda: _plain(0.1, 0.5, 0.99),
    Situation.NEITHER: lambda: _plain(0.1, 0.1, 0.2),
    Situation.BOTH_EXTENDED: lambda: _plain(0.3, 0.05, 0.99),
}


def test_table_has_the_six_situations_of_fig_2():
    assert [m.number for m in Situation] == [1, 2, 3, 4, 5, 6]
    assert [m.panel for m in Situation] == list("abcdef")
    labels = ("lower", "upper", "start")
    pairs = {(m.x_a, m.x_d) for m in Situation}
    assert len(pairs) == 6
    # the three pairs left out are those where T_l* would pass above T_u*
    crossing = {(a, d) for a, d in itertools.product(labels, labels)
                if (a == "upper" and d != "upper") or (d == "lower" and a != "lower")}
    assert pairs == set(itertools.product(labels, labels)) - crossing
    for a, d in crossing:
        assert Situation.of(a, d) is None
    for m in Situation:
        assert Situation.of(m.x_a, m.x_d) is m
        assert m.label.startswith(f"{m.number} (Fig. 2{m.panel}): ")
        assert SITUATIONS[(m.x_a, m.x_d)] == m.label
        # Z_l is extended exactly when x_a is on V^l, Z_u when x_d is on V^u (l. 7-21)
        assert ("lower" in m.extended) == (m.x_a == "lower")
        assert ("upper" in m.extended) == (m.x_d == "upper")


@pytest.mark.parametrize("case", list(Situation), ids=lambda m: f"situation{m.number}")
def test_each_situation_is_reached_and_dispatched(case):
    problem, target = CASES[case]()
    ras = kr.reach_avoid_set(problem, target, eps=1e-3)
    assert (ras.x_a_boundary, ras.x_d_boundary) == (case.x_a, case.x_d)
    assert ras.case is case and ras.situation == case.label
    assert ras.summary()["situation"] == case.label
    # Lemmas 3-4: T_u* lies above T_l* wherever both exist
    lo = max(ras.T_u_star.s_end, ras.T_l_star.s_end)
    s = np.linspace(lo, target.s, 200)
    assert np.all(ras.T_u_star.sd(s) >= ras.T_l_star.sd(s) - 1e-9)
    for side, sweep, first in (("upper", ras.upper_sweep, ras.T_u_star),
                               ("lower", ras.lower_sweep, ras.T_l_star)):
        if side in case.extended:
            assert len(sweep.pieces) > 1 and sweep.intervals
            # Algorithm 2 starts where T* met its boundary and goes left
            assert max(iv.s_hi for iv in sweep.intervals) == pytest.approx(first.s_end,
                                                                           abs=1e-13)
        else:  # Z = T*: the set's boundary is the extreme trajectory itself
            assert sweep.pieces == (first,) and sweep.intervals == ()
            t = np.linspace(ras.s_min, target.s, 50)
            bound = ras.upper(t) if side == "upper" else ras.lower(t)
            np.testing.assert_array_equal(bound, first.sd(t))


def test_where_the_extensions_stop():
    # Situation 1: Z_l runs along V^l from x_a down to x_d, where Z_u meets V^l
    ras = kr.reach_avoid_set(*CASES[Situation.BOTH_ON_LOWER](), eps=1e-3)
    assert ras.lower_sweep.s_end == ras.x_d[0] == ras.s_min
    assert min(iv.s_lo for iv in ras.lower_sweep.intervals) == ras.x_d[0]
    # Situation 2: Z_u runs along V^u from x_d down to x_a, where Z_l meets V^u
    ras = kr.reach_avoid_set(*CASES[Situation.BOTH_ON_UPPER](), eps=1e-3)
    assert ras.x_a[0] < ras.x_d[0]
    assert ras.upper_sweep.s_end == ras.x_a[0] == ras.s_min
    assert min(iv.s_lo for iv in ras.upper_sweep.intervals) == ras.x_a[0]
    # Situations 3, 4, 6 extend down to s = 0
    for case in (Situation.LOWER_ONLY, Situation.UPPER_ONLY, Situation.BOTH_EXTENDED):
        ras = kr.reach_avoid_set(*CASES[case](), eps=1e-3)
        for side in case.extended:
            sweep = ras.upper_sweep if side == "upper" else ras.lower_sweep
            assert min(iv.s_lo for iv in sweep.intervals) == 0.0
        assert ras.s_min == 0.0


def test_pairs_outside_fig_2_extend_nothing():
    ras = kr.reach_avoid_set(*CASES[Situation.BOTH_EXTENDED](), eps=1e-3)
    z_u, z_l = extend_boundaries(ras.problem, None, ras.T_u_star, ras.T_l_star, 1e-3,
                                 kr.IntegrationOptions(), 2000)
    assert z_u.pieces == (ras.T_u_star,) and z_l.pieces == (ras.T_l_star,)
    odd = dataclasses.replace(ras, case=None)
    assert "none of Fig. 2" in odd.situation and odd.situation.startswith("x_a on lower")
