"""An I_out between two close knots of a chord-knot spline, inside one smooth piece of
the active candidate: Definition 5 is split at the path's knots too (case
panda-fall-between-stub-knots in cases.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from helpers import check_fastest_from_rest, labels_agree_with_s, max_decel_bound

DATA = Path(__file__).resolve().parents[1] / "data"

#: the knot where C_u's fall between the two knots of the stub ends
PANDA10_DIP = 0.5575430518212934
#: the full-deceleration bound into the dip leaves X at s = 0.5556424: it is checked
#: on the 1.8e-3 before the dip
LENGTH = 0.0018


@pytest.fixture(scope="module")
def panda10():
    """The stress corpus's case panda/chord/m=42/path10/target0, eps = 1e-2."""
    wp = np.loadtxt(DATA / "panda_chord_42_waypoints.csv", delimiter=",", skiprows=1)
    problem = kr.Problem(kr.robots.load("panda", full=True), kr.JointSpline(wp, knots="chord"),
                         joint_velocity_limits=None)
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.0382024223878217)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


def test_labels_follow_s_between_the_knots(panda10):
    """Classified on a stretch of the scan grid's scale, checked across the stub."""
    labels_agree_with_s(panda10[0], 0.5475427, 0.5675427, window=(0.5575420, 0.5575435))


def test_z_u_is_below_full_deceleration_into_the_dip(panda10):
    problem, ras = panda10
    bound = max_decel_bound(problem, PANDA10_DIP, LENGTH)
    s = np.linspace(PANDA10_DIP - LENGTH, PANDA10_DIP, 20001)
    assert np.all(ras.upper(s) <= bound(s) * (1 + 1e-9) + 1e-12)


def test_fastest_from_rest_reaches_the_target(panda10):
    check_fastest_from_rest(*panda10, (PANDA10_DIP,), LENGTH)
