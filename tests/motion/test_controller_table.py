"""The Theorem 1 controller's table: cubic Hermite pieces of Z² with exact slopes.

Checked against closed forms (a cubic is reproduced exactly, the secant table is
np.interp), against the exact boundaries of R_ε at points the table never saw (the
band covers the interpolation error, so λ = 0 on and above Z_u and 1 on and below Z_l),
and against finite differences of Z² for the slopes.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import corpus


@pytest.fixture(scope="module")
def ur5_set(ur5_problem):
    """The README's UR5 set."""
    return kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), eps=0.01)


@pytest.fixture(scope="module")
def ur10_uniform():
    """The corpus's 50-waypoint UR10 spline with uniform knots (160 I_in / I_out)."""
    built = corpus.build(corpus.case_by_name("ur10_uniform"))
    return kr.reach_avoid_set(built.problem(), built.target, eps=1e-3)


def test_a_cubic_is_reproduced_exactly():
    rng = np.random.default_rng(3)
    s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 9)]))

    def p(x):
        return 2.0 + x * (0.5 + x * (-1.2 + 0.9 * x))

    def dp(x):
        return 0.5 + x * (-2.4 + 2.7 * x)

    slope = np.stack([dp(s[:-1]), dp(s[1:])], axis=1)
    ctrl = kr.ActuationController(s, p(s), np.zeros(s.size), np.zeros(s.size),
                                  upper_slope=slope, lower_slope=np.zeros_like(slope))
    x = rng.uniform(0, 1, 1000)
    zu, zl = ctrl.inner_boundaries(x)
    np.testing.assert_allclose(zu, np.sqrt(p(x)), rtol=1e-14)
    assert np.all(zl == 0.0)
    # without slopes: the secant, i.e. linear interpolation of Z²
    lin = kr.ActuationController(s, p(s), np.zeros(s.size), np.zeros(s.size))
    np.testing.assert_allclose(lin.inner_boundaries(x)[0], np.sqrt(np.interp(x, s, p(s))),
                               rtol=1e-14)
    with pytest.raises(kr.InvalidInputError, match="^controller.upper_slope"):
        kr.ActuationController(s, p(s), np.zeros(s.size), np.zeros(s.size),
                               upper_slope=slope[1:])


@pytest.mark.parametrize("which", ["ur5", "ur10_uniform"])
def test_band_covers_the_table_at_unseen_points(which, ur5_set, ur10_uniform):
    """At 200k random s: Z_u − band ≤ Z_u and Z_l + band ≥ Z_l (the law's λ is 0 on
    and above the true upper boundary, 1 on and below the lower one), and the band is
    not slack: within 2 band + 1e-6 Z_u of the boundaries."""
    ras = ur5_set if which == "ur5" else ur10_uniform
    ctrl = ras.controller()
    s = np.random.default_rng(5).uniform(ras.s_min, ras.target.s, 200_000)
    zu, zl = ctrl.inner_boundaries(s)
    up, lo = ras.upper(s), ras.lower(s)
    band = np.interp(s, ctrl.s, ctrl.band)
    assert np.all(zu <= up * (1 + 1e-12))
    assert np.all(zl >= lo - 1e-12 * up)
    assert np.all(up - zu <= 2 * band + 1e-6 * up)
    assert np.all(ctrl(s, up) == 0.0) and np.all(ctrl(s, lo) == 1.0)


def test_hermite_table_is_small_on_a_planner_path(ur10_uniform):
    """The linear table needed 151k knots for band_rtol 1e-6 on this path (O(h²)
    error); the cubic pieces (O(h⁴)) need about the base grid."""
    ctrl = ur10_uniform.controller()
    base = ur10_uniform.knots(2e-4).size
    assert ctrl.s.size < 1.5 * base < 20_000
    assert ctrl.band.max() <= 1e-5 * np.nanmax(ur10_uniform.upper(ctrl.s))


def test_scalar_call_is_the_vectorised_one_bit_for_bit(ur10_uniform):
    ctrl = ur10_uniform.controller()
    rng = np.random.default_rng(9)
    s = rng.uniform(-0.1, 1.1, 3000)
    sd = rng.uniform(0.0, 1.2, s.size) * np.nan_to_num(ur10_uniform.upper(s), nan=1.0)
    vec = ctrl(s, sd)
    one = np.array([ctrl(float(a), float(b)) for a, b in zip(s, sd)])
    np.testing.assert_array_equal(vec, one)
    assert isinstance(ctrl(0.5, 0.1), float)


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_slope_sq_is_the_derivative_of_z_squared(ur5_set, side):
    ras = ur5_set
    s = np.linspace(ras.s_min, ras.target.s, 801)[1:-1]
    h = 1e-7
    z = getattr(ras, side)
    fd = (z(s + h) ** 2 - z(s - h) ** 2) / (2 * h)
    for direction in ("right", "left"):
        sl = ras.slope_sq(side, s, direction)
        scale = np.abs(sl) + 1e-3 * np.abs(sl).max() + 1e-12
        assert np.nanmedian(np.abs(fd - sl) / scale) < 1e-7
        assert np.quantile(np.abs(fd - sl) / scale, 0.98) < 1e-5  # kinks excepted
    assert np.isnan(ras.slope_sq(side, [ras.target.s + 0.01])[0])


def test_every_kind_of_scalar_gives_a_float():
    """0-d arrays, NumPy scalars, NaN and ±inf (found by review: 0-d input raised
    TypeError); NaN gives NaN, as np.interp did, and s outside the knots holds the
    end values."""
    ctrl = kr.ActuationController([0.0, 1.0], [4.0, 4.0], [1.0, 1.0], [0.0, 0.0])
    for s, sd in [(0.5, 1.5), (np.float32(0.5), 1.5), (np.array(0.5), 1.5),
                  (0.5, np.float32(1.5)), (np.inf, 1.5), (-np.inf, 1.5), (2, 1)]:
        got = ctrl(s, sd)
        assert isinstance(got, float) and got == ctrl(0.5, float(sd)), (s, sd)
    assert np.isnan(ctrl(np.nan, 1.5)) and np.isnan(ctrl(0.5, np.nan))
    assert ctrl([[0.5], [0.2]], [1.5, 1.0]).shape == (2, 2)


def test_slopes_are_copied_checked_and_subnormal_widths_are_zero_widths():
    slope = np.zeros((1, 2))
    ctrl = kr.ActuationController([0.0, 1.0], [4.0, 4.0], [1.0, 1.0], [0.0, 0.0],
                                  upper_slope=slope)
    slope[:] = 100.0
    assert np.all(ctrl.upper_slope == 0.0)
    with pytest.raises(kr.InvalidInputError, match="^controller.lower_slope: expected numbers"):
        kr.ActuationController([0.0, 1.0], [4.0, 4.0], [1.0, 1.0], [0.0, 0.0],
                               lower_slope=[["a", "b"]])
    tiny = kr.ActuationController([0.0, 1e-320, 1.0], [4.0] * 3, [1.0] * 3, [0.0] * 3)
    assert tiny(0.0, 1.5) == tiny(1e-321, 1.5) == tiny(0.5, 1.5) == 0.5
