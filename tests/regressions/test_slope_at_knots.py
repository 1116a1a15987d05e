"""The one-sided slope of C_u next to a path knot (case ur5-slope-next-to-a-knot in
cases.py)."""

from __future__ import annotations

import numpy as np

from helpers import stress_case


def _reference(problem, s, h):
    """A second-order one-sided difference with a step far inside the piece."""
    c = np.sqrt(problem.boundary_sq("upper", np.array([s, s + h, s + 2 * h])))
    return (-3 * c[0] + 4 * c[1] - c[2]) / (2 * h)


def test_numeric_slopes_next_to_a_knot_are_the_pieces_own():
    # the stress corpus's UR5 chord path whose cache does not converge (X is evaluated
    # numerically), at its knot near s = 0.1500841, where the third derivative jumps
    problem = stress_case(777, 16, "ur5/chord/m=39/path4", 1e-3).problem
    assert not problem.xset.closed_form
    bps = problem.path.breakpoints()
    knot = float(bps[np.argmin(np.abs(bps - 0.1500841))])
    for offset in (2e-7, 1.1366e-6, 1.5e-6):  # within 2 SLOPE_STEP of the knot
        for side_of_knot, direction in ((-1.0, "right"), (1.0, "left")):
            s = knot + side_of_knot * offset
            _, _, slope = problem.xset.boundary_with_slope("upper", np.array([s]), direction)
            h = -side_of_knot * offset / 16
            ref = _reference(problem, s, h)
            # the same sign and size (the curve bends fast, so the steps' O(h²) differ)
            assert slope[0] * ref > 0 and abs(slope[0] - ref) <= 1.5 * abs(ref), \
                (offset, direction, slope[0], ref)
