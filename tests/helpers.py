"""Problem builders and independent checks shared by the reach-avoid tests."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

import kinoreach as kr
from kinoreach.reachavoid.condition import classify_boundary, condition_s


def arm2r(line=((0.3, 0.2), (1.4, -0.9)), torque=(30.0, 12.0), gravity=True, limits=(),
          masses=(1.0, 1.0), lengths=(1.0, 0.8)):
    robot = kr.robots.planar2r(lengths=lengths, masses=masses, gravity=gravity,
                               torque_limits=torque)
    return kr.Problem(robot, kr.JointLine(*line), extra_limits=list(limits), joint_velocity_limits=None)


#: Boundary states are taken this far (relative) inside R_eps. Near zero-inertia
#: points the extreme trajectories that bound R_eps are unstable in forward time
#: (D changes by 1e3 over 1e-6 of s); a state exactly on Z_u is then reached only in
#: exact arithmetic, as a 1e-13 integration error is amplified past C_u. 1e-8 inside,
#: the closed loop reaches the target.
BOUNDARY_INSET = 1e-8


def check_sound(problem, ras, n_states=6, seed=0, controller=None):
    """Every sampled state of R_eps reaches X_T in closed loop within torque limits."""
    rng = np.random.default_rng(seed)
    ctrl = controller or ras.controller()
    c = ras.target.s
    lo_s = ras.s_min + min(1e-6, 0.1 * (c - ras.s_min))
    results = []
    for k in range(n_states):
        s0 = rng.uniform(lo_s, lo_s + 0.9 * (c - lo_s))
        up, lo = ras.upper([s0])[0], ras.lower([s0])[0]
        frac = [0.0, 1.0, 0.5][k % 3] if k < 3 else rng.uniform()
        sd0 = lo + frac * (up - lo)
        sd0 = min(max(sd0, lo + BOUNDARY_INSET * up), up * (1 - BOUNDARY_INSET))
        tr = kr.simulate(problem, ctrl, [s0, sd0], ras.target)
        tau_scale = np.abs(tr.tau_max).max()
        assert tr.reached, f"state ({s0:.6f}, {sd0:.6f}) in R_eps did not reach: {tr.status}"
        assert tr.max_torque_violation() <= 1e-6 * tau_scale, (s0, sd0)
        results.append(tr)
    return results


def labels_agree_with_s(problem, lo, hi, n=4001, window=None):
    """Definition 5 against S itself: on n points of [lo, hi] (of ``window`` inside it,
    if given), away from the interval ends (1e-9), each point's interval is "out"
    exactly where S > 0."""
    ivs = classify_boundary(problem, "upper", lo, hi)
    x = np.linspace(*(window or (lo, hi)), n)[1:-1]
    ends = np.array([iv.s_lo for iv in ivs] + [ivs[-1].s_hi])
    far = np.abs(x[:, None] - ends[None, :]).min(axis=1) > 1e-9
    x = x[far]
    kind = np.array([next(iv.kind for iv in ivs if iv.s_lo <= v <= iv.s_hi) for v in x])
    S = condition_s(problem, "upper", x)
    bad = (kind == "out") != (S > 0.0)
    assert not bad.any(), f"labels disagree with S at s = {x[bad][:5]} (S = {S[bad][:5]})"


def max_decel_bound(problem, s_dip, length):
    """ṡ(s) of full deceleration (u = D, λ = 0) integrated backward from (s_dip,
    C_u(s_dip)) over [s_dip − length, s_dip] by DOP853 at rtol 1e-12 on the problem's
    D: no admissible motion above it passes s_dip inside X."""
    def rhs(s, y):
        return [2.0 * problem.xset.accel_point(s, np.sqrt(max(y[0], 0.0)))[0]]

    y0 = float(problem.boundary_sq("upper", [s_dip])[0])
    sol = solve_ivp(rhs, (s_dip, s_dip - length), [y0], method="DOP853", rtol=1e-12,
                    atol=1e-14, dense_output=True)
    assert sol.success
    return lambda s: np.sqrt(np.maximum(sol.sol(s)[0], 0.0))


#: torques recomputed by RNEA may exceed the limits by this fraction (tests/motion/test_trajectory.py)
RNEA_RTOL = 1e-6


def rnea_excess(problem, q, qd, qdd):
    """The largest excess of the RNEA torques over the limits, relative to them."""
    tau = problem.robot.inverse_dynamics(q, qd, qdd)
    lo, hi = problem.robot.torque_limits
    return float((np.maximum(tau - hi, lo - tau) / np.maximum(np.abs(lo), np.abs(hi))).max())


def check_fastest_from_rest(problem, ras, dips=(), length=0.01):
    """fastest((0, 0)) reaches X_T inside R_ε and X, within the torque limits by RNEA,
    and below full deceleration (:func:`max_decel_bound`) over ``length`` into each
    of ``dips``."""
    fast = ras.fastest((0.0, 0.0))
    smp = fast.sample(1e-3)
    t = np.unique(np.concatenate([smp["t"], fast.t]))
    s, sd = fast.s(t), fast.sd(t)
    assert ras.contains(s, sd).all()
    c_l, c_u = problem.constraint_bounds(s)
    assert np.all(sd <= c_u * (1 + 1e-9)) and np.all(sd >= c_l)
    assert rnea_excess(problem, smp["q"], smp["qd"], smp["qdd"]) < RNEA_RTOL
    assert abs(s[-1] - ras.target.s) <= 1e-12
    assert ras.target.sd_min - 1e-9 <= sd[-1] <= ras.target.sd_max + 1e-9
    for s_dip in dips:
        bound = max_decel_bound(problem, s_dip, length)
        x = np.linspace(s_dip - length, s_dip, 4001)
        assert np.all(fast.exact(x)[0] <= bound(x) * (1 + 1e-9) + 1e-12)


#: the planar 2R on a joint line to rest at its end, as a problem file (the tests add
#: their sections to it)
PLANAR2R_REST = """
[robot]
name = "planar2r"
[path]
kind = "line"
start = [0.3, 0.2]
end = [1.4, -0.9]
[target]
s = 1.0
sd_min = 0.0
sd_max = 0.0
"""

#: a small problem file (planar 2R, a joint line, a target inside X, a closed loop from
#: x0) shared by the command-line tests
PLANAR2R_PROBLEM = """
[robot]
name = "planar2r"
lengths = [1.0, 0.8]
torque_limits = { min = [-30.0, -12.0], max = [30.0, 12.0] }
[path]
kind = "line"
start = [0.3, 0.2]
end = [1.4, -0.9]
[target]
s = 0.6
sd_min = 3.0
sd_max = 4.0
[solver]
eps = 0.01
[simulate]
x0 = [0.1, 3.0]
rate = 200
"""


def stress_case(seed, n_paths, prefix, eps):
    """The case of ``benchmarks/stress_planner_paths.py`` (all four robots) whose name
    starts with ``prefix``, at ``eps``."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import stress_planner_paths as spp

    return next(c for c in spp.build_cases(seed, n_paths, ("ur5", "ur10", "panda", "xarm7"))
                if c.name.startswith(prefix) and c.eps == eps)


def native_or_skip() -> None:
    """At a test module's top: skip it where kinoreach._core is not built (a source
    checkout run with PYTHONPATH=src), but fail where it must be (an installed
    kinoreach, or KINOREACH_REQUIRE_NATIVE=1, as CI sets)."""
    import os

    import pytest

    import kinoreach as kr
    from kinoreach import engine

    if engine.available():
        return
    if "site-packages" in (kr.__file__ or "") or os.environ.get("KINOREACH_REQUIRE_NATIVE"):
        raise ImportError("kinoreach is installed but kinoreach._core does not import")
    pytest.skip("kinoreach._core is not built (source checkout)", allow_module_level=True)
