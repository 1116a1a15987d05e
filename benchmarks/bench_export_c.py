"""What one call of the exported C controller costs (kinoreach.io.export_c), against
one Python call of the same controller and math.hypot, in the same run.

    python benchmarks/bench_export_c.py [--calls N]

Compiles the header with the system C compiler (-O2) and times N calls of
P_lambda, P_sdd and P_joint_command on states spread over R_eps of the paper's UR5
problem (each call's result is summed, so the compiler cannot drop it).
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import tempfile
import timeit
from pathlib import Path

import numpy as np

import kinoreach as kr
from kinoreach.io.export_c import export_c

TIMER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "controller.h"
static double now(void) {
    struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec;
}
int main(int argc, char **argv) {
    long n = atol(argv[1]), i; double acc = 0.0, q[kr_NV], qd[kr_NV], qdd[kr_NV], t0, t1, t2, t3;
    double *s = malloc(sizeof(double) * 4096), *sd = malloc(sizeof(double) * 4096);
    for (i = 0; i < 4096; ++i) { if (scanf("%lf %lf", &s[i], &sd[i]) != 2) return 1; }
    t0 = now(); for (i = 0; i < n; ++i) acc += kr_lambda(s[i & 4095], sd[i & 4095]);
    t1 = now(); for (i = 0; i < n; ++i) acc += kr_sdd(s[i & 4095], sd[i & 4095]);
    t2 = now();
    for (i = 0; i < n; ++i) { kr_joint_command(s[i & 4095], sd[i & 4095], q, qd, qdd); acc += qdd[0]; }
    t3 = now();
    printf("%.3f %.3f %.3f %g\n", 1e9 * (t1 - t0) / n, 1e9 * (t2 - t1) / n, 1e9 * (t3 - t2) / n, acc);
    return 0;
}
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2_000_000)
    args = ap.parse_args()
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("no C compiler")
    q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
    problem = kr.Problem(kr.robots.ur5(), kr.JointLine(q0, np.zeros(6)), joint_velocity_limits=None)
    ras = kr.reach_avoid_set(problem, kr.Target(0.9, 2.0, 4.0), eps=0.01)
    rng = np.random.default_rng(0)
    s = rng.uniform(ras.s_min, 0.9, 4096)
    sd = ras.lower(s) + rng.uniform(0, 1, 4096) * (ras.upper(s) - ras.lower(s))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        ctrl = export_c(ras, folder / "controller.h", prefix="kr")
        (folder / "timer.c").write_text(TIMER)
        subprocess.run([cc, "-std=gnu99", "-O2", "timer.c", "-o", "timer", "-lm"], cwd=folder,
                       check=True)
        states = "\n".join(f"{float(a)!r} {float(b)!r}" for a, b in zip(s, sd))
        out = subprocess.run([str(folder / "timer"), str(args.calls)], input=states, text=True,
                             capture_output=True, check=True).stdout.split()
    lam_c, sdd_c, cmd_c = (float(v) for v in out[:3])
    n = 20000
    py = timeit.timeit(lambda: [ctrl(float(a), float(b)) for a, b in zip(s[:100], sd[:100])],
                       number=n // 100) / n * 1e9
    hyp = timeit.timeit(lambda: math.hypot(3.0, 4.0), number=200000) / 200000 * 1e9
    print(f"exported controller ({ctrl.s.size} knots), per call:")
    print(f"  C  P_lambda        {lam_c:8.1f} ns")
    print(f"  C  P_sdd           {sdd_c:8.1f} ns")
    print(f"  C  P_joint_command {cmd_c:8.1f} ns")
    print(f"  Python controller  {py:8.1f} ns  ({py / lam_c:.0f}x P_lambda)")
    print(f"  math.hypot         {hyp:8.1f} ns")


if __name__ == "__main__":
    main()
