"""The one-sided values of S at the ends of a smooth piece of C_u: taken just inside the
piece, with the piece's own candidate, out of any zero-inertia band
(reachavoid.condition._inside). Checked independently: labels against the sign of S on
a fine grid, Z_u against full deceleration into the dip, and fastest((0, 0)) (cases
ur10-peak-after-a-knot, xarm7-kink-at-a-zero-of-inertia in cases.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

import kinoreach as kr
from helpers import check_fastest_from_rest, labels_agree_with_s, max_decel_bound
from kinoreach.reachavoid.condition import _inside, classify_boundary, condition_s
from kinoreach.tolerances import END_PROBE, ZERO_INERTIA_RTOL

DATA = Path(__file__).resolve().parents[1] / "data"

#: UR10 chord path 1: the kink where C_u peaks and the knot where its fall ends
UR10_PEAK, UR10_DIP = 0.8972711411992624, 0.8972718884809637
#: xArm7 quintic path 11: the kink that is a zero of M_3
XARM_KINK = 0.07143347889196422


def _waypoints(name):
    return np.loadtxt(DATA / name, delimiter=",", skiprows=1)


@pytest.fixture(scope="module")
def ur10():
    """The stress corpus's case ur10/chord/m=40/path1/target0, eps = 1e-2."""
    path = kr.JointSpline(_waypoints("ur10_chord_40_waypoints.csv"), knots="chord")
    problem = kr.Problem(kr.robots.load("ur10"), path, joint_velocity_limits=None)
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.02261755746341226)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


@pytest.fixture(scope="module")
def xarm_quintic():
    """The stress corpus's case xarm7/quintic/m=50/path11/target0, eps = 1e-2:
    a quintic B-spline through 50 waypoints at uniform knots."""
    wp = _waypoints("xarm7_quintic_50_waypoints.csv")
    path = kr.path_from(make_interp_spline(np.linspace(0.0, 1.0, wp.shape[0]), wp, k=5))
    problem = kr.Problem(kr.robots.load("xarm7"), path, joint_velocity_limits=None)
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.049235802379788605)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


def test_the_fall_after_the_peak_is_an_i_out(ur10):
    problem, _ = ur10
    x = np.array([UR10_PEAK + 1e-12, 0.5 * (UR10_PEAK + UR10_DIP), UR10_DIP - 1e-10])
    assert np.all(condition_s(problem, "upper", x) > 0.0)
    ivs = classify_boundary(problem, "upper", 0.89, 0.90)
    out = [iv for iv in ivs if iv.s_lo <= x[1] <= iv.s_hi]
    assert [iv.kind for iv in out] == ["out"]
    assert out[0].s_lo == pytest.approx(UR10_PEAK, abs=1e-13)
    assert out[0].s_hi == pytest.approx(UR10_DIP, abs=1e-12)


def test_the_i_out_before_the_zero_inertia_kink_is_found(xarm_quintic):
    problem, _ = xarm_quintic
    assert condition_s(problem, "upper", [XARM_KINK - 1e-9], "left")[0] > 0.0
    ivs = classify_boundary(problem, "upper", 0.06, 0.08)
    out = [iv for iv in ivs if iv.s_lo <= XARM_KINK - 1e-9 <= iv.s_hi]
    assert [iv.kind for iv in out] == ["out"]
    assert out[0].s_hi == pytest.approx(XARM_KINK, abs=1e-13)
    assert out[0].s_lo == pytest.approx(0.0710098, abs=1e-6)


def test_the_ends_are_probed_out_of_the_zero_inertia_band(xarm_quintic, ur10):
    """At the xArm7 kink (a zero of M_3) the left end value is taken where M_3 is
    above the zero-inertia threshold again, a few 1e-12 away; at the UR10 peak (no zero
    of inertia) END_PROBE inside."""
    problem, _ = xarm_quintic
    x = _inside(problem, np.array([XARM_KINK]), np.array([XARM_KINK - 1e-3]))[0]
    M = np.abs(problem.sample(np.array([XARM_KINK, x])).M)
    assert M[0, 2] <= ZERO_INERTIA_RTOL * M[0].max()  # the kink is inside the band
    assert M[1, 2] > ZERO_INERTIA_RTOL * M[1].max()
    assert 2e-12 < XARM_KINK - x < 1e-10
    problem, _ = ur10
    x = _inside(problem, np.array([UR10_PEAK]), np.array([UR10_DIP]))[0]
    assert x - UR10_PEAK == pytest.approx(END_PROBE, abs=1e-15)


@pytest.mark.parametrize("case, window", [
    ("ur10", (0.8972710, 0.8972720)), ("xarm_quintic", (0.0709, 0.0716))])
def test_labels_follow_s_at_the_piece_ends(request, case, window):
    """Classified on a stretch of the scan grid's scale, checked on the window."""
    problem, _ = request.getfixturevalue(case)
    mid = 0.5 * sum(window)
    labels_agree_with_s(problem, mid - 0.01, mid + 0.01, window=window)


@pytest.mark.parametrize("case, s_dip, length", [
    ("ur10", UR10_DIP, 0.01), ("xarm_quintic", XARM_KINK, 0.0014)])
def test_z_u_is_below_full_deceleration_into_the_dip(request, case, s_dip, length):
    """Z_u is below the independent bound of full deceleration into the dip (an I_out
    labelled I_in puts it above, by O(1) on the UR10); the xArm7 bound stops short of
    the kink at 0.0698094, where it leaves X."""
    problem, ras = request.getfixturevalue(case)
    bound = max_decel_bound(problem, s_dip, length)
    s = np.linspace(s_dip - length, s_dip, 20001)
    assert np.all(ras.upper(s) <= bound(s) * (1 + 1e-9) + 1e-12)


@pytest.mark.parametrize("case, s_dip, length", [
    ("ur10", UR10_DIP, 0.01), ("xarm_quintic", XARM_KINK, 0.0014)])
def test_fastest_from_rest_reaches_the_target(request, case, s_dip, length):
    """fastest((0, 0)) reaches the target: with an I_out labelled I_in "the extreme
    trajectory leaves R_eps at once"."""
    check_fastest_from_rest(*request.getfixturevalue(case), (s_dip,), length)
