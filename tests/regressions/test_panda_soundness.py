"""Z_u of the benchmark case panda_20 is not above the true controllable set (case
panda20-switch-inside-a-step in cases.py).

The check is independent of kinoreach's dynamics: each trajectory piece of Z_u is
re-integrated from its right end with the maximum deceleration D = max_i D_i taken
from Pinocchio's RNEA (fixed-step RK4 in s on y = ṡ²), and Z_u must not lie above
it. Going left, dy/ds = 2D; a smaller D than the true one makes y grow faster, so a
piece integrated with the wrong joint lies above this curve.
"""

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import corpus

import kinoreach as kr
from kinoreach.flow.extreme import ExtremeTrajectory

#: fixed RK4 step in s of the independent integration
STEP = 2e-6
#: its first step (the steps grow geometrically to STEP)
FIRST_STEP = 1e-11
#: Z_u may be above the independent curve by this much in ṡ (integration errors of
#: both; a piece integrated with the wrong frozen joint is 1.4e-3 above, eps·C_u is 4e-7 here)
TOL_SD = 1e-6


class PinocchioBrake:
    """s̈ bounds along a path from Pinocchio's RNEA (no kinoreach dynamics)."""

    def __init__(self, built: corpus.Built) -> None:
        self.path, self.model = built.path, built.robot.model
        self.data = self.model.createData()
        self.tau_min, self.tau_max = built.problem().torque.nominal()
        self.v = np.asarray(built.robot.velocity_limits, dtype=float)

    def coefficients(self, s: np.ndarray) -> tuple[np.ndarray, ...]:
        """(a, b, g, cap) at each s: τ = a s̈ + b ṡ² + g along the path (eq. (2)), and
        the joint-velocity cap on ṡ²."""
        m, d = self.model, self.data
        q, dq, ddq = self.path.q(s), self.path.dq(s), self.path.ddq(s)
        zero = np.zeros(m.nv)
        g = np.array([pin.rnea(m, d, qq, zero, zero) for qq in q])
        a = np.array([pin.rnea(m, d, qq, zero, v) for qq, v in zip(q, dq)]) - g
        b = np.array([pin.rnea(m, d, qq, v, w) for qq, v, w in zip(q, dq, ddq)]) - g
        with np.errstate(divide="ignore"):
            cap = np.min(np.where(np.abs(dq) > 1e-12, (self.v / np.abs(dq)) ** 2, np.inf), axis=1)
        return a, b, g, cap

    def bounds(self, coef: tuple[np.ndarray, ...], k: int, y: float) -> tuple[float, float]:
        """(D, A): the smallest and largest admissible s̈ at row k of ``coef``, ṡ² = y."""
        a, b, g = coef[0][k], coef[1][k], coef[2][k]
        use = np.abs(a) > 1e-12
        lo = (self.tau_min - b * y - g)[use] / a[use]
        hi = (self.tau_max - b * y - g)[use] / a[use]
        pos = a[use] > 0
        return float(np.where(pos, lo, hi).max()), float(np.where(pos, hi, lo).min())

    def brake(self, s0: float, y0: float, s1: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """RK4 of dy/ds = 2D from (s0, y0) to s1 (either direction) while the state is in
        X: the (s, y) visited and whether it left X through the top."""
        # graded from FIRST_STEP: a piece starts at the right end of an I_out, which can
        # be a zero-inertia point where D changes by 20 within 1e-8 of s
        grow = np.geomspace(FIRST_STEP, STEP, 30)
        grow = grow[np.cumsum(grow) < abs(s1 - s0)]
        rest = abs(s1 - s0) - grow.sum()
        n_rest = max(int(np.ceil(rest / STEP)), 1)
        nodes = np.concatenate([[0.0], np.cumsum(grow), grow.sum() + rest * np.arange(
            1, n_rest + 1) / n_rest])
        nodes = s0 + np.sign(s1 - s0) * nodes
        steps = np.diff(nodes)
        n = steps.size
        s = np.empty(2 * n + 1)  # steps and their midpoints
        s[::2], s[1::2] = nodes, nodes[:-1] + steps / 2
        coef = self.coefficients(s)
        y, out = y0, [y0]
        for i in range(n):
            h = steps[i]
            k1 = 2.0 * self.bounds(coef, 2 * i, y)[0]
            k2 = 2.0 * self.bounds(coef, 2 * i + 1, y + h / 2 * k1)[0]
            k3 = 2.0 * self.bounds(coef, 2 * i + 1, y + h / 2 * k2)[0]
            k4 = 2.0 * self.bounds(coef, 2 * i + 2, y + h * k3)[0]
            y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            D, A = self.bounds(coef, 2 * i + 2, y)
            if D > A or y > coef[3][2 * i + 2]:  # left X through the top (V^u)
                return s[0:2 * i + 1:2], np.array(out), True
            out.append(y)
        return s[::2], np.array(out), False


@pytest.fixture(scope="module")
def panda():
    built = corpus.build(corpus.case_by_name("panda_20"))
    problem = built.problem()
    return built, problem, kr.reach_avoid_set(problem, built.target, eps=1e-6)


def test_upper_trajectories_not_above_max_deceleration(panda):
    built, _, ras = panda
    brake = PinocchioBrake(built)
    pieces = [p for p in ras.pieces("upper") if isinstance(p, ExtremeTrajectory)]
    assert len(pieces) >= 5, "Z_u is extended along V^u across several I_out"
    worst = (-np.inf, np.nan)
    for p in pieces:
        s, y, _ = brake.brake(p.s_hi, p.sd_start ** 2, max(p.s_lo, ras.s_min))
        over = ras.upper(s) - np.sqrt(y)
        k = int(np.argmax(over))
        worst = max(worst, (float(over[k]), float(s[k])))
    assert worst[0] <= TOL_SD, f"Z_u is {worst[0]:.3e} above max deceleration at s = {worst[1]:.7f}"


def test_braking_from_below_z_u_stays_in_x(panda):
    """Across the switch of the frozen joint at s ≈ 0.69095: a state 1e-5 below Z_u,
    braked as hard as possible forward (the lowest admissible trajectory), stays in X up
    to the end of the I_out."""
    built, _, ras = panda
    brake = PinocchioBrake(built)
    for s0 in (0.69072, 0.69080, 0.69090):
        sd0 = float(ras.upper([s0])[0]) - 1e-5
        s, _, left = brake.brake(s0, sd0 ** 2, 0.6925)
        assert not left, f"braking from ({s0}, Z_u - 1e-5) leaves X at s = {s[-1]:.7f}"
