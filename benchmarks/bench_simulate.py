"""Closed-loop and CLI wall times (issue #13): ``python benchmarks/bench_simulate.py``.

Prints, for the README's UR5 run (``kinoreach demo``: x0 = (0.1, 2), target
{0.9} × [2, 4], ε = 0.01) and the corpus's 50-waypoint UR10 spline with uniform knots
(torque limits, {1} × [0, 0.01], ε = 1e-3, from rest), the time of ``simulate`` with
``method="time"`` (DOP853) and ``method="collocation"`` on each engine (``"python"``,
the NumPy reference, and ``"native"`` where ``kinoreach._core`` is built; best of
``--repeat``), that time over one Python ``pin.rnea`` call per output sample (issue
#23's goal: <= 5x), the controller's knots, the evaluations and the final state of both; then the wall time of
``kinoreach solve benchmarks/cli/ur10_uniform.toml`` with and without figures (fresh
interpreters, imports included) and the phases result.json records. ``--corpus`` runs
every corpus case from rest (ε = 1e-3) instead of the UR10 one alone. The machine's
load average is printed with them: on a shared machine the times scale with it.
No assertions: a benchmark, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import kinoreach as kr

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import corpus  # noqa: E402


def _cases(all_corpus: bool) -> list[tuple[str, kr.Problem, kr.ReachAvoidSet, list[float]]]:
    from kinoreach.io.problem_file import build, load_problem_file

    data = Path(kr.__file__).resolve().parent / "data" / "ur5.toml"
    b = build(load_problem_file(data))
    ur5 = kr.reach_avoid_set(b.problem, b.target, b.eps)
    out = [("ur5 demo", b.problem, ur5, [0.1, 2.0])]
    names = [c.name for c in corpus.cases()] if all_corpus else ["ur10_uniform"]
    for name in names:  # from rest, eps = 1e-3
        c = corpus.build(corpus.case_by_name(name))
        problem = c.problem()
        out.append((name, problem, kr.reach_avoid_set(problem, c.target, 1e-3), [0.0, 0.0]))
    return out


def _rnea_call(problem: kr.Problem) -> float:
    """Seconds of one Python ``pin.rnea`` call on the problem's robot (best of 7)."""
    import timeit

    import numpy as np
    import pinocchio as pin

    model = problem.robot.model
    data = model.createData()
    q, v, a = (np.full(model.nv, 0.3) for _ in range(3))
    return min(timeit.repeat(lambda: pin.rnea(model, data, q, v, a), number=20_000,
                             repeat=7)) / 20_000


def _on_engine(ctrl, engine: str):
    """The same controller table evaluated by ``engine``."""
    from kinoreach.motion.control import ActuationController

    return ActuationController(s=ctrl.s, upper_sq=ctrl.upper_sq, lower_sq=ctrl.lower_sq,
                               band=ctrl.band, upper_slope=ctrl.upper_slope,
                               lower_slope=ctrl.lower_slope, engine=engine)


def closed_loop(repeat: int, all_corpus: bool) -> None:
    from kinoreach import engine

    engines = ["python"] + (["native"] if engine.available() else [])
    print(f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores); engines "
          f"{', '.join(engines)}; 'x rnea': the time over one Python pin.rnea call per "
          "output sample (1 kHz)")
    print(f"{'case':14s} {'method':12s} {'engine':7s} {'time s':>8s} {'x rnea':>7s} "
          f"{'knots':>7s} {'status':8s} {'t_final':>19s} {'sd(c)':>19s}")
    for name, problem, ras, x0 in _cases(all_corpus):
        table = ras.controller()
        rnea = _rnea_call(problem)
        for method, eng in [("time", "auto")] + [("collocation", e) for e in engines]:
            ctrl = _on_engine(table, eng)  # the reference's run: its controller too
            best = float("inf")
            for _ in range(repeat):
                t0 = time.perf_counter()
                run = kr.simulate(problem, ctrl, x0, ras.target, method=method, engine=eng)
                best = min(best, time.perf_counter() - t0)
            ratio = best / (rnea * run.t.size)
            print(f"{name:14s} {method:12s} {eng:7s} {best:8.3f} {ratio:7.0f} "
                  f"{ctrl.s.size:7d} {run.status:8s} {run.t_final!r:>19} "
                  f"{float(run.sd[-1])!r:>19}")


def cli(repeat: int) -> None:
    problem = HERE / "cli" / "ur10_uniform.toml"
    print(f"\nkinoreach solve {problem.relative_to(HERE.parent)} (load average "
          f"{os.getloadavg()[0]:.2f})")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for flags in ([], ["--no-figures"]):
        best, phases = float("inf"), {}
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as out:
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "kinoreach", "solve", str(problem),
                                "--out", out, "--quiet", *flags], check=True, env=env)
                wall = time.perf_counter() - t0
                if wall < best:
                    best = wall
                    phases = json.loads((Path(out) / "result.json").read_text())["timings_s"]
        what = "without figures" if flags else "with figures   "
        print(f"  {what} {best:6.2f} s wall; " +
              ", ".join(f"{k} {v:.2f} s" for k, v in phases.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-cli", action="store_true")
    ap.add_argument("--corpus", action="store_true",
                    help="every corpus case from rest (eps 1e-3), not only ur10_uniform")
    args = ap.parse_args()
    closed_loop(args.repeat, args.corpus)
    if not args.no_cli:
        cli(args.repeat)


if __name__ == "__main__":
    main()
