"""kinoreach's fastest trajectory against toppra's time-optimal one, rest to rest.
Run: pip install ".[bench]" && python benchmarks/bench_fastest.py [--quick]

For each path the reference duration is toppra's (TOPPRA, JointTorqueConstraint, plus
JointVelocityConstraint where the problem has joint velocity limits) on the finest
grid of the ladder, Richardson-extrapolated against the next coarser one (toppra's
duration converges as O(1/N)); both raw values are printed. kinoreach's cost is
``time_optimal`` = reach_avoid_set + fastest (the check of every state and torque
included), for a few ε of Algorithm 2. toppra's cost at equal accuracy is the time of
its time at the grid size N where its error ~ k/N (k fitted on the ladder) equals
kinoreach's, with its time ~ N (the median time per grid point of the ladder).
"""

from __future__ import annotations

import argparse
import gc
import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import kinoreach as kr
from kinoreach import time_optimal
from oracle.toppra_oracle import instance

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
UR10_CSV = Path(__file__).resolve().parents[1] / "examples" / "ur10_50_waypoints.csv"
XARM_WAYPOINTS = np.array([[0.0, 0.2, 0.0, 1.0, 0.0, 0.8, 0.0],
                           [0.8, 0.5, -0.4, 1.4, 0.5, 1.0, 0.3],
                           [1.5, 0.1, -0.8, 1.9, 1.0, 0.6, 0.9],
                           [2.0, -0.3, -0.5, 1.2, 0.4, 0.9, 1.5]])


def cases():
    wp = np.loadtxt(UR10_CSV, delimiter=",", skiprows=1)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    ur10 = kr.robots.load("ur10")
    spline = kr.JointSpline(wp, s=chord / chord[-1])
    xarm = kr.robots.load("xarm7")
    return {
        "ur5 paper line": lambda: kr.Problem(kr.robots.ur5(), kr.JointLine(UR5_Q0, np.zeros(6)),
                                             joint_velocity_limits=None),
        "ur10 50 waypoints, vel. limits": lambda: kr.Problem(ur10, spline,
                                                             joint_velocity_limits="robot"),
        "ur10 50 waypoints, torque only": lambda: kr.Problem(ur10, spline, joint_velocity_limits=None),
        "xarm7 spline, vel. limits": lambda: kr.Problem(xarm, kr.JointSpline(XARM_WAYPOINTS),
                                                        joint_velocity_limits="robot"),
    }


def toppra_run(problem, n):
    import toppra.constraint as tc

    extra = ()
    if problem.limits:
        v = problem.robot.velocity_limits
        extra = (tc.JointVelocityConstraint(np.c_[-v, v]),)
    gc.collect()
    t0 = time.perf_counter()
    inst, grid = instance(problem, n, extra=extra)
    _, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    duration = float(np.sum(2.0 * np.diff(grid) / (sd[1:] + sd[:-1])))
    return time.perf_counter() - t0, duration


def kinoreach_run(make, eps, repeats):
    best, traj = np.inf, None
    for _ in range(repeats):
        problem = make()  # a fresh problem: its dynamics cache is part of the cost
        gc.collect()
        t0 = time.perf_counter()
        traj = time_optimal(problem, eps=eps)
        best = min(best, time.perf_counter() - t0)
    return best, traj.duration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter toppra ladder, one repeat")
    args = ap.parse_args()
    ladder = (250, 500, 1000, 2000, 4000, 8000) if args.quick else \
        (250, 500, 1000, 2000, 4000, 8000, 16000, 32000)
    repeats = 1 if args.quick else 3
    eps_list = (1e-2, 1e-3, 1e-4)
    for name, make in cases().items():
        problem = make()
        runs = [(n, *toppra_run(problem, n)) for n in ladder]
        rich = [2.0 * d2 - d1 for (_, _, d1), (_, _, d2) in itertools.pairwise(runs)]
        ref = rich[-1]  # Richardson, O(1/N), of the two finest grids
        unc = abs(rich[-1] - rich[-2])  # how much the extrapolation still moves
        print(f"\n== {name}: reference {ref:.9f} s (toppra N={runs[-1][0]}: {runs[-1][2]:.9f}, "
              f"N={runs[-2][0]}: {runs[-2][2]:.9f}; extrapolation moved {unc / ref:.1e} "
              f"from the previous pair)")
        print(f"  {'toppra N':>10} {'time [s]':>9} {'duration [s]':>13} {'rel. error':>10}")
        errs = []
        for n, t, d in runs[:-1]:
            errs.append(abs(d / ref - 1.0))
            print(f"  {n:>10} {t:>9.3f} {d:>13.9f} {errs[-1]:>10.2e}")
        per_point = float(np.median([t / n for n, t, _ in runs]))
        # toppra's error ~ k / N on the grids clearly coarser than the reference's
        k = float(np.median([e * n for (n, _, _), e in zip(runs[:-1], errs)][:-2]))
        print(f"  toppra: error ~ {k:.3g} / N, time ~ {per_point * 1e6:.1f} us x N")
        print(f"  {'kinoreach eps':>14} {'time [s]':>9} {'duration [s]':>13} {'rel. error':>10}"
              f" {'toppra N, same err.':>20} {'its time [s]':>12} {'kinoreach/toppra':>16}")
        for eps in eps_list:
            t_kr, d_kr = kinoreach_run(make, eps, repeats)
            err = abs(d_kr / ref - 1.0)
            shown = max(err, unc / ref)  # an error below the reference's resolution
            n_eq = k / shown
            t_eq = per_point * n_eq
            flag = "<" if err < unc / ref else " "
            print(f"  {eps:>14.0e} {t_kr:>9.3f} {d_kr:>13.9f} {flag}{shown:>9.2e}"
                  f" {n_eq:>20.0f} {t_eq:>12.3f} {t_kr / t_eq:>16.2f}")
        print("  ('<': below the reference's resolution; the toppra grid and time are then "
              "lower bounds)")
        # toppra checks the limits at its grid points only, so its durations approach
        # from below (not monotonically where narrow features of C_u fall between grid
        # points: a heuristic lower bound); kinoreach's trajectory is checked feasible
        # everywhere (torques, states in R_eps): an upper bound
        print(f"  bracket of the optimum: toppra N={runs[-1][0]} {runs[-1][2]:.9f} <= T* <= "
              f"kinoreach {d_kr:.9f} (width {d_kr / runs[-1][2] - 1:.1e})")


if __name__ == "__main__":
    main()
