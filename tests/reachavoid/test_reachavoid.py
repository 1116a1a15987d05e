"""Algorithm 1 / 2 on constructed problems: every situation of Fig. 2, I_out at kinks
and tangencies, degenerate targets, and the paper's UR5 experiment."""

import numpy as np
import pytest

import kinoreach as kr
from helpers import arm2r, check_sound
from kinoreach.reachavoid import condition_s


@pytest.fixture(scope="module")
def ur5_set(ur5_problem):
    return kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), eps=0.01)


def test_paper_experiment_situation_6(ur5_problem, ur5_set):
    ras = ur5_set
    assert ras.x_a_boundary == "lower" and ras.x_d_boundary == "upper"
    assert ras.situation.startswith("6")
    assert ras.lower_boundary_valid
    assert ras.interval_counts()["upper"]["out"] >= 1
    assert ras.s_min == 0.0
    # Z_u starts on T_u* = T_b(x_u*, 0) and stays inside X
    s = np.linspace(0, 0.9, 500)
    assert np.all(ras.upper(s) <= ur5_problem.velocity_limit(s) * (1 + 1e-9))
    assert np.all(ras.lower(s) >= 0)
    assert ras.upper([0.9])[0] == pytest.approx(4.0) and ras.lower([0.9])[0] == pytest.approx(2.0)
    tr = kr.simulate(ur5_problem, ras.controller(), [0.1, 2.0], ras.target)
    assert tr.reached and tr.max_torque_violation() == 0.0
    assert 2.0 <= tr.sd[-1] <= 4.0 + 1e-6


def test_outside_domain_is_nan_and_contains(ur5_set):
    assert np.isnan(ur5_set.upper([0.95])[0]) and np.isnan(ur5_set.lower([0.95])[0])
    inside = ur5_set.contains([0.5, 0.5, 0.95], [1.0, 20.0, 1.0])
    assert inside.tolist() == [True, False, False]


def test_ur5_zero_inertia_region_is_sound(ur5_problem, ur5_set):
    """The closed loop crosses the zero-inertia points (s ≈ 0.235, 0.237) at the top
    and bottom of R_eps within the torque limits."""
    for sd_frac in (0.0, 1.0):
        s0 = 0.2
        up, lo = ur5_set.upper([s0])[0], ur5_set.lower([s0])[0]
        tr = kr.simulate(ur5_problem, ur5_set.controller(), [s0, lo + sd_frac * (up - lo)],
                         ur5_set.target)
        assert tr.reached
        assert tr.max_torque_violation() <= 1e-6 * 150
    s = np.linspace(0.23, 0.245, 301)
    assert np.all(np.isfinite(ur5_set.upper(s)))


@pytest.mark.parametrize("target, expected", [
    ((0.1, 3.0, 4.0), ("start", "start")),
    ((0.3, 0.2, 2.0), ("lower", "start")),
])
def test_situations_on_ur5_short_targets(ur5_problem, target, expected):
    ras = kr.reach_avoid_set(ur5_problem, kr.Target(*target))
    assert (ras.x_a_boundary, ras.x_d_boundary) == expected
    check_sound(ur5_problem, ras, n_states=3)


TARGET_2R = kr.Target(0.6, 3.0, 4.0)
S_F = 0.45  # where the constructed features sit


@pytest.fixture(scope="module")
def plain_2r():
    problem = arm2r()
    return problem, kr.reach_avoid_set(problem, TARGET_2R, eps=1e-3)


def test_situation_1_both_on_lower_boundary(plain_2r):
    base, plain = plain_2r
    z_u, c_u = plain.upper([S_F])[0], base.velocity_limit([S_F])[0]
    peak = z_u + 0.3 * (c_u - z_u)
    bump = kr.VelocityCurve([[0, 0], [S_F - 0.05, 0], [S_F, peak], [S_F + 0.05, 0], [1, 0]],
                            side="lower")
    problem = arm2r(limits=[bump])
    ras = kr.reach_avoid_set(problem, TARGET_2R, eps=1e-3)
    assert (ras.x_a_boundary, ras.x_d_boundary) == ("lower", "lower")
    assert ras.situation.startswith("1")
    assert ras.s_min == pytest.approx(ras.x_d[0])
    assert ras.x_d[0] < ras.x_a[0]
    # Z_l follows V^l (the bump's right flank) from x_a down to x_d
    s = np.linspace(ras.x_d[0] + 1e-4, ras.x_a[0] - 1e-4, 20)
    np.testing.assert_allclose(ras.lower(s), problem.lower_limit(s), rtol=1e-9)
    check_sound(problem, ras)


def test_situation_2_both_on_upper_boundary(plain_2r):
    base, plain = plain_2r
    z_l = plain.lower([S_F])[0]
    assert z_l > 0.5
    dip = kr.VelocityCurve([[0, 100], [S_F - 0.05, 100], [S_F, 0.5 * z_l], [S_F + 0.05, 100],
                            [1, 100]])
    problem = arm2r(limits=[dip])
    ras = kr.reach_avoid_set(problem, TARGET_2R, eps=1e-3)
    assert (ras.x_a_boundary, ras.x_d_boundary) == ("upper", "upper")
    assert ras.situation.startswith("2")
    assert ras.s_min == pytest.approx(ras.x_a[0])
    s = np.linspace(ras.x_a[0] + 1e-4, ras.x_d[0] - 1e-4, 20)
    np.testing.assert_allclose(ras.upper(s), problem.velocity_limit(s), rtol=1e-9)
    check_sound(problem, ras)


def _cliff(plain):
    """A table limit that drops steeply on [S_F, S_F + 0.05] to a level T_u* meets."""
    low = 0.5 * (TARGET_2R.sd_max + plain.upper([S_F + 0.1])[0])
    return low, kr.VelocityCurve([[0, 2 * low], [S_F, 2 * low], [S_F + 0.05, low], [1, low]])


def test_i_out_starting_at_kinks(plain_2r):
    """A steep drop of a table curve: I_out is exactly the drop, bounded by its kinks."""
    low, cliff = _cliff(plain_2r[1])
    problem = arm2r(limits=[cliff])
    eps = 1e-3
    ras = kr.reach_avoid_set(problem, TARGET_2R, eps=eps)
    assert ras.x_d_boundary == "upper" and S_F + 0.05 < ras.x_d[0]
    outs = [iv for iv in ras.intervals["upper"] if iv.kind == "out"]
    assert any(abs(iv.s_lo - S_F) < 1e-12 and abs(iv.s_hi - S_F - 0.05) < 1e-12
               for iv in outs), outs
    # below the cliff the boundary is the backward trajectory from eps under its foot
    assert ras.upper([S_F + 0.05])[0] == pytest.approx(low - eps, abs=1e-9)
    assert ras.upper([S_F + 0.02])[0] < problem.velocity_limit([S_F + 0.02])[0] - eps
    check_sound(problem, ras)


def test_i_out_starting_at_tangency():
    """A smooth wavy limit: the ends of I_out are roots of S (tangency points)."""
    wave = kr.VelocityCurve(lambda s: 4.6 + 0.5 * np.cos(6 * np.pi * s))
    problem = arm2r(limits=[wave])
    ras = kr.reach_avoid_set(problem, TARGET_2R, eps=1e-3)
    outs = [iv for iv in ras.intervals["upper"] if iv.kind == "out"]
    assert len(outs) >= 2
    kinks = problem.kinks("upper")
    ends = [e for iv in outs for e in (iv.s_lo, iv.s_hi)
            if 0 < e < ras.x_d[0] and np.min(np.abs(kinks - e), initial=1) > 1e-9]
    assert ends
    scale = np.abs(condition_s(problem, "upper", np.linspace(0, 0.6, 50))).max()
    for e in ends:
        assert abs(condition_s(problem, "upper", [e])[0]) < 1e-7 * scale
    # inside an I_out, S > 0; inside an I_in, S <= 0
    for iv in ras.intervals["upper"]:
        mid = 0.5 * (iv.s_lo + iv.s_hi)
        val = condition_s(problem, "upper", [mid])[0]
        assert (val > 0) == (iv.kind == "out")
    check_sound(problem, ras)


def test_target_at_end_of_path_and_raised_lower_limit():
    floor = kr.VelocityCurve(lambda s: 0.25 + 0 * s, side="lower")
    problem = arm2r(limits=[floor])
    ras = kr.reach_avoid_set(problem, kr.Target(1.0, 0.4, 0.9), eps=1e-3)
    s = np.linspace(ras.s_min, 1.0, 50)
    assert np.all(ras.lower(s) >= 0.25 - 1e-12)
    check_sound(problem, ras)


def test_thin_constraint_set(plain_2r):
    """X narrower than 2 eps at S_F: the offset shrinks to half the slice width and
    the set passes through the pinch."""
    _, plain = plain_2r
    v = 0.5 * (plain.upper([S_F])[0] + plain.lower([S_F])[0])
    gap = 0.004
    ceiling = kr.VelocityCurve([[0, 100], [S_F - 0.1, 100], [S_F, v], [S_F + 0.1, 100], [1, 100]])
    floor = kr.VelocityCurve([[0, 0], [S_F - 0.1, 0], [S_F, v - gap], [S_F + 0.1, 0], [1, 0]],
                             side="lower")
    problem = arm2r(limits=[ceiling, floor])
    ras = kr.reach_avoid_set(problem, TARGET_2R, eps=0.01)
    assert ras.s_min < S_F - 0.05
    assert ras.upper([S_F])[0] - ras.lower([S_F])[0] <= gap + 1e-9
    s = np.linspace(ras.s_min, TARGET_2R.s, 400)
    assert np.all(ras.lower(s) <= ras.upper(s) + 1e-12)
    check_sound(problem, ras, n_states=4)


def test_extreme_trajectory_hits_a_kink(plain_2r):
    """T_u* constructed to meet C_u exactly at the foot of the cliff (a kink)."""
    low, cliff = _cliff(plain_2r[1])
    problem = arm2r(limits=[cliff])
    foot = S_F + 0.05
    tr = kr.simulate(problem, kr.ConstantController(0.0), [foot, low],
                     kr.Target(TARGET_2R.s, 0.0, 100.0))
    assert tr.reached
    ras = kr.reach_avoid_set(problem, kr.Target(TARGET_2R.s, 1.0, tr.sd[-1]), eps=1e-3)
    # the hit is found at the kink (or T_u* grazes it and runs on below the cliff)
    assert ras.x_d[0] == pytest.approx(foot, abs=1e-6) or ras.x_d[0] < S_F
    s = np.linspace(ras.s_min, TARGET_2R.s, 300)
    assert np.all(ras.upper(s) <= problem.velocity_limit(s) * (1 + 1e-9))
    check_sound(problem, ras)


@pytest.mark.parametrize("kwargs, field", [
    (dict(s=0.0, sd_min=1, sd_max=2), "target.s"),
    (dict(s=1.2, sd_min=1, sd_max=2), "target.s"),
    (dict(s=0.5, sd_min=3, sd_max=2), "target.sd_min"),
    (dict(s=0.5, sd_min=-1, sd_max=2), "target.sd_min"),
    (dict(s=float("nan"), sd_min=1, sd_max=2), "target.s"),
])
def test_bad_targets(kwargs, field):
    with pytest.raises(kr.InvalidInputError, match=f"^{field}"):
        kr.Target(**kwargs)


def test_target_outside_x(ur5_problem):
    with pytest.raises(kr.InfeasibleError, match="target.sd_max.*outside X"):
        kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 40.0))


def test_bad_eps(ur5_problem):
    with pytest.raises(kr.InvalidInputError, match="^eps"):
        kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), eps=0.0)


def test_controller_is_the_theorem_1_law(ur5_set):
    ctrl = ur5_set.controller()
    s = np.linspace(0.05, 0.85, 7)
    up, lo = ur5_set.upper(s), ur5_set.lower(s)
    np.testing.assert_allclose(ctrl(s, up), 0.0, atol=1e-6)
    np.testing.assert_allclose(ctrl(s, lo), 1.0, atol=1e-6)
    assert ctrl.band.max() < 1e-5
    mid = 0.25 * up + 0.75 * lo
    b = np.interp(s, ctrl.s, ctrl.band)
    np.testing.assert_allclose(ctrl(s, mid), (mid - up + b) / (lo - up + 2 * b), atol=1e-7)
    np.testing.assert_allclose(ctrl(s, mid), 0.75, atol=1e-5)
    assert isinstance(ctrl(0.3, 2.0), float)
    assert ctrl(0.3, 100.0) == 0.0 and ctrl(0.3, -1.0) == 1.0
