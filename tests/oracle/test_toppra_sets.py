"""R_eps against toppra's controllable sets (an independent grid method).

toppra's sets converge as O(1/N) in the grid size; Richardson extrapolation of two
grids (2 K_2N − K_N) removes the leading term where the set's boundary is smooth.
At corners of the boundary (where Z_l reaches ṡ = 0, or a trajectory meets C_u) the
grid error stays O(h), so within a few grid cells of them the comparison allows
toppra's own resolution, 2·h·max|d(ṡ²)/ds| within 16 cells, and 1e-6 elsewhere.
"""

import numpy as np
import pytest

import kinoreach as kr
from oracle.toppra_oracle import controllable_sets


def extrapolated_sets(problem, target, n):
    g1, lo1, hi1 = controllable_sets(problem, n, target.s, target.sd_min, target.sd_max)
    g2, lo2, hi2 = controllable_sets(problem, 2 * n, target.s, target.sd_min, target.sd_max)
    return g1, 2 * lo2[::2] - lo1, 2 * hi2[::2] - hi1


def compare(problem, target, n, eps):
    """Return (gap of Z_u, gap of Z_l, inclusion margins in sd², their tolerances)."""
    grid, lo, hi = extrapolated_sets(problem, target, n)
    ras = kr.reach_avoid_set(problem, target, eps=eps)
    m = (grid < target.s) & (grid >= ras.s_min)
    g = grid[m]
    up, low = ras.upper(g), ras.lower(g)
    corners = [ras.x_a[0], ras.x_d[0]] + [p.s_lo for side in ("upper", "lower")
                                          for p in ras.pieces(side)]
    near = np.min(np.abs(g[:, None] - np.array(corners)[None, :]), axis=1) < 16 * (g[1] - g[0])
    slope = np.abs(np.diff(hi[m] ** 2)).max() / (g[1] - g[0])
    tol = np.where(near, 4 * (g[1] - g[0]) / 2 * slope, 1e-6 * target.sd_max ** 2)
    return (hi[m] - up, low - lo[m], hi[m] ** 2 - up ** 2, low ** 2 - lo[m] ** 2, tol)


def check(problem, target, n, eps_values):
    table = []
    for eps in eps_values:
        du, dl, du_sq, dl_sq, tol = compare(problem, target, n, eps)
        assert np.all(du_sq > -tol), f"Z_u above toppra's set at eps={eps}: {du_sq.min():.3g}"
        assert np.all(dl_sq > -tol), f"Z_l below toppra's set at eps={eps}: {dl_sq.min():.3g}"
        table.append((eps, du.max(), dl.max()))
    return table


def test_ur5_set_inside_toppra_and_tight(ur5_problem):
    table = check(ur5_problem, kr.Target(0.9, 2.0, 4.0), 16000, (1e-2, 1e-3, 1e-4))
    for eps, gap_u, gap_l in table:
        # tight: the gap is the eps offset itself, so it shrinks with eps
        assert 0.5 * eps <= gap_u <= 1.05 * eps + 1e-6
        assert gap_l < 1e-6, "the whole lower boundary is valid: no gap there"
    assert table[0][1] > table[1][1] > table[2][1]


@pytest.mark.parametrize("gravity", [True, False])
def test_2r_spline_set_inside_toppra(gravity):
    robot = kr.robots.planar2r(lengths=(0.9, 0.7), masses=(1.5, 0.8), gravity=gravity,
                               torque_limits=(18.0, 7.0))
    path = kr.JointSpline([[0.2, 0.3], [0.9, -0.4], [1.6, 0.2], [2.2, -0.6]])
    problem = kr.Problem(robot, path, joint_velocity_limits=None)
    table = check(problem, kr.Target(0.85, 1.0, 2.0), 8000, (1e-2, 1e-3))
    for eps, gap_u, _gap_l in table:
        assert gap_u <= 1.05 * eps + 2e-6
    assert table[1][1] <= table[0][1]
