"""Throughput of ``kinoreach batch``: 200 planar-2R jobs (the Fig. 1 demo swept over
target.sd_max and solver.eps) on 1 and 2 Dask workers, and the engine's per-job
overhead against the same jobs solved in a plain loop; with ``--corpus``, the whole
command on the benchmark corpus.

Run: python benchmarks/bench_batch.py [--jobs 200] [--workers 1,2]
     python benchmarks/bench_batch.py --corpus 10 [--workers 1,2] [--repeat 3]

``--corpus N`` writes the corpus cases (benchmarks/corpus.py: the UR5 paper line, the
UR10, xArm7 and Panda planner splines, the planar 2R arc) as problem tables, each
swept over N values of solver.eps from 1e-2 to 1e-3 (7 N jobs, each robot built once
per worker), and times ``python -m kinoreach batch JOBS.jsonl --workers W`` as a
user runs it, start-up and exit included: problems per second per core (jobs /
wall / W, which needs a free core per worker) and problems per CPU-second of all its
processes (which does not depend on how busy the machine is), against the plain loop
of the same jobs in one process (:func:`kinoreach.app.batch.solve_table` with a
problem cache, imports excluded): the floor the jobs themselves set. A timeline run
in this process then says where a batch's time goes: until the first result
(imports, cluster and job-process start-up), the jobs as the job process timed them,
and the rest (the pipe, JSON, Dask and the result files).

Each cluster is started and warmed (its job processes started, the robot built)
before the timed batch, so the times below are the steady state of a batch; the
start-up is printed on its own. The plain loop calls the function the workers run
(:func:`kinoreach.app.batch.solve_table`) with the same problem cache, in this process,
and writes nothing; "fresh" builds a new problem for every job (what separate
``kinoreach solve`` runs would compute, without their file output). The overhead
per job is (wall time on 1 worker - plain loop) / jobs: task scheduling, the pipe to
the worker's job process, JSON, and the atomic write (with fsync) of each result.

On a shared machine wall times measure the other load as much as the engine, so the
CPU time is also counted: of this process (client and scheduler), the worker and
nanny processes and the workers' job processes, against the CPU time of the plain
loop. That overhead does not depend on how busy the machine is; the throughput
ratio does (it needs a free core per worker), so the plain loop is also run split
over 2 processes at once: the ratio the machine itself allows, without Dask.
"""

from __future__ import annotations

import argparse
import copy
import logging
import os
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

import kinoreach as kr
from kinoreach import batch
from kinoreach.io.problem_file import build, parse_problem

DEMO = Path(kr.__file__).parent / "data" / "planar2r.toml"


def sweep(n: int, sd_lo: float = 0.6, sd_hi: float = 4.0) -> list[dict]:
    """n jobs: the demo over a grid of target.sd_max x solver.eps (all feasible)."""
    base = tomllib.loads(DEMO.read_text())
    n_eps = 10 if n % 10 == 0 else 1
    tables = []
    for sd in np.linspace(sd_lo, sd_hi, n // n_eps):
        for eps in np.logspace(-2, -4, n_eps):
            t = copy.deepcopy(base)
            t["target"]["sd_max"] = float(sd)
            t["solver"]["eps"] = float(eps)
            tables.append(t)
    return tables


def plain_loop(tables: list[dict]) -> tuple[float, float, float]:
    """Seconds for the jobs in one process: with the workers' cache (wall and CPU),
    and fresh (wall)."""
    cache = batch.ModelCache()
    t0, c0 = time.perf_counter(), time.process_time()
    records = [batch.solve_table(t, cache=cache) for t in tables]
    t_loop, c_loop = time.perf_counter() - t0, time.process_time() - c0
    assert all(r["status"] == "ok" for r in records), {r["status"] for r in records}
    t0 = time.perf_counter()
    for t in tables:
        b = build(parse_problem(t, "<bench>"))
        kr.reach_avoid_set(b.problem, b.target, b.eps, options=b.options, n_scan=b.n_scan)
    return t_loop, c_loop, time.perf_counter() - t0


def parallel_loop(n: int, k: int) -> float:
    """Wall seconds for the n jobs split over k processes running the plain loop at
    once (each process warms its imports and cache first, untimed)."""
    cmd = [sys.executable, __file__, "--jobs", str(n), "--_part"]
    procs = [subprocess.Popen([*cmd, f"{i}/{k}"], stdout=subprocess.PIPE, text=True)
             for i in range(k)]
    outs = [p.communicate()[0] for p in procs]
    starts, ends = zip(*(map(float, o.split()) for o in outs))
    return max(ends) - min(starts)


def _part(n: int, spec: str) -> None:
    """The body of one process of :func:`parallel_loop`: prints its start and end."""
    i, k = map(int, spec.split("/"))
    tables = sweep(n)[i::k]
    cache = batch.ModelCache()
    batch.solve_table(tables[0], cache=cache)
    time.sleep(0.5)  # let the other processes finish their imports
    t0 = time.time()
    for t in tables:
        batch.solve_table(t, cache=cache)
    print(t0, time.time())


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU time of these processes (those still alive)."""
    import psutil

    total = 0.0
    for pid in pids:
        try:
            t = psutil.Process(pid).cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


def engine_pids() -> dict[str, list[int]]:
    """The processes of the engine by depth below this one: this process (client,
    scheduler and the nannies, which LocalCluster runs in it), the workers, and the
    workers' job processes."""
    import psutil

    names = ["client, scheduler, nannies", "workers", "job processes"]
    out: dict[str, list[int]] = {name: [] for name in names}
    level = [psutil.Process()]
    for name in names:
        out[name] = [p.pid for p in level]
        level = [c for p in level for c in p.children()]
    return out


def on_cluster(tables: list[dict], workers: int, tmp: Path) -> dict[str, float]:
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        warm = sweep(2 * workers, 0.5, 0.55)  # not among the timed jobs
        batch.run(warm, tmp / f"warm{workers}", client=client)
        t_start = time.perf_counter() - t0
        pids = engine_pids()
        c0 = {k: cpu_seconds(v) for k, v in pids.items()}
        t0 = time.perf_counter()
        rep = batch.run(tables, tmp / f"w{workers}", client=client)
        wall = time.perf_counter() - t0
        parts = {k: cpu_seconds(v) - c0[k] for k, v in pids.items()}
    assert rep.computed == len(tables) and rep.counts["ok"] == len(tables), rep.counts
    busy = sum(r.time for r in rep.results.values())
    return {"start": t_start, "wall": wall, "busy": busy, "cpu": sum(parts.values()),
            "parts": parts}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--corpus", type=int, default=None, metavar="N",
                    help="the whole command on the corpus, N eps values per case")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the command (--corpus)")
    ap.add_argument("--_part", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._part:
        _part(args.jobs, args._part)
        return
    if args.corpus is not None:
        corpus_main(args.corpus, [int(w) for w in args.workers.split(",")], args.repeat)
        return
    counts = [int(w) for w in args.workers.split(",")]
    tables = sweep(args.jobs)
    n = len(tables)
    print(f"kinoreach {kr.__version__}, {n} jobs (planar 2R demo, sd_max x eps sweep), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    plain_loop(tables[:5])  # warm the imports and the caches of this process
    t_loop, c_loop, t_fresh = plain_loop(tables)
    t_par = parallel_loop(n, 2)
    rows = [("plain loop (cached problem)", "-", t_loop, c_loop),
            ("plain loop (fresh problem)", "-", t_fresh, float("nan")),
            ("plain loop in 2 processes at once", "-", t_par, float("nan"))]
    runs = {}
    with tempfile.TemporaryDirectory() as d:
        for w in counts:
            runs[w] = on_cluster(tables, w, Path(d))
            rows.append((f"kinoreach batch (start-up {runs[w]['start']:.1f} s)", str(w),
                         runs[w]["wall"], runs[w]["cpu"]))
    print(f"\n{'engine':<36}{'workers':>8}{'wall (s)':>10}{'jobs/s':>9}{'ms/job':>9}"
          f"{'CPU ms/job':>12}")
    for name, w, t, c in rows:
        print(f"{name:<36}{w:>8}{t:>10.2f}{n / t:>9.1f}{1e3 * t / n:>9.2f}{1e3 * c / n:>12.2f}")
    for w, r in runs.items():
        print(f"\n{w} worker(s): per-job overhead of the engine against the plain loop: "
              f"wall {1e3 * (r['wall'] - t_loop) / n:.2f} ms (meaningful on 1 worker), "
              f"CPU {1e3 * (r['cpu'] - c_loop) / n:.2f} ms; "
              f"job time measured in the workers {1e3 * r['busy'] / n:.2f} ms/job")
        print("  CPU ms/job by process: " + ", ".join(
            f"{k} {1e3 * v / n:.2f}" for k, v in r["parts"].items()))
    if 1 in runs and 2 in runs:
        print(f"throughput ratio 2 workers / 1 worker: {runs[1]['wall'] / runs[2]['wall']:.2f} "
              f"(the machine allows {t_loop / t_par:.2f}: 2 plain-loop processes / 1)")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


# ---------------------------------------------------------------- the corpus
def corpus_tables(n: int) -> list[dict]:
    """The corpus cases as problem tables, each swept over ``n`` values of solver.eps
    (1e-2 to 1e-3). The Panda's finger joints, which the corpus path holds still,
    are left to the problem file's default (locked), so its waypoints drop them."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import corpus

    tables = []
    for case in corpus.cases():
        if case.path == "arc":
            base = copy.deepcopy(corpus._arc_spec())
            base.pop("simulate", None)
        else:
            assert case.file is not None
            names, wp = corpus.read_csv(corpus.CORPUS_DIR / case.file)
            keep = [k for k, name in enumerate(names) if "finger" not in name]
            wp = wp[:, keep]
            path = ({"kind": "line", "start": wp[0].tolist(), "end": wp[-1].tolist()}
                    if case.path == "line" else
                    {"kind": "spline", "waypoints": wp.tolist(), "knots": case.knots})
            limits: dict = {"joint_velocity": "robot" if case.joint_velocity_limits else "none"}
            if case.joint_acceleration_limits is not None:
                limits["joint_acceleration"] = [case.joint_acceleration_limits[k] for k in keep]
            base = {"robot": {"name": case.robot}, "path": path, "limits": limits,
                    "target": dict(zip(("s", "sd_min", "sd_max"), case.target)),
                    "solver": {}}
        for eps in np.logspace(-2, -3, n):
            table = copy.deepcopy(base)
            table.setdefault("solver", {})["eps"] = float(eps)
            tables.append(table)
    return tables


def _children_cpu() -> float:
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def command_run(jobs: Path, out: Path, workers: int) -> tuple[float, float, dict]:
    """Wall and CPU seconds of one ``kinoreach batch`` command (all its processes),
    and its --json summary."""
    import json
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(kr.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])}
    c0, t0 = _children_cpu(), time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "kinoreach", "batch", str(jobs), "--out",
                           str(out), "--workers", str(workers), "--json", "--quiet"],
                          capture_output=True, text=True, env=env, check=True)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    return wall, cpu, json.loads(done.stdout)


def timeline(tables: list[dict], out: Path, workers: int) -> dict[str, float]:
    """Where the time of one batch goes, seen from this process (its imports already
    done): until the first result, the jobs' own time and the rest."""
    seen: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    rep = batch.run(tables, out, workers=workers,
                    on_result=lambda r: seen.append((time.perf_counter() - t0, r.time)))
    wall = time.perf_counter() - t0
    assert rep.counts["ok"] == len(tables), rep.counts
    first = seen[0][0] - seen[0][1]  # before the first job started
    jobs = sum(t for _, t in seen)
    return {"wall": wall, "start": first, "jobs": jobs,
            "rest": wall - first - jobs / workers}


def corpus_main(n: int, counts: list[int], repeat: int) -> None:
    import json

    tables = corpus_tables(n)
    print(f"kinoreach {kr.__version__}, corpus: {len(tables)} jobs (7 cases x {n} eps), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    warm = batch.ModelCache()
    for t in tables[::n]:  # warm the imports (one job per case)
        batch.solve_table(t, cache=warm)
    cache = batch.ModelCache()
    c0, t0 = time.process_time(), time.perf_counter()
    records = [batch.solve_table(t, cache=cache) for t in tables]
    t_loop, c_loop = time.perf_counter() - t0, time.process_time() - c0
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records
                                                      if r["status"] != "ok"]
    n_jobs = len(tables)
    print(f"plain loop (one process, imports excluded): wall {t_loop:.2f} s, CPU "
          f"{c_loop:.2f} s: {n_jobs / c_loop:.1f} problems per CPU-second")
    print(f"\n{'workers':>8}{'wall (s)':>10}{'CPU (s)':>9}{'problems/s/core':>17}"
          f"{'problems/CPU-s':>16}")
    with tempfile.TemporaryDirectory() as d:
        jobs = Path(d) / "corpus.jsonl"
        jobs.write_text("".join(json.dumps(t) + "\n" for t in tables))
        for w in counts:
            for _ in range(repeat):
                wall, cpu, summary = command_run(jobs, Path(d) / "out", w)
                assert summary["counts"]["ok"] == n_jobs, summary["counts"]
                print(f"{w:>8}{wall:>10.2f}{cpu:>9.2f}{n_jobs / wall / w:>17.2f}"
                      f"{n_jobs / cpu:>16.2f}")
        for w in counts:
            tl = timeline(tables, Path(d) / f"timeline{w}", w)
            print(f"\ntimeline on {w} worker(s): {tl['wall']:.2f} s; until the first result "
                  f"{tl['start']:.2f} s, the jobs {tl['jobs']:.2f} s of job-process time, "
                  f"the rest {tl['rest']:.2f} s ({1e3 * tl['rest'] / n_jobs:.1f} ms per job)")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
