"""kinoreach against toppra at equal accuracy on the paper's UR5 case, plus controller
timings and scaling. Run: pip install ".[bench]" && python benchmarks/bench_toppra.py

Accuracy of a set = max |Z_u(s) - reference(s)| over the reference grid on
s in [0, 0.89]. The reference is toppra's controllable set at N = 96000 with the
O(1/N) term removed by Richardson extrapolation against N = 48000 (both printed).
toppra is compared at its own grid points, so its grid sizes are divisors of 96000;
the smallest one at least as accurate as kinoreach gives the ratio, and the
crossing is also interpolated (toppra's error scales with 1/N, its time with N: the
median time per grid point of the ladder) for a conservative ratio at the exact
equal-accuracy grid size.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import kinoreach as kr
from oracle.toppra_oracle import controllable_sets

Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
TARGET = kr.Target(0.9, 2.0, 4.0)
S_EVAL = 0.89


def ur5_problem(robot=None):
    return kr.Problem(robot or kr.robots.ur5(), kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)


def best_of(fn, repeats):
    """Best wall time of ``repeats`` calls, after collecting the garbage earlier
    measurements left (toppra's N = 96000 reference leaves a large heap)."""
    gc.collect()
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


REF_N = 96000
LADDER = (1000, 2000, 4000, 8000, 12000, 16000, 19200, 24000, 32000, 48000)


def reference(robot):
    """toppra at N = REF_N and REF_N / 2; their Richardson extrapolation (toppra's sets
    converge as O(1/N)) is the reference, the REF_N grid its support."""
    problem = ur5_problem(robot)
    g, _, hi = controllable_sets(problem, REF_N, TARGET.s, TARGET.sd_min, TARGET.sd_max)
    g2, _, hi2 = controllable_sets(problem, REF_N // 2, TARGET.s, TARGET.sd_min, TARGET.sd_max)
    shared = np.arange(g.size) % 2 == 0
    ref = hi.copy()
    ref[shared] = 2 * hi[shared] - hi2  # exact at the shared points
    mask = (g <= S_EVAL) & shared
    change = float(np.abs(hi[shared] - hi2)[g2 <= S_EVAL].max())
    return g[mask], ref[mask], change, float(np.abs(ref - hi)[mask].max())


def error_against(ref_s, ref_hi, fn_s):
    return float(np.abs(fn_s(ref_s) - ref_hi).max())


def bench_kinoreach(robot, eps, repeats, ref_s, ref_hi):
    def run():
        problem = ur5_problem(robot)
        ras = kr.reach_avoid_set(problem, TARGET, eps=eps)
        return problem, ras
    t, (problem, ras) = best_of(run, repeats)
    return t, error_against(ref_s, ref_hi, ras.upper), 3 * ras.n_evaluations, ras


def bench_toppra(robot, n, repeats, ref_s, ref_hi):
    """toppra's own grid values, compared at its grid points (no interpolation)."""
    if REF_N % n:
        raise ValueError(f"toppra grid size {n} does not divide the reference's {REF_N}")

    def run():
        return controllable_sets(ur5_problem(robot), n, TARGET.s, TARGET.sd_min, TARGET.sd_max)
    t, (g, _, hi) = best_of(run, repeats)
    on = np.isin(np.round(ref_s * REF_N / TARGET.s).astype(int),
                 np.round(g * REF_N / TARGET.s).astype(int))
    vals = np.interp(ref_s[on], g, hi)
    return t, float(np.abs(vals - ref_hi[on]).max())


def controller_timings(ras):
    ctrl = ras.controller()
    n1 = 20000
    single = min(timeit.repeat(lambda: ctrl(0.5, 2.0), number=n1, repeat=5)) / n1
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 0.9, 100000)
    sd = rng.uniform(0, 5, 100000)
    vec = min(timeit.repeat(lambda: ctrl(s, sd), number=5, repeat=5)) / 5 / s.size
    return single, vec


def scaling_joints(repeats):
    rows = []
    cases = [("planar2r", kr.robots.planar2r(), ([0.3, 0.2], [1.4, -0.9])),
             ("ur5", kr.robots.ur5(), (Q0, np.zeros(6))),
             ("xarm7", kr.robots.load("xarm7"),
              (np.full(7, 0.3), np.array([-0.6, 0.5, -0.4, 0.8, -0.5, 0.7, -0.9])))]
    for name, robot, (a, b) in cases:
        problem = kr.Problem(robot, kr.JointLine(a, b), joint_velocity_limits=None)
        cu = problem.velocity_limit([0.9])[0]
        target = kr.Target(0.9, 0.3 * cu, 0.6 * cu)
        t, ras = best_of(lambda: kr.reach_avoid_set(kr.Problem(robot, kr.JointLine(a, b),
                                                               joint_velocity_limits=None), target,
                                                   eps=1e-4), repeats)
        rows.append((name, robot.nv, t, 3 * ras.n_evaluations))
    return rows


def scaling_pieces(repeats):
    robot = kr.robots.ur5()
    rows = []
    rng = np.random.default_rng(7)
    for pieces in (2, 8, 32):
        s = np.linspace(0, 1, pieces + 1)
        line = np.outer(1 - s, Q0)
        wp = line + 0.15 * rng.standard_normal(line.shape) * np.sin(np.pi * s)[:, None]
        path = kr.JointSpline(wp)
        problem = kr.Problem(robot, path, joint_velocity_limits=None)
        cu = problem.velocity_limit([0.9])[0]
        target = kr.Target(0.9, 0.3 * cu, 0.6 * cu)
        t, ras = best_of(lambda: kr.reach_avoid_set(kr.Problem(robot, path,
                                                               joint_velocity_limits=None), target, eps=1e-4),
                         repeats)
        rows.append((pieces, t, 3 * ras.n_evaluations, ras.interval_counts()["upper"]["out"]))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10,
                    help="best of this many runs for kinoreach and for each toppra grid")
    ap.add_argument("--eps", type=float, default=1e-4)
    args = ap.parse_args(argv)
    robot = kr.robots.ur5()
    print(f"reference: toppra controllable sets, N = {REF_N} ...", flush=True)
    ref_s, ref_hi, change, correction = reference(robot)
    print(f"  max |sd_{REF_N} - sd_{REF_N // 2}| = {change:.2e}; Richardson correction applied "
          f"to the N = {REF_N} set: {correction:.2e} (what is left is O(1/N^2) where the set "
          "is smooth)")
    _, e_k, rnea, _ = bench_kinoreach(robot, args.eps, 1, ref_s, ref_hi)
    print(f"kinoreach eps={args.eps:g}: error {e_k:.6e}, RNEA evaluations {rnea}")
    print(f"{'toppra N':>10} {'time ms':>10} {'error':>11}")
    rows = []
    for n in LADDER:
        t_t, e_t = bench_toppra(robot, n, args.repeats, ref_s, ref_hi)
        print(f"{n:>10} {t_t * 1e3:10.2f} {e_t:11.4e}")
        rows.append((n, t_t, e_t))
        if e_t <= e_k:
            break
    # timed after the ladder: for some seconds after the N = 96000 reference both
    # tools run up to 1.5x slower on this machine (the ladder's first rows show it)
    t_k, _, _, ras = bench_kinoreach(robot, args.eps, args.repeats, ref_s, ref_hi)
    print(f"kinoreach eps={args.eps:g}: {t_k * 1e3:.2f} ms (best of {args.repeats}, a fresh "
          "Problem each run)")
    n, t_t, e_t = rows[-1]
    if e_t > e_k:
        print(f"no toppra grid up to N={n} reached kinoreach's accuracy")
    else:
        print(f"equal accuracy: toppra N={n} {t_t * 1e3:.2f} ms (error {e_t:.4e}) vs kinoreach "
              f"{t_k * 1e3:.2f} ms (error {e_k:.4e}): ratio t_toppra/t_kinoreach = "
              f"{t_t / t_k:.2f}")
        if len(rows) > 1:
            n0, _, e0 = rows[-2]
            n_star = n0 * e0 / e_k  # error ~ 1/N: the grid size where toppra's error = e_k
            # toppra's time is linear in N: the median time per grid point of the
            # ladder (N >= 4000) is robust to one slow run on a shared machine
            per_point = float(np.median([tt / nn for nn, tt, _ in rows if nn >= 4000]))
            t_star = n_star * per_point
            print(f"  interpolated crossing: N = {n_star:.0f}, {t_star * 1e3:.2f} ms "
                  f"({per_point * 1e6:.2f} us per grid point): conservative ratio = "
                  f"{t_star / t_k:.2f}")
    single, vec = controller_timings(ras)
    print(f"controller: {single * 1e6:.2f} us per single-state call, {vec * 1e6:.4f} us per "
          "state vectorised (1e5 states)")
    print(f"{'robot':>10} {'joints':>7} {'time ms':>10} {'RNEA':>8}")
    for name, nv, t, n in scaling_joints(max(1, args.repeats // 2)):
        print(f"{name:>10} {nv:>7} {t * 1e3:10.2f} {n:>8}")
    print(f"{'pieces':>10} {'time ms':>10} {'RNEA':>8} {'I_out':>6}")
    for pieces, t, n, nout in scaling_pieces(max(1, args.repeats // 2)):
        print(f"{pieces:>10} {t * 1e3:10.2f} {n:>8} {nout:>6}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
