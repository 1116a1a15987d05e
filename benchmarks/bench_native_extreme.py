"""Backward extreme trajectories T_b: the native engine against the reference
(kinoreach.flow.backward.integrate_backward), time per trajectory and how far apart.

    python benchmarks/bench_native_extreme.py [--repeat 5] [--starts 6]

Problems: the paper's UR5 JointLine from the top and bottom of its target
{s = 0.9, ṡ in [2, 4]} with λ = 0 and 1, then random starts inside X (λ = 0, 1, 0.3) on
corpus splines (xArm7, UR10, the Panda with joint velocity and acceleration limits) and
on an xArm7 spline with joint acceleration limits. Per trajectory: the best of
``--repeat`` calls of each engine (after a warm-up, so the per-problem preparations of
both are excluded), their ratio, the end reasons, |Δ s_end| and max |Δ ṡ| / (1 + ṡ) on a
grid where ṡ >= 0.05. Default options (rtol = atol = 1e-10).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

import kinoreach as kr
from kinoreach.engine.extreme import backward_extreme
from kinoreach.flow.backward import integrate_backward
from kinoreach.model.limits import JointAccelerationLimit

sys.path.insert(0, str(Path(__file__).resolve().parent))
import corpus

#: the reference engine (integrate_backward picks the native one by default)
PYTHON = kr.IntegrationOptions(engine="python")
UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


def xarm_accel() -> kr.Problem:
    robot = kr.robots.load("xarm7")
    lo, hi = robot.position_limits
    wp = np.random.default_rng(7).uniform(0.4 * lo, 0.4 * hi, size=(6, robot.nv))
    return kr.Problem(robot, kr.JointSpline(wp),
                      extra_limits=[JointAccelerationLimit([5.0] * robot.nv, [-4.0] * robot.nv)],
                      joint_velocity_limits=None)


def starts(pb: kr.Problem, n: int, seed: int) -> Iterator[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    for _ in range(n):
        s0 = float(rng.uniform(0.15, 1.0))
        lo, up = pb.xset.bounds_sq_point(s0)
        sd0 = float(np.sqrt(lo + rng.uniform(0.05, 0.95) * (up - lo)))
        for lam in (0.0, 1.0, 0.3):
            yield s0, sd0, lam


def best(fn: Callable[[], object], repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--starts", type=int, default=4)
    args = parser.parse_args()
    paper = kr.Problem(kr.robots.ur5(), kr.JointLine(UR5_Q0, np.zeros(6)), joint_velocity_limits=None)
    cases: list[tuple[str, kr.Problem, list[tuple[float, float, float]]]] = [
        ("ur5 paper line", paper, [(0.9, sd, lam) for sd in (2.0, 4.0) for lam in (0.0, 1.0)]),
        ("xarm7 spline + accel", (x := xarm_accel()), list(starts(x, args.starts, 1))),
    ]
    for name in ("xarm7_32", "ur10_uniform", "panda_20"):
        pb = corpus.build(corpus.case_by_name(name)).problem()
        cases.append((name, pb, list(starts(pb, args.starts, 2))))
    print(f"{'problem':22} {'s0':>7} {'sd0':>7} {'lam':>4} {'end':>6} {'steps':>6} "
          f"{'python':>9} {'native':>9} {'ratio':>7} {'|ds_end|':>9} {'dsd':>9}")
    for name, pb, todo in cases:
        ratios, nat_times = [], []
        for s0, sd0, lam in todo:
            got = backward_extreme(pb, s0, sd0, lam)
            ref = integrate_backward(pb, s0, sd0, lam, options=PYTHON)
            s = np.linspace(max(got.s_end, ref.s_end), s0, 1001)
            sd, sd_ref = np.sqrt(np.maximum(got.solution(s)[0], 0.0)), ref.sd(s)
            fast = sd_ref >= 5e-2
            dsd = float(np.max(np.abs(sd - sd_ref)[fast] / (1 + sd_ref[fast]), initial=0.0))
            t_ref = best(lambda: integrate_backward(pb, s0, sd0, lam, options=PYTHON),
                         args.repeat)
            t_nat = best(lambda: backward_extreme(pb, s0, sd0, lam), args.repeat)
            ratios.append(t_ref / t_nat)
            nat_times.append(t_nat)
            end = got.end if got.end == ref.end else f"{got.end}!={ref.end}"
            print(f"{name:22} {s0:7.4f} {sd0:7.4f} {lam:4.1f} {end:>6} {got.s_steps.size:6d} "
                  f"{t_ref * 1e3:7.2f}ms {t_nat * 1e3:7.3f}ms {t_ref / t_nat:6.0f}x "
                  f"{abs(got.s_end - ref.s_end):9.1e} {dsd:9.1e}")
        print(f"{name:22} median native {np.median(nat_times) * 1e3:.3f} ms, median ratio "
              f"{np.median(ratios):.0f}x (min {min(ratios):.0f}x, max {max(ratios):.0f}x)\n")


if __name__ == "__main__":
    main()
