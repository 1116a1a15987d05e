"""Retiming waypoints rest to rest: kinoreach's ``kr.retime`` against toppra, in one run.
Run: pip install ".[bench]" && python benchmarks/bench_retime.py [--quick]

Three planner splines, each retimed with the robot's URDF velocity and torque limits
and joint acceleration limits (UR5 and UR10: 8 rad/s² on the arm, 10 on the wrist, a
setting of the kind MoveIt configurations carry; Panda: Franka's datasheet values):

* ``ur5``: a 10-waypoint random walk (seed 1), uniform knots;
* ``panda``: an 8-waypoint random walk (seed 2), uniform knots;
* ``ur10``: the first 20 waypoints of examples/ur10_50_waypoints.csv, chord knots.

kinoreach's time is that of ``kr.retime(waypoints, robot)`` (spline, problem, its
certified dynamics cache, R_ε at the default ε = 1e-4, the fastest trajectory and its
check), or with ``duration=T`` (T = 1.5 × the fastest) for a trajectory of a given
duration. toppra gets the same cubic spline (``toppra.SplineInterpolator`` on the same
knots: scipy's not-a-knot ``CubicSpline``, as ``kr.JointSpline`` is) and the same
limits (``JointVelocityConstraint``, ``JointAccelerationConstraint``,
``JointTorqueConstraint`` on ``pin.rnea``), the seidel solver:

* "default grid": ``TOPPRA(...).compute_trajectory(0, 0)`` with toppra's own grid
  (``propose_gridpoints``), and ``TOPPRAsd`` with ``set_desired_duration(T)``;
* "equal accuracy": toppra on uniform grids N = 1000, 2000, 4000, ... until its
  duration Σ 2 Δs / (ṡ_i + ṡ_i+1) is within ``--accuracy`` (1e-4) of the converged
  duration (kinoreach at ε = 1e-7, whose ε term is ~1e-7); its time at that N.

All times are the least CPU time of the process over ``--repeats`` runs; the ratios
are the result (the machine is shared, so absolute times move with its load).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import kinoreach as kr

ROOT = Path(__file__).resolve().parents[1]
UR_ACCELERATION = np.array([8.0, 8.0, 8.0, 10.0, 10.0, 10.0])
PANDA_ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
LADDER = (250, 500, 1000, 2000, 4000, 8000, 16000, 32000, 64000)


def _walk(start: list[float], n: int, seed: int, step: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q0 = np.asarray(start, dtype=float)
    moves = np.vstack([np.zeros(q0.size), rng.uniform(-step, step, (n - 1, q0.size))])
    return q0 + np.cumsum(moves, axis=0)


def cases() -> dict[str, tuple[np.ndarray, kr.Robot, str]]:
    """name -> (waypoints, robot with acceleration limits, knots)."""
    ur5 = dataclasses.replace(kr.robots.ur5(), acceleration_limits=UR_ACCELERATION)
    panda = dataclasses.replace(kr.robots.load("panda"), acceleration_limits=PANDA_ACCELERATION)
    ur10 = dataclasses.replace(kr.robots.load("ur10"), acceleration_limits=UR_ACCELERATION)
    wp10 = np.loadtxt(ROOT / "examples" / "ur10_50_waypoints.csv", delimiter=",",
                      skiprows=1)[:20]
    return {"ur5": (_walk([0.0, -1.5, 1.2, -1.2, -1.5, 0.0], 10, 1, 0.4), ur5, "uniform"),
            "panda": (_walk([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8], 8, 2, 0.25), panda,
                      "uniform"),
            "ur10": (wp10, ur10, "chord")}


def best_of(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """The least CPU time of this process over ``repeats`` calls of ``fn`` (CPU time,
    not wall time: on a shared machine the wall time counts other people's work)."""
    gc.collect()
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


# ------------------------------------------------------------------ toppra
def _toppra_constraints(robot: kr.Robot) -> list[Any]:
    import pinocchio as pin
    import toppra.constraint as tc

    model = robot.model
    data = model.createData()
    lo, hi = robot.torque_limits
    v, a = robot.velocity_limits, robot.acceleration_limits

    def inv_dyn(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    return [tc.JointVelocityConstraint(np.c_[-v, v]),
            tc.JointAccelerationConstraint(np.c_[-a, a]),
            tc.JointTorqueConstraint(inv_dyn, np.c_[lo, hi], np.zeros(robot.nv))]


def _toppra_path(waypoints: np.ndarray, knots: str) -> Any:
    import toppra as ta

    return ta.SplineInterpolator(kr.JointSpline(waypoints, knots=knots).knots, waypoints)


def toppra_default(waypoints: np.ndarray, robot: kr.Robot, knots: str) -> tuple[float, int]:
    """toppra as its users call it: (duration, grid points)."""
    import toppra.algorithm as algo

    inst = algo.TOPPRA(_toppra_constraints(robot), _toppra_path(waypoints, knots),
                       solver_wrapper="seidel")
    traj = inst.compute_trajectory(0.0, 0.0)
    return float(traj.duration), int(len(inst.gridpoints))


def toppra_sd(waypoints: np.ndarray, robot: kr.Robot, knots: str, duration: float) -> float:
    """TOPPRAsd on its default grid: the duration of its trajectory."""
    import toppra.algorithm as algo

    inst = algo.TOPPRAsd(_toppra_constraints(robot), _toppra_path(waypoints, knots),
                         solver_wrapper="seidel")
    inst.set_desired_duration(duration)
    return float(inst.compute_trajectory(0.0, 0.0).duration)


def toppra_grid(waypoints: np.ndarray, robot: kr.Robot, knots: str, n: int) -> float:
    """toppra's duration on a uniform grid of n intervals."""
    import toppra.algorithm as algo

    path = _toppra_path(waypoints, knots)
    grid = np.linspace(path.path_interval[0], path.path_interval[1], n + 1)
    inst = algo.TOPPRA(_toppra_constraints(robot), path, gridpoints=grid,
                       solver_wrapper="seidel")
    _, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    return float(np.sum(2.0 * np.diff(grid) / (sd[1:] + sd[:-1])))


# ------------------------------------------------------------------ one case
def run_case(name: str, waypoints: np.ndarray, robot: kr.Robot, knots: str,
             args: argparse.Namespace) -> dict[str, Any]:
    import toppra as ta

    ta.setup_logging("WARNING")
    reps = args.repeats
    t_kr, traj = best_of(lambda: kr.retime(waypoints, robot, knots=knots), reps)
    t_tp, (d_tp, n_grid) = best_of(lambda: toppra_default(waypoints, robot, knots), reps)
    T = 1.5 * traj.duration
    t_krT, trajT = best_of(lambda: kr.retime(waypoints, robot, knots=knots, duration=T), reps)
    t_sd, d_sd = best_of(lambda: toppra_sd(waypoints, robot, knots, T), reps)
    ref = kr.retime(waypoints, robot, knots=knots, eps=1e-7).duration
    ladder = []
    for n in LADDER:
        t_n, d_n = best_of(lambda n=n: toppra_grid(waypoints, robot, knots, n),
                           1 if n > 8000 else reps)
        ladder.append((n, t_n, d_n, abs(d_n / ref - 1.0)))
        if ladder[-1][3] <= args.accuracy:
            break
    hit = next((row for row in ladder if row[3] <= args.accuracy), None)
    return {"name": name, "nv": robot.nv, "waypoints": len(waypoints), "t_kr": t_kr,
            "d_kr": traj.duration, "err_kr": abs(traj.duration / ref - 1.0), "t_tp": t_tp,
            "d_tp": d_tp, "err_tp": abs(d_tp / ref - 1.0), "n_grid": n_grid, "T": T,
            "t_krT": t_krT, "d_krT": trajT.duration, "t_sd": t_sd, "d_sd": d_sd, "ref": ref,
            "ladder": ladder, "hit": hit}


def report(rows: list[dict[str, Any]], accuracy: float) -> None:
    print(f"\nmachine: {platform.machine()} {platform.processor() or ''} "
          f"{platform.python_implementation()} {platform.python_version()}, "
          f"kinoreach engine: {'native' if kr.engine.available() else 'python'}")
    print("\nfastest, rest to rest (time: best of runs; error: duration vs converged)")
    print(f"{'case':>6} {'kinoreach':>10} {'its error':>9} {'toppra dflt':>11} {'grid':>5} "
          f"{'its error':>9} {'kr/toppra':>9} | {'toppra N @' + format(accuracy, '.0e'):>14} "
          f"{'its time':>9} {'toppra/kr':>9}")
    for r in rows:
        hit = r["hit"]
        eq = (f"{hit[0]:>14} {hit[1] * 1e3:>7.0f}ms {hit[1] / r['t_kr']:>9.1f}" if hit else
              f"{'> ' + str(r['ladder'][-1][0]):>14} {'> ' + format(r['ladder'][-1][1] * 1e3, '.0f'):>7}ms "
              f"{'> ' + format(r['ladder'][-1][1] / r['t_kr'], '.1f'):>9}")
        print(f"{r['name']:>6} {r['t_kr'] * 1e3:>8.1f}ms {r['err_kr']:>9.1e} "
              f"{r['t_tp'] * 1e3:>9.1f}ms {r['n_grid']:>5} {r['err_tp']:>9.1e} "
              f"{r['t_kr'] / r['t_tp']:>9.2f} | {eq}")
    print("\ntrajectory(duration = 1.5 x fastest)")
    print(f"{'case':>6} {'kinoreach':>10} {'its T error':>11} {'TOPPRAsd dflt':>13} "
          f"{'its T error':>11} {'kr/toppra':>9}")
    for r in rows:
        print(f"{r['name']:>6} {r['t_krT'] * 1e3:>8.1f}ms {abs(r['d_krT'] / r['T'] - 1):>11.1e} "
              f"{r['t_sd'] * 1e3:>11.1f}ms {abs(r['d_sd'] / r['T'] - 1):>11.1e} "
              f"{r['t_krT'] / r['t_sd']:>9.2f}")
    print("\ntoppra's ladder (uniform grids): N, time, duration, error vs converged")
    for r in rows:
        print(f"  {r['name']}: converged {r['ref']:.10f} s, kinoreach (eps 1e-4) "
              f"{r['d_kr']:.10f} s, toppra default grid {r['d_tp']:.10f} s")
        for n, t_n, d_n, e_n in r["ladder"]:
            print(f"    N = {n:>6}  {t_n * 1e3:>8.1f} ms  {d_n:.10f} s  {e_n:.2e}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="best of this many runs")
    ap.add_argument("--accuracy", type=float, default=1e-4,
                    help="relative duration error of the equal-accuracy comparison")
    ap.add_argument("--quick", action="store_true", help="one repeat")
    ap.add_argument("--case", action="append", choices=("ur5", "panda", "ur10"),
                    help="only these cases (repeatable)")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats = 1
    rows = []
    for name, (wp, robot, knots) in cases().items():
        if args.case and name not in args.case:
            continue
        print(f"{name} ...", flush=True)
        rows.append(run_case(name, wp, robot, knots, args))
    report(rows, args.accuracy)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
