"""Z_u stays below C_u where a backward extreme trajectory nears it between the frozen
integrator's check points (case ur5-narrow-excursion in cases.py)."""

from __future__ import annotations

import numpy as np

import kinoreach as kr
from helpers import stress_case


def test_z_u_stays_below_c_u_on_a_narrow_near_tangency():
    case = stress_case(777, 1, "ur5/uniform/m=46/path0/target0", 0.01)
    ras = kr.reach_avoid_set(case.problem, case.target, case.eps)
    s = np.linspace(0.0455, 0.0470, 3001)
    c_u = case.problem.velocity_limit(s)
    assert np.all(ras.upper(s) <= c_u * (1.0 + 1e-9))
    assert ras.fastest([0.0, 0.0]).duration > 0.0  # its verify checks X along the profile
