"""Switches of the active candidate of C_u hidden inside one cell of the scan grid: a
third candidate inside one cell (cells where the active candidate changes are searched
on a sub-grid, ``kinks._CELL_FRACTIONS``), a chain of switches narrower than the
sub-grid (each switch after one found is looked for, ``kinks._missed_switches``), and a
chain beside a zero of inertia (``kinks.hidden_zero_inertia`` runs first). Cases
panda-switch-inside-one-cell, panda-chain-of-switches, xarm7-chains-of-switches and
xarm7-chain-beside-zero-inertia in cases.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from helpers import check_fastest_from_rest, labels_agree_with_s, max_decel_bound
from kinoreach.reachavoid.condition import classify_boundary, condition_s

DATA = Path(__file__).resolve().parents[1] / "data"


def _problem(robot, name, knots):
    wp = np.loadtxt(DATA / name, delimiter=",", skiprows=1)
    return kr.Problem(kr.robots.load(robot, full=True), kr.JointSpline(wp, knots=knots),
                      joint_velocity_limits=None)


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


def test_labels_follow_s_across_the_hidden_switch(panda6):
    labels_agree_with_s(panda6[0], 0.8247, 0.8287)


# ----------------------------------------------------------- a chain of switches
#: the knot of panda path 22 where C_u reaches its dip (0.0109) after the chain
PANDA22_DIP = 0.1676472745661045


def _chord_problem(robot, name):
    return _problem(robot, name, "chord")


@pytest.fixture(scope="module")
def panda22():
    """The stress corpus's case panda/chord/m=31/path22/target0, eps = 1e-2."""
    problem = _chord_problem("panda", "panda_chord_31_waypoints.csv")
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.013186857868390092)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


@pytest.fixture(scope="module")
def xarm19():
    """The stress corpus's case xarm7/chord/m=45/path19/target0, eps = 1e-2."""
    problem = _chord_problem("xarm7", "xarm7_chord_45_waypoints.csv")
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.049110073242475565)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


@pytest.fixture(scope="module")
def xarm19_43():
    """The stress corpus's case xarm7/chord/m=43/path19/target0, eps = 1e-2."""
    problem = _chord_problem("xarm7", "xarm7_chord_43_waypoints.csv")
    target = kr.Target(s=1.0, sd_min=0.0, sd_max=0.010416006529732715)
    return problem, kr.reach_avoid_set(problem, target, 1e-2)


#: the knot of the 43-waypoint xarm7 path where C_u reaches its dip (0.211) after the chain
XARM19_43_DIP = 0.14506666001103669


def test_the_chain_before_a_zero_inertia_kink_is_found(xarm19_43):
    problem, _ = xarm19_43
    k = problem.kinks("upper", (0.13, 0.16))
    near = k[np.abs(k - 0.1450658) < 1e-7]
    assert near.size == 2
    assert near == pytest.approx([0.1450657812602, 0.1450657982311], abs=1e-12)
    assert np.min(np.abs(k - 0.1454847033267)) < 1e-12  # the zero of M_3
    mids = [near[0] - 1e-12, 0.5 * (near[0] + near[1]), near[1] + 1e-12]
    assert problem.active_constraint(mids, "upper") == [
        "torque[joint3|joint4]", "torque[joint2|joint4]", "torque[joint2|joint3]"]


def test_every_switch_of_the_chain_is_a_kink(panda22):
    problem, _ = panda22
    k = problem.kinks("upper", (0.16, 0.17))
    k = k[np.abs(k - 0.16764680722) < 1e-10]
    assert k.size == 3 and np.all(np.diff(k) > 3e-12)
    mids = np.concatenate([[k[0] - 1e-12], 0.5 * (k[1:] + k[:-1]), [k[-1] + 1e-12]])
    assert problem.active_constraint(mids, "upper") == [
        "torque[panda_joint2|panda_joint1]", "torque[panda_joint5|panda_joint1]",
        "torque[panda_joint5|panda_joint2]", "torque[panda_joint1|panda_joint2]"]


@pytest.mark.parametrize("case, window", [
    ("panda22", (0.16764, 0.16766)), ("xarm19", (0.351370, 0.351385)),
    ("xarm19", (0.774165, 0.774180)), ("xarm19_43", (0.1450650, 0.1450672))])
def test_labels_follow_s_across_the_chain(request, case, window):
    """Classified on a stretch of the scan grid's scale (a narrower one is searched on
    a finer sub-grid, which finds the chain without the fix), checked on the chain's 1e-5."""
    problem, _ = request.getfixturevalue(case)
    mid = 0.5 * sum(window)
    labels_agree_with_s(problem, mid - 0.01, mid + 0.01, window=window)


@pytest.mark.parametrize("case, s_dip", [
    ("panda22", PANDA22_DIP), ("xarm19", 0.35137893153115446), ("xarm19", 0.7741732254863777),
    ("xarm19_43", XARM19_43_DIP)])
def test_z_u_is_below_full_deceleration_into_the_dip(request, case, s_dip):
    """Z_u left of the dip after the chain lies below the independent bound of full
    deceleration into the dip (with a switch of the chain missed it lies above it, by
    0.5 to 2.5 on these cases)."""
    problem, ras = request.getfixturevalue(case)
    bound = max_decel_bound(problem, s_dip, 0.01)
    s = np.linspace(s_dip - 0.01, s_dip, 20001)
    assert np.all(ras.upper(s) <= bound(s) * (1 + 1e-9) + 1e-12)


@pytest.mark.parametrize("case, dips", [
    ("panda22", (PANDA22_DIP,)), ("xarm19", (0.35137893153115446, 0.7741732254863777)),
    ("xarm19_43", (XARM19_43_DIP,))])
def test_fastest_from_rest_passes_the_dip(request, case, dips):
    """fastest((0, 0)) passes the chain (with a switch missed the extreme trajectory
    leaves R_ε at once there): it reaches X_T inside R_ε and X, within the torque
    limits by RNEA, and below full deceleration into each dip."""
    check_fastest_from_rest(*request.getfixturevalue(case), dips)


def test_fastest_from_rest_to_rest_matches_toppra_on_a_grid_through_the_stubs():
    """Rest to rest on panda path 22 at eps = 1e-4 against toppra (tests/oracle) on a
    uniform grid of 4000 intervals refined 20-fold within 1e-4, 1e-5 and 1e-6 of every
    knot, so that it resolves the dip (on the uniform grid alone toppra misses it)."""
    import toppra as ta

    from oracle.toppra_oracle import ToppraPath, torque_constraint

    problem = _chord_problem("panda", "panda_chord_31_waypoints.csv")
    fast = kr.reach_avoid_set(problem, kr.Target(1.0, 0.0, 0.0), 1e-4).fastest((0.0, 0.0))
    n = 4000
    grid = [np.linspace(0.0, 1.0, n + 1)]
    for b in problem.path.breakpoints():
        for w in (1e-4, 1e-5, 1e-6):
            grid.append(np.linspace(max(b - w, 0.0), min(b + w, 1.0), n // 20 + 1))
    g = np.unique(np.concatenate(grid))
    inst = ta.algorithm.TOPPRA([torque_constraint(problem)], ToppraPath(problem.path),
                               gridpoints=g, solver_wrapper="seidel")
    _, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    ref = float(np.sum(2.0 * np.diff(g) / (sd[1:] + sd[:-1])))
    assert abs(fast.duration / ref - 1.0) < 1e-3, (fast.duration, ref)
