"""Two velocity limits that are one curve: a 3-waypoint chord-knot spline of the UR5 moves
joints 2 and 3 by opposite amounts, so |q'_2| = |q'_3| to rounding along the whole path
and, with equal velocity limits, their candidates of C_u coincide (case
ur5-coincident-velocity-limits in cases.py). The active candidate flipped between them
at round-off and the kink search chased the flips without end."""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr
from helpers import check_fastest_from_rest, check_sound
from kinoreach.engine import available
from kinoreach.errors import IntegrationError
from kinoreach.xset import kinks
from kinoreach.xset.kinks import _MAX_CHAIN, _chain, coincident_columns

Q0 = np.array([-0.535719577588, 1.695891590788, -0.639072926148, -1.658369230356,
               -0.329786498628, 1.012877139775])
WAYPOINTS = np.vstack([Q0, Q0 + [0.2, -0.2, 0.2, 0.1, 0.1, 0.1],
                       Q0 + [0.4, -0.3, 0.3, 0.2, 0.1, 0.3]])
TARGET = kr.Target(1.0, 0.0, 0.0)
#: the columns of C_u of the velocity limits of joints 2 and 3 (after the 36 torque pairs)
SHOULDER, ELBOW = 37, 38


def _problem(elbow_scale: float = 1.0) -> kr.Problem:
    robot = kr.robots.load("ur5")
    v = np.array(robot.velocity_limits, dtype=float)
    v[2] *= elbow_scale
    return kr.Problem(robot, kr.JointSpline(WAYPOINTS, knots="chord"), joint_velocity_limits=v)


@pytest.fixture(scope="module")
def ur5_three():
    problem = _problem()
    return problem, kr.reach_avoid_set(problem, TARGET, eps=1e-3)


def test_the_two_limits_are_one_curve_and_are_merged(ur5_three):
    """The premise (the columns agree to rounding, not exactly) and the merge."""
    problem = ur5_three[0]
    cols = problem.xset.candidates.side("upper", problem.sample(np.linspace(0.0, 1.0, 501)))
    gap = np.abs(cols[:, SHOULDER] - cols[:, ELBOW])
    assert gap.max() > 0.0 and np.all(gap <= 1e-13 * cols[:, SHOULDER])
    same = coincident_columns(cols, "upper")
    assert same is not None and same[ELBOW] == SHOULDER and same[SHOULDER] == SHOULDER
    assert np.count_nonzero(same != np.arange(cols.shape[1])) == 1


def test_the_kinks_are_those_of_a_slightly_looser_elbow_limit(ur5_three):
    """With the elbow's limit 1e-6 looser its column is never active and nothing ties:
    the kinks of C_u are the same (the flips between the two are none)."""
    kinks = ur5_three[0].kinks("upper", (0.0, 1.0))
    looser = _problem(1.0 + 1e-6).kinks("upper", (0.0, 1.0))
    assert kinks.size < 50
    assert kinks.shape == looser.shape and np.allclose(kinks, looser, rtol=0.0, atol=1e-9)


def test_the_set_is_that_of_a_slightly_looser_elbow_limit(ur5_three):
    problem, ras = ur5_three
    looser = kr.reach_avoid_set(_problem(1.0 + 1e-6), TARGET, eps=1e-3)
    tighter = kr.reach_avoid_set(_problem(1.0 - 1e-6), TARGET, eps=1e-3)
    s = np.linspace(0.0, 1.0, 4001)
    up = ras.upper(s)
    assert ras.s_min == looser.s_min == 0.0
    assert np.allclose(up, looser.upper(s), rtol=1e-12, atol=0.0)
    assert np.allclose(ras.lower(s), looser.lower(s), rtol=0.0, atol=1e-12)
    # a tighter elbow limit is the one active: the set 1e-6 lower where it binds
    assert np.all(tighter.upper(s) <= up * (1 + 1e-12))
    assert np.max(1.0 - tighter.upper(s) / np.maximum(up, 1e-300)) > 5e-7


def test_closed_loops_from_the_set_reach_the_target(ur5_three):
    check_sound(*ur5_three, n_states=4)


@pytest.mark.xfail(not available(), strict=True,
                   reason="the reference integrator's fastest((0, 0)) ends at sd = 1.7e-7 "
                          "at the rest target, with or without the coincident limits")
def test_fastest_from_rest_reaches_the_target(ur5_three):
    check_fastest_from_rest(*ur5_three)


class _Chatter:
    """An active candidate that cycles 0 → 1 → 2 → 0 … every 1e-9 of s: a chain of
    switches that never reaches candidate 5."""

    def active(self, side, s):
        return (np.floor(np.asarray(s) * 1e9).astype(np.intp) % 3)


def test_a_chain_that_does_not_end_raises():
    with pytest.raises(IntegrationError, match=f"more than {_MAX_CHAIN} switches"):
        _chain(_Chatter(), "upper", np.array([0.5]), np.array([0.6]), np.array([2]),
               np.array([5]))


def test_flips_not_recognised_as_one_curve_raise_soon(monkeypatch):
    """Without the merge the flips are chased until the budget of switches is spent: an
    IntegrationError that names the two candidates, not an endless search."""
    monkeypatch.setattr(kinks, "coincident_columns", lambda cols, side: None)
    with pytest.raises(IntegrationError, match="does not settle") as err:
        kr.reach_avoid_set(_problem(), TARGET, eps=1e-3)
    assert f"candidate {ELBOW}" in str(err.value) or f"candidate {SHOULDER}" in str(err.value)
