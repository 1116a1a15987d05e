"""The constraint-set package: column layout, and the two evaluation strategies
(closed form on the dynamics cache, numeric on RNEA) against each other."""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.model.limits import KineticEnergyLimit
from kinoreach.xset import ClosedForm, Numeric

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


@pytest.fixture(scope="module")
def pair(ur5):
    """The UR5 line with the cache (closed form) and without (numeric strategy)."""
    path = kr.JointLine(UR5_Q0, np.zeros(6))
    return (kr.Problem(ur5, path, joint_velocity_limits=None),
            kr.Problem(ur5, path, cache_tol=None, joint_velocity_limits=None))


def test_strategy_is_chosen_once_by_the_torque_limits_and_the_cache(ur5, pair):
    fast, slow = pair
    assert type(fast.xset) is ClosedForm and type(slow.xset) is Numeric
    curve = kr.Problem(ur5, kr.JointLine(UR5_Q0, np.zeros(6)),
                       torque_limits=lambda q, dq: (-np.full((len(q), 6), 20.0),
                                                    np.full((len(q), 6), 20.0)), joint_velocity_limits=None)
    assert type(curve.xset) is Numeric


def test_layout_slices_hold_each_limits_own_columns(ur5):
    """Each state limit's slice of C_u² equals that limit's own upper_sq columns, and
    the torque columns before it are the nv² pair bounds."""
    ke = KineticEnergyLimit(40.0)
    pb = kr.Problem(ur5, kr.JointLine(UR5_Q0, np.zeros(6)), joint_velocity_limits="robot",
                    extra_limits=[ke])
    lay = pb.layout
    assert lay.limit_start("upper") == 36 and lay.limit_start("lower") == 2
    smp = pb.sample(np.linspace(0.0, 1.0, 7))
    cols = pb.xset.candidates.columns(smp).upper
    for lim, sl in zip(pb.limits, lay.limit_slices("upper")):
        np.testing.assert_array_equal(cols[:, sl], lim.upper_sq(pb.model, pb.data, smp))
        assert all(lab.startswith(lim.name) for lab in lay.labels("upper")[sl])
    assert lay.single_column("upper", 1) == 42 and lay.single_column("upper", 0) is None
    curves = pb.limit_curves(smp.s)
    np.testing.assert_allclose(curves[ke.name] ** 2, ke.upper_sq(pb.model, pb.data, smp)[:, 0])


def test_closed_form_and_numeric_strategies_agree(pair):
    """Point evaluations, slopes, known candidates and kinks of the two strategies
    (cache interpolation to 1e-10, one-sided differences to ~1e-6 relative)."""
    fast, slow = pair
    for s in (0.05, 0.3, 0.61, 0.9):
        for y in (0.0, 1.5):
            D1, A1 = fast.xset.accel_candidates_point(s, y)
            D2, A2 = slow.xset.accel_candidates_point(s, y)
            np.testing.assert_allclose(D1, D2, rtol=1e-8, atol=1e-8)
            np.testing.assert_allclose(A1, A2, rtol=1e-8, atol=1e-8)
            for j in range(6):
                np.testing.assert_allclose(fast.xset.joint_accel_point(s, y, j),
                                           slow.xset.joint_accel_point(s, y, j),
                                           rtol=1e-8, atol=1e-8)
        for side in ("upper", "lower"):
            assert fast.xset.boundary_sq_point(side, s) == pytest.approx(
                slow.xset.boundary_sq_point(side, s), rel=1e-8, abs=1e-12)
    kinks = fast.kinks()
    np.testing.assert_allclose(slow.kinks(), kinks, atol=1e-8)
    s = np.linspace(0.02, 0.98, 60)
    s = s[np.min(np.abs(s[:, None] - kinks[None, :]), axis=1) > 1e-3]
    _, c1, m1 = fast.boundary_with_slope("upper", s)
    _, c2, m2 = slow.boundary_with_slope("upper", s)
    np.testing.assert_allclose(c1, c2, rtol=1e-8)
    np.testing.assert_allclose(m1, m2, rtol=1e-4, atol=1e-4)
    k = fast.xset.candidates.columns(fast.sample(s)).upper.argmin(axis=1)
    assert fast.xset.knows_candidate("upper", s, k) and not slow.xset.knows_candidate("upper", s, k)
    _, c3, m3 = slow.xset.candidate_with_slope("upper", s, k)
    np.testing.assert_allclose(c3, c1, rtol=1e-8)
    np.testing.assert_allclose(m3, m1, rtol=1e-4, atol=1e-4)


def test_table_is_built_once_and_read_only(pair):
    fast, _ = pair
    t = fast.table()
    assert fast.table() is t and fast.table().envelopes() is t.envelopes()
    s, lo, up = t.envelopes()
    np.testing.assert_array_equal(up, fast.boundary_sq("upper", s))
    np.testing.assert_array_equal(lo, fast.boundary_sq("lower", s))
    with pytest.raises(ValueError):
        up[0] = 0.0
