"""Stress test: the Theorem 1 closed loop on random planner-like joint splines.

The paths, targets and seed are those of ``stress_planner_paths.py`` (imported, so a
path index names the same path in both scripts). For every solved case (eps 1e-2
and 1e-3 by default) the controller ``ras.controller()`` is simulated from several
starts in R_ε:

* ``rest``: (0, 0), when it is in R_ε;
* ``mid``: s = ras.s_min, ṡ halfway between Z_l and Z_u;
* ``up@f`` / ``low@f``: at s = s_min + f (c − s_min) for each fraction f, just below
  Z_u (Z_u (1 − 1e-4)) and just above Z_l (Z_l (1 + 1e-4), or 1e-4 Z_u where Z_l = 0):
  inside the controller's band (1e-6 Z_u), where λ is not clipped at the start (on the
  clip line DOP853 itself misses 1e-8, see below).

Each start runs twice: ``method="collocation"`` (default options; the run under
test, wall time measured) and ``method="time"`` with rtol 1e-12, atol 1e-14,
max_evaluations 1e7 (the reference; where the two disagree, a second reference at
rtol 1e-13, atol 1e-15 decides). The phases of each run are counted by wrapping
``kinoreach.motion._collocation.run`` (S, with how it ended), ``simulate._time_phase`` (T)
and ``simulate._arc`` (A, the last stretch in s).

A run **fails** when it raises or passes the time limit, when its status is not
``"reached"`` (Theorem 1: a start in R_ε reaches X_T inside X), when a sample is
outside X (C_l, C_u of ``problem.constraint_bounds`` with simulate's leave_tol =
1e-6 relative, plus 1e-9) or needs torque outside the limits
(``max_torque_violation`` beyond 1e-6 of the largest limit), when a reached run does
not end at s = c with ṡ in the target window (simulate's own slack), when an s-phase
ended ``"failed"`` (a silent fall-back to time integration), or when the two methods
disagree: another status, |Δt_final| > 1e-8 t_final, or (runs ending at s = c)
|Δṡ(c)| > 1e-8 max(1, ṡ(c)). It is **flagged** (reported, exit status unaffected)
when the collocation run took longer than 0.5 s or longer than the reference.
Cases whose set cannot be computed are counted, not failed (stress_planner_paths.py
tests the sets). Exit status 1 on any failure.

Usage::

    python benchmarks/stress_closed_loop.py                     # default: paths 4, 5, 6
    python benchmarks/stress_closed_loop.py --paths 8 --verbose
    python benchmarks/stress_closed_loop.py --only 1 --eps 1e-2 --verbose
"""

from __future__ import annotations

import argparse
import collections
import importlib
import math
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import kinoreach as kr
import kinoreach.motion._collocation as colloc

sys.path.insert(0, str(Path(__file__).resolve().parent))

import stress_planner_paths as spp

sim = importlib.import_module("kinoreach.motion.closed_loop")  # kr.simulate is the function

EPS = (1e-2, 1e-3)
FRACTIONS = (0.3, 0.7)
INSET = 1e-4
REFERENCE = {"method": "time", "rtol": 1e-12, "atol": 1e-14, "max_evaluations": 10**7}
#: a start whose runs disagree is run again with this tighter reference, which decides
#: (DOP853 at rtol 1e-12 itself misses 1e-8 in ṡ(c) on some of these runs)
TIGHT_REFERENCE = {"method": "time", "rtol": 1e-13, "atol": 1e-15, "max_evaluations": 10**8}
T_RTOL = 1e-8
SD_RTOL = 1e-8
X_RTOL, X_SLACK = 1e-6, 1e-9  # simulate's leave_tol, TRAJECTORY_CHECK_RTOL
TORQUE_RTOL = 1e-6
SLOW_S = 0.5
#: the default subset (≲ 3 min on 2 cores): three robots, chord / quintic / uniform knots
DEFAULT_ONLY = "4,5,6"


# ------------------------------------------------------------------ phase recorder
class Phases:
    """Wraps the phase functions of simulate and records the phases of each run."""

    def __init__(self) -> None:
        self.seen: list[str] = []
        self._orig = (colloc.run, sim._time_phase, sim._arc)

    def __enter__(self) -> Phases:
        run, time_phase, arc = self._orig

        def run_w(*a, **k):
            phase, end = run(*a, **k)
            self.seen.append(f"S:{end.reason}" + ("" if phase is not None else "(empty)"))
            return phase, end

        def time_w(*a, **k):
            out = time_phase(*a, **k)
            self.seen.append(f"T:{out[2]}")
            return out

        def arc_w(*a, **k):
            out = arc(*a, **k)
            self.seen.append(f"A:{out[1]}")
            return out

        colloc.run, sim._time_phase, sim._arc = run_w, time_w, arc_w
        return self

    def __exit__(self, *exc) -> None:
        colloc.run, sim._time_phase, sim._arc = self._orig

    def take(self) -> list[str]:
        out, self.seen = self.seen, []
        return out


def compact(phases: list[str]) -> str:
    """'T:fast S:slow T:fast S:arc A:reached' → 'T S(slow) T S A', repeats as xN."""
    short = [p.split(":")[0] if p in ("T:fast", "T:arc", "S:arc") or p.startswith("A:")
             else p.replace(":", "(") + ")" for p in phases]
    out: list[str] = []
    for p in short:
        if out and out[-1].split("x")[0] == p:
            head, _, n = out[-1].partition("x")
            out[-1] = f"{head}x{int(n or 1) + 1}"
        else:
            out.append(p)
    return " ".join(out)


# ------------------------------------------------------------------ one run
@dataclass
class Result:
    status: str = ""
    error: str = ""
    t_final: float = math.nan
    s_end: float = math.nan
    sd_end: float = math.nan
    wall: float = math.nan
    phases: list[str] = field(default_factory=list)
    x_excess: float = 0.0  # largest relative excursion outside X (samples)
    torque: float = 0.0  # max_torque_violation / largest limit
    n: int = 0


class RunTimeout(Exception):
    """A step ran past its wall-time limit."""


def _alarm(signum, frame):  # pragma: no cover - signal handler
    raise RunTimeout()


def limited(timeout: float, fn, *a, **k):
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        return fn(*a, **k)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)


def simulate(rec: Phases, problem: kr.Problem, ctrl, x0, target: kr.Target, timeout: float,
             **options) -> Result:
    res = Result()
    rec.take()
    t0 = time.perf_counter()
    try:
        run = limited(timeout, kr.simulate, problem, ctrl, x0, target, **options)
    except RunTimeout:
        res.error = f"timeout after {timeout:g} s"
    except Exception as exc:
        res.error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    res.wall = time.perf_counter() - t0
    res.phases = rec.take()
    if res.error:
        return res
    res.status, res.t_final, res.n = run.status, float(run.t_final), int(run.t.size)
    res.s_end, res.sd_end = float(run.s[-1]), float(run.sd[-1])
    k = run.t.size - 1 if run.status.startswith("left_") else run.t.size  # its last is out
    c_l, c_u = problem.constraint_bounds(run.s[:k])
    scale = np.maximum(c_u, 1.0)
    excess = np.maximum(run.sd[:k] - c_u, c_l - run.sd[:k]) / scale
    res.x_excess = float(excess.max(initial=-np.inf))
    lim = max(float(np.abs(run.tau_min).max(initial=0.0)),
              float(np.abs(run.tau_max).max(initial=0.0)), 1.0)
    over = np.maximum(run.tau[:k] - run.tau_max[:k], run.tau_min[:k] - run.tau[:k])
    res.torque = float(over.max(initial=0.0)) / lim
    if k == run.t.size:
        assert res.torque == run.max_torque_violation() / lim
    return res


def in_window(target: kr.Target, sd: float, atol: float) -> bool:
    """simulate's own test of ṡ at s = c: 1e-6 relative + 1e-9, or ṡ² within atol."""
    y = sd * sd
    y_off = y - min(max(y, target.sd_min ** 2), target.sd_max ** 2)
    return (target.sd_min * (1 - 1e-6) - 1e-9 <= sd <= target.sd_max * (1 + 1e-6) + 1e-9
            or abs(y_off) <= atol)


def _own_failures(name: str, r: Result, target: kr.Target, atol: float) -> list[str]:
    """What is wrong with one run on its own (its status, X, the torques, its end)."""
    if r.error:
        return [f"{name} raised: {r.error}"]
    fail = []
    if r.status != "reached":
        fail.append(f"{name} status {r.status}")
    if r.x_excess > X_RTOL + X_SLACK:
        fail.append(f"{name} sample outside X by {r.x_excess:.2e} (rel)")
    if r.torque > TORQUE_RTOL:
        fail.append(f"{name} torque outside limits by {r.torque:.2e} (rel)")
    if r.status == "reached" and (r.s_end != target.s or not in_window(target, r.sd_end, atol)):
        fail.append(f"{name} reached but ends at s = {r.s_end!r}, sd = {r.sd_end!r}")
    if any(p.startswith("S:failed") for p in r.phases):
        fail.append(f"{name} s-phase failed (fell back to time)")
    return fail


def _disagreements(col: Result, ref: Result, target: kr.Target, tag: str) -> list[str]:
    """Where the collocation run and the reference differ (status, t_final, sd(c))."""
    out = []
    if col.status != ref.status:
        out.append(f"status {col.status} vs {ref.status}")
    dt = abs(col.t_final - ref.t_final)
    if not dt <= T_RTOL * abs(ref.t_final):
        out.append(f"t_final {col.t_final!r} vs {ref.t_final!r} "
                   f"(rel {dt / max(abs(ref.t_final), 1e-300):.1e}){tag}")
    at_c = col.s_end == target.s and ref.s_end == target.s
    dsd = abs(col.sd_end - ref.sd_end)
    if at_c and not dsd <= SD_RTOL * max(1.0, ref.sd_end):
        out.append(f"sd(c) {col.sd_end!r} vs {ref.sd_end!r} (abs {dsd:.1e}){tag}")
    return out


def check(col: Result, ref: Result, target: kr.Target, applies: bool
          ) -> tuple[list[str], list[str]]:
    """(failures, flags) of one start; ``applies``: collocation is used for the pair
    (else the default run is DOP853 at its default tolerances, and is not timed)."""
    fail = _own_failures("col", col, target, 1e-12) + _own_failures(
        "ref", ref, target, REFERENCE["atol"])
    flag: list[str] = []
    if not (col.error or ref.error):
        # without collocation the default run is DOP853 at rtol 1e-10: its precision
        # is not what is tested here, so a difference is only flagged
        tag = "" if applies else " (collocation n/a: default DOP853)"
        (fail if applies else flag).extend(_disagreements(col, ref, target, tag))
    if applies and not col.error:
        if not any(p.startswith("S:") for p in col.phases):
            flag.append("col never entered an s-phase")
        if col.wall > SLOW_S:
            flag.append(f"col {col.wall:.2f} s > {SLOW_S} s")
        if not ref.error and col.wall > ref.wall:
            flag.append(f"col {col.wall:.2f} s > ref {ref.wall:.2f} s")
    return fail, flag


# ------------------------------------------------------------------ starts
def starts(ras, fractions: tuple[float, ...]) -> list[tuple[str, float, float]]:
    c = ras.target.s
    out: list[tuple[str, float, float]] = []
    if ras.s_min == 0.0 and bool(ras.contains(0.0, 0.0)):
        out.append(("rest", 0.0, 0.0))
    zu, zl = float(ras.upper([ras.s_min])[0]), float(ras.lower([ras.s_min])[0])
    if ras.s_min < c and zu >= zl:
        out.append(("mid", float(ras.s_min), 0.5 * (zu + zl)))
    for f in fractions:
        s = float(ras.s_min + f * (c - ras.s_min))
        zu, zl = float(ras.upper([s])[0]), float(ras.lower([s])[0])
        if not (s < c and zu > zl):
            continue
        out.append((f"up@{f:g}", s, zu * (1.0 - INSET)))
        out.append((f"low@{f:g}", s, zl * (1.0 + INSET) if zl > 0.0 else INSET * zu))
    return out


# ------------------------------------------------------------------ driver
def run(cases: list[spp.Case], timeout: float, fractions: tuple[float, ...],
        verbose: bool) -> dict:
    counts: collections.Counter = collections.Counter()
    set_problems: list[tuple[str, str]] = []
    failures: list[tuple[str, str, Result, Result, list[str]]] = []
    flags: list[tuple[str, str, Result, Result, list[str]]] = []
    walls: dict[str, list[float]] = {"col": [], "ref": []}
    table: list[tuple[str, str, collections.Counter, list[float], list[float]]] = []
    signal.signal(signal.SIGALRM, _alarm)
    with Phases() as rec:
        for case in cases:
            counts["cases"] += 1
            if case.refused is not None:
                counts["set refused"] += 1
                continue
            try:
                ras = limited(timeout, kr.reach_avoid_set, case.problem, case.target, case.eps)
                ctrl = limited(timeout, ras.controller)
            except (kr.InvalidInputError, kr.InfeasibleError) as exc:
                counts["set refused"] += 1
                set_problems.append((case.name, spp.reason(exc)))
                continue
            except RunTimeout:
                counts["set failed"] += 1
                set_problems.append((case.name, f"timeout after {timeout:g} s"))
                continue
            except Exception as exc:
                counts["set failed"] += 1
                set_problems.append((case.name, spp.reason(exc)))
                continue
            counts["solved"] += 1
            applies = colloc.applies(case.problem, ctrl)
            if not applies:
                counts["collocation n/a"] += 1
            row: collections.Counter = collections.Counter()
            row_walls: tuple[list[float], list[float]] = ([], [])
            table.append((case.name, "yes" if applies else "n/a", row, *row_walls))
            for label, s0, sd0 in starts(ras, fractions):
                x0 = [s0, sd0]
                col = simulate(rec, case.problem, ctrl, x0, case.target, timeout)
                ref = simulate(rec, case.problem, ctrl, x0, case.target, timeout, **REFERENCE)
                fail, flag = check(col, ref, case.target, applies)
                if fail and not (col.error or ref.error):
                    ref = simulate(rec, case.problem, ctrl, x0, case.target, timeout,
                                   **TIGHT_REFERENCE)
                    fail, flag = check(col, ref, case.target, applies)
                for cnt in (counts, row):
                    cnt["runs"] += 1
                    cnt["failed" if fail else "ok"] += 1
                    cnt["flagged"] += bool(flag)
                    cnt[f"status {col.status or 'raised'}"] += 1
                row_walls[0].append(col.wall)
                row_walls[1].append(ref.wall)
                if applies and not col.error:
                    walls["col"].append(col.wall)
                if not ref.error:
                    walls["ref"].append(ref.wall)
                where = f"{case.name} {label} x0=({s0!r}, {sd0!r})"
                if fail:
                    failures.append((case.name, where, col, ref, fail))
                if flag:
                    flags.append((case.name, where, col, ref, flag))
                if verbose:
                    mark = "FAIL" if fail else "flag" if flag else "ok"
                    print(f"{mark:4s} col {col.wall:5.2f} s ref {ref.wall:5.2f} s "
                          f"{col.status or 'raised':10s} [{compact(col.phases)}]  {where}"
                          + "".join(f"\n       - {m}" for m in fail + flag), flush=True)
    return {"counts": counts, "set": set_problems, "failures": failures, "flags": flags,
            "walls": walls, "table": table}


def describe(where: str, col: Result, ref: Result, msgs: list[str]) -> str:
    def one(name: str, r: Result) -> str:
        what = r.error or (f"{r.status} t_final={r.t_final!r} s={r.s_end!r} sd={r.sd_end!r}")
        return f"      {name}: {what} [{compact(r.phases)}] {r.wall:.2f} s"

    return "\n".join([f"  {where}", *(f"    - {m}" for m in msgs), one("col", col),
                      one("ref", ref)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20261214)
    ap.add_argument("--paths", type=int, default=None,
                    help="the first N random paths (x targets x eps); without --paths and "
                         f"--only: paths {DEFAULT_ONLY}")
    ap.add_argument("--robots", default=",".join(spp.ROBOTS))
    ap.add_argument("--timeout", type=float, default=120.0,
                    help="wall-time limit of each set and each simulate call, s")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--only", default="",
                    help="run only these path indices (comma-separated, e.g. 1,5); the "
                         "paths are drawn in order, so each is the one of the full corpus")
    ap.add_argument("--eps", default=",".join(f"{e:g}" for e in EPS),
                    help="these eps (comma-separated)")
    ap.add_argument("--fractions", default=",".join(f"{f:g}" for f in FRACTIONS),
                    help="the up@/low@ starts at s_min + f (c - s_min)")
    args = ap.parse_args(argv)
    robots = tuple(r for r in args.robots.split(",") if r)
    t0 = time.perf_counter()
    only = {int(k) for k in args.only.split(",") if k}
    if args.paths is None and not only:
        only = {int(k) for k in DEFAULT_ONLY.split(",")}
    n_paths = max(args.paths or 0, max(only) + 1) if only else args.paths
    cases = spp.build_cases(args.seed, n_paths, robots)
    if only:
        cases = [c for c in cases if int(re.search(r"/path(\d+)", c.name).group(1)) in only]
    keep = [float(e) for e in args.eps.split(",") if e]
    cases = [c for c in cases if c.refused is not None or any(np.isclose(c.eps, e) for e in keep)]
    fractions = tuple(float(f) for f in args.fractions.split(",") if f)
    res = run(cases, args.timeout, fractions, args.verbose)
    c = res["counts"]
    paths = f"paths {sorted(only)}" if only else f"{args.paths} paths"
    print(f"seed {args.seed}, {paths} on {', '.join(robots)}, eps {keep}, fractions "
          f"{fractions}, {time.perf_counter() - t0:.0f} s in all")
    print(f"cases {c['cases']}  solved {c['solved']}  set refused {c['set refused']}  "
          f"set failed {c['set failed']}  collocation n/a {c['collocation n/a']}")
    print(f"runs {c['runs']}  ok {c['ok']}  FAILED {c['failed']}  flagged {c['flagged']}")
    for name in ("col", "ref"):
        w = np.array(res["walls"][name])
        if w.size:
            print(f"  {name} wall per run: median {np.median(w):.2f} s, max {w.max():.2f} s, "
                  f"total {w.sum():.0f} s")
    print(f"{'case':52s} {'colloc':6s} {'runs':>4s} {'ok':>3s} {'FAIL':>4s} {'flag':>4s} "
          f"{'col s':>6s} {'ref s':>6s}  statuses (default run)")
    for name, applies, row, cw, rw in res["table"]:
        st = ", ".join(f"{k[7:]} {n}" for k, n in sorted(row.items()) if k.startswith("status"))
        print(f"{name:52s} {applies:6s} {row['runs']:4d} {row['ok']:3d} {row['failed']:4d} "
              f"{row['flagged']:4d} {np.median(cw) if cw else math.nan:6.2f} "
              f"{np.median(rw) if rw else math.nan:6.2f}  {st}")
    for name, why in res["set"]:
        print(f"  set not solved {name}: {why}")
    for _, where, col, ref, msgs in res["failures"]:
        print("FAILED" + describe(where, col, ref, msgs)[1:])
    for _, where, col, ref, msgs in res["flags"]:
        print("flag  " + describe(where, col, ref, msgs)[1:])
    return 1 if c["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
