"""CPU time of reach_avoid_set on three cases (issue #13).

time.process_time, best of REPEATS, a fresh Problem each run (the machine may be
shared): the UR5 paper line at eps 1e-4 and the corpus cases ur10_chord / xarm7_8 at
eps 1e-3. Optionally saves Z_u and Z_l on 2001 points of [0, c] to compare trees.

Run: python benchmarks/bench_cpu.py [REPEATS [OUT.json [CASES]]]   (CASES: ur5,ur10_chord,xarm7_8)
"""

from __future__ import annotations

import gc
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import corpus

import kinoreach as kr

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


def case(name: str):
    """(make a fresh problem, target, eps) of a case."""
    if name == "ur5":
        return (lambda: kr.Problem(kr.robots.ur5(), kr.JointLine(UR5_Q0, np.zeros(6)),
                                   joint_velocity_limits=None),
                kr.Target(0.9, 2.0, 4.0), 1e-4)
    built = corpus.build(corpus.case_by_name(name))
    return built.problem, built.target, 1e-3


def main() -> None:
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    out = sys.argv[2] if len(sys.argv) > 2 else None
    names = sys.argv[3].split(",") if len(sys.argv) > 3 else ["ur5", "ur10_chord", "xarm7_8"]
    res = {}
    for name in names:
        make, target, eps = case(name)
        times = []
        for _ in range(reps):
            problem = make()
            gc.collect()
            t0 = time.process_time()
            ras = kr.reach_avoid_set(problem, target, eps=eps)
            times.append(time.process_time() - t0)
        s = np.linspace(0.0, target.s, 2001)
        res[name] = {"best": min(times), "times": times,
                     "upper": np.nan_to_num(ras.upper(s), nan=-1.0).tolist(),
                     "lower": np.nan_to_num(ras.lower(s), nan=-1.0).tolist()}
        print(f"{name:12s} eps={eps:g} best={min(times):.3f} s  all={[round(t, 3) for t in times]}",
              flush=True)
    if out:
        with open(out, "w") as fh:
            json.dump(res, fh)


if __name__ == "__main__":
    main()
