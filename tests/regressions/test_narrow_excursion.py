"""A backward extreme trajectory that crosses C_u and comes back between the frozen
integrator's check points.

On the stress corpus's UR5 spline (seed 777, path 0: 46 waypoints, uniform knots) the
λ = 0 trajectory that is Z_u on [0.01405, 0.05383] runs 2.8e-4 of C_u² above C_u on
[0.04617, 0.046305] (1.35e-4 of s), between two check points 4.15e-4 apart where it
is 1.8e-3 and 3e-3 of C_u² below it; the boundary table's grid (5e-4) misses it too.
R_ε then holds states outside X there, and ``fastest((0, 0))``'s verify raises
("torque beyond its limit by 0.00037"). Between two crossings the flow's slope and
d(C_u²)/ds swap order, so S of condition (21) has a root there (an end of an I_in /
I_out): the trajectories of Algorithm 2 are now checked exactly at those ends
(``flow.integrate_backward``'s ``tangents``); here the root is s = 0.0462377.
"""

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
    assert ras.fastest([0.0, 0.0]).duration > 0.0  # its verify raised before
