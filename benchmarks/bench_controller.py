"""One call of the Theorem 1 controller and a batch of states (issue #23):
``python benchmarks/bench_controller.py``.

On the controller of the corpus's UR10 spline (uniform knots, ε = 1e-3, the table
``ras.controller()`` builds), prints the time of one call λ(s, ṡ) from Python against
one ``math.hypot`` call, and of a batch of ``--states`` states (sorted in s, as a run
asks, and scattered) per state against what ``np.interp`` pays per point on a table of
as many knots, for the NumPy reference (``engine="python"``) and the compiled engine
(``engine="native"``, where ``kinoreach._core`` is built); best of ``--repeat``. The
goals of issue #23: one call <= 20x ``math.hypot``, a batch <= 3x ``np.interp``.
The machine's load average is printed with them. No assertions: a benchmark.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import timeit
from pathlib import Path

import numpy as np

import kinoreach as kr
from kinoreach import engine
from kinoreach.motion.control import ActuationController

sys.path.insert(0, str(Path(__file__).resolve().parent))

import corpus


def _best(fn, number: int, repeat: int) -> float:
    """Seconds per call, best of ``repeat`` runs of ``number`` calls."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    built = corpus.build(corpus.case_by_name("ur10_uniform"))
    problem = built.problem()
    ctrl = kr.reach_avoid_set(problem, built.target, 1e-3).controller()
    kw = dict(s=ctrl.s, upper_sq=ctrl.upper_sq, lower_sq=ctrl.lower_sq, band=ctrl.band,
              upper_slope=ctrl.upper_slope, lower_slope=ctrl.lower_slope)
    engines = ["python"] + (["native"] if engine.available() else [])
    ctrls = {name: ActuationController(**kw, engine=name) for name in engines}

    rng = np.random.default_rng(0)
    n = args.states
    s_sorted = np.sort(rng.uniform(ctrl.s[0], ctrl.s[-1], n))
    zu, zl = ctrls["python"].inner_boundaries(s_sorted)
    sd_sorted = zl + rng.uniform(-0.2, 1.2, n) * (zu - zl)
    order = rng.permutation(n)
    batches = {"sorted": (s_sorted, sd_sorted),
               "scattered": (s_sorted[order], sd_sorted[order])}
    xp = np.linspace(ctrl.s[0], ctrl.s[-1], ctrl.s.size)
    fp = np.sin(xp)

    print(f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores); "
          f"UR10 controller, {ctrl.s.size} knots; {n} states per batch")
    hypot = _best(lambda: math.hypot(0.3, 0.4), 200_000, args.repeat)
    print(f"math.hypot            {hypot * 1e9:8.0f} ns per call")
    interp = {k: _best(lambda s=s: np.interp(s, xp, fp), 20, args.repeat) / n
              for k, (s, _) in batches.items()}
    for k, v in interp.items():
        print(f"np.interp {k:11s} {v * 1e9:8.1f} ns per point")
    print(f"\n{'engine':8s} {'one call':>10s} {'/ hypot':>8s}   " +
          "   ".join(f"{k + ' /state':>17s} {'/ interp':>8s}" for k in batches))
    for name, c in ctrls.items():
        one = _best(lambda c=c: c(0.5, 1.0), 50_000, args.repeat)
        row = f"{name:8s} {one * 1e9:7.0f} ns {one / hypot:7.1f}x   "
        cells = []
        for k, (s, sd) in batches.items():
            per = _best(lambda c=c, s=s, sd=sd: c(s, sd), 10, args.repeat) / n
            cells.append(f"{per * 1e9:14.1f} ns {per / interp[k]:7.1f}x")
        print(row + "   ".join(cells))
    if "native" in ctrls:
        s, sd = batches["scattered"]
        same = np.array_equal(ctrls["python"](s, sd), ctrls["native"](s, sd))
        print(f"\nnative == python on the batch (bit for bit): {same}")


if __name__ == "__main__":
    main()
