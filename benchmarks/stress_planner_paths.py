"""Stress test: reach-avoid sets on random planner-like joint splines.

Planner output is a list of waypoints, often unevenly spaced: long moves next to
near-duplicates (a planner that slows down, a shortcutter that leaves a stub). A
spline through them with uniform knots nearly stops in joint space at the stubs
(‖q'(s)‖ ~ 1e-4 while ‖q''‖ ~ 1e2), so M_i(s) = M(q) q' passes through zero with the
large slope C_i: zero-inertia points where D_i, A_i sweep decades within 1e-8 of s and
C_u has narrow dips (issue #10, item 6). This script draws such paths with a fixed
seed and runs :func:`kinoreach.reach_avoid_set` on each with a wall-time limit.

Every case ends in one of three ways:

* solved;
* refused with a named reason: :class:`~kinoreach.InvalidInputError` (incl.
  :class:`~kinoreach.AssumptionError`) or :class:`~kinoreach.InfeasibleError`,
  counted by exception type and message head;
* failed: any other exception (IntegrationError included) or the time limit.

``failed`` must be 0; the exit status is 1 otherwise. Each case's wall time and
process CPU time are printed with ``--verbose`` (the machine is shared: wall time
alone measures the load as much as the solve), and their median and maximum at the end.

``--fastest`` also calls ``fastest((0, 0))`` (with its verify check) on every solved
case whose set holds (0, 0), and counts its failures as failed. Other corpora than
the default are drawn with ``--seed``; ``--only`` and ``--eps`` pick cases of one.
Usage::

    python benchmarks/stress_planner_paths.py                 # the default corpus
    python benchmarks/stress_planner_paths.py --paths 8 --timeout 60 --verbose
    python benchmarks/stress_planner_paths.py --only 13,22 --eps 1e-4 --verbose  # two paths
    python benchmarks/stress_planner_paths.py --seed 777 --verbose   # another corpus
    python benchmarks/stress_planner_paths.py --fastest       # and fastest from rest
"""

from __future__ import annotations

import argparse
import collections
import re
import signal
import sys
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import make_interp_spline

import kinoreach as kr

Array = NDArray[np.float64]

ROBOTS = ("ur5", "ur10", "panda", "xarm7")
EPS = (1e-2, 1e-3, 1e-4)
KNOTS = ("uniform", "chord", "quintic")


class QuinticSpline(kr.Path):
    """A C⁴ quintic B-spline through waypoints (scipy ``make_interp_spline``, k = 5; a
    cubic through fewer than six waypoints, which a not-a-knot quintic cannot take)."""

    def __init__(self, waypoints: Array, s: Array | None = None) -> None:
        wp = np.asarray(waypoints, dtype=float)
        x = np.linspace(0.0, 1.0, wp.shape[0]) if s is None else np.asarray(s, dtype=float)
        self.nv = wp.shape[1]
        self._b = make_interp_spline(x, wp, k=5 if wp.shape[0] >= 6 else 3, axis=0)
        self._d1, self._d2 = self._b.derivative(1), self._b.derivative(2)
        t = self._b.t
        self._bp = np.unique(t[(t > 0.0) & (t < 1.0)])

    def breakpoints(self) -> Array:
        return self._bp.copy()

    def _q(self, s: Array) -> Array:
        return self._b(s)

    def _dq(self, s: Array) -> Array:
        return self._d1(s)

    def _ddq(self, s: Array) -> Array:
        return self._d2(s)


def random_walk(rng: np.random.Generator, lo: Array, hi: Array, m: int,
                moving: Array) -> Array:
    """``m`` waypoints of a smooth random walk inside [lo, hi] (10 % margin).

    The direction is an AR(1) process (smooth turns); step lengths are log-uniform
    over [1e-3, 0.3] rad with a 15 % chance of a near-duplicate (1e-4..1e-3 of a
    step) - the stubs of real planner output. Joints with ``moving = False`` (a
    gripper's fingers) stay at the middle of their range.
    """
    margin = 0.1 * (hi - lo)
    a, b = lo + margin, hi - margin
    q = rng.uniform(a, b)
    q[~moving] = 0.5 * (lo + hi)[~moving]
    direction = rng.normal(size=lo.shape)
    out = [q.copy()]
    for _ in range(m - 1):
        direction = 0.7 * direction + 0.3 * rng.normal(size=lo.shape)
        unit = direction * moving
        unit /= np.linalg.norm(unit) + 1e-300
        step = float(np.exp(rng.uniform(np.log(1e-3), np.log(0.3))))
        if rng.uniform() < 0.15:
            step *= float(np.exp(rng.uniform(np.log(1e-4), np.log(1e-3))))
        q = q + step * unit
        # reflect at the box and turn the walk around there
        over, under = q > b, q < a
        q = np.where(over, 2 * b - q, np.where(under, 2 * a - q, q))
        direction = np.where(over | under, -direction, direction)
        out.append(np.clip(q, a, b))
    return np.array(out)


def chord_knots(wp: Array) -> Array:
    """s_k proportional to the cumulative joint-space distance ‖Δq‖."""
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    if d[-1] <= 0.0 or np.any(np.diff(d) <= 0.0):
        d = d + np.linspace(0.0, 1e-9, d.size)  # duplicates: keep the knots increasing
    return d / d[-1]


@dataclass(frozen=True)
class Case:
    name: str
    problem: kr.Problem | None
    target: kr.Target | None
    eps: float
    refused: str | None = None  # the problem could not be built: why


class CaseTimeout(Exception):
    """A case ran past its wall-time limit."""


def _alarm(signum, frame):  # pragma: no cover - signal handler
    raise CaseTimeout()


def reason(exc: BaseException) -> str:
    """A short key for counting: the exception type and the message's field name and
    first words, with numbers removed."""
    msg = re.sub(r"[-+]?\d[\d.e+-]*", "#", str(exc).splitlines()[0] if str(exc) else "")
    return f"{type(exc).__name__}: {msg[:90]}"


def targets(rng: np.random.Generator, problem: kr.Problem) -> list[kr.Target]:
    """A small sd window at s = 1 and a mid-path window inside X."""
    c_end = float(problem.velocity_limit([1.0])[0])
    w = min(rng.uniform(0.005, 0.05), 0.5 * c_end) if np.isfinite(c_end) else 0.01
    out = [kr.Target(1.0, 0.0, float(w))]
    s_c = float(rng.uniform(0.3, 0.9))
    lo = float(problem.lower_limit([s_c])[0])
    up = float(problem.velocity_limit([s_c])[0])
    if np.isfinite(up) and up > lo:
        f1, f2 = np.sort(rng.uniform(0.05, 0.9, size=2))
        out.append(kr.Target(s_c, lo + f1 * (up - lo), lo + max(f2, f1 + 0.02) * (up - lo)))
    return out


def build_cases(seed: int, n_paths: int, robots: tuple[str, ...]) -> list[Case]:
    rng = np.random.default_rng(seed)
    loaded = {name: kr.robots.load(name, full=True) for name in robots}  # the arms as stored
    cases: list[Case] = []
    for k in range(n_paths):
        name = robots[k % len(robots)]
        robot = loaded[name]
        lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
        hi = np.minimum(robot.model.upperPositionLimit, np.pi)
        moving = np.array(["finger" not in j for j in robot.joint_names])
        m = int(rng.integers(5, 51))
        wp = random_walk(rng, lo, hi, m, moving)
        kind = KNOTS[k % len(KNOTS)]
        label = f"{name}/{kind}/m={m}/path{k}"
        try:
            if kind == "uniform":
                path: kr.Path = kr.JointSpline(wp)
            elif kind == "chord":
                path = kr.JointSpline(wp, s=chord_knots(wp))
            else:
                path = QuinticSpline(wp)
            problem = kr.Problem(robot, path, joint_velocity_limits=None)
            tgts = targets(rng, problem)
        except (kr.InvalidInputError, kr.InfeasibleError) as exc:
            cases.append(Case(label, None, None, float("nan"), refused=reason(exc)))
            continue
        for t_i, tgt in enumerate(tgts):
            for eps in EPS:
                cases.append(Case(f"{label}/target{t_i}(s={tgt.s:.3f})/eps={eps:g}",
                                  problem, tgt, eps))
    return cases


def _fastest(ras: kr.ReachAvoidSet) -> str:
    """``fastest((0, 0))`` on a solved case where (0, 0) is in the set (with its
    :func:`~kinoreach.verify` check): ``"ok"`` or ``"skipped"`` (not in the set)."""
    if not bool(ras.contains(0.0, 0.0)[0]):
        return "skipped"
    ras.fastest((0.0, 0.0))
    return "ok"


def run(cases: list[Case], timeout: float, verbose: bool, fastest: bool = False) -> dict:
    counts = collections.Counter()
    refused: collections.Counter = collections.Counter()
    failed: list[tuple[str, str]] = []
    fast_failed: list[tuple[str, str]] = []
    times: list[float] = []
    cpu_times: list[float] = []
    signal.signal(signal.SIGALRM, _alarm)
    for case in cases:
        counts["tried"] += 1
        if case.refused is not None:
            counts["refused"] += 1
            refused[case.refused] += 1
            continue
        t0, c0 = time.perf_counter(), time.process_time()
        signal.setitimer(signal.ITIMER_REAL, timeout)
        try:
            ras = kr.reach_avoid_set(case.problem, case.target, case.eps)
            outcome = "solved"
            if fastest:
                try:
                    counts[f"fastest {_fastest(ras)}"] += 1
                except CaseTimeout:
                    raise
                except Exception as exc:
                    counts["fastest failed"] += 1
                    fast_failed.append((case.name, f"{type(exc).__name__}: {exc}"))
        except (kr.InvalidInputError, kr.InfeasibleError) as exc:
            outcome = "refused"
            refused[reason(exc)] += 1
        except CaseTimeout:
            outcome = "failed"
            failed.append((case.name, f"timeout after {timeout:g} s"))
        except Exception as exc:
            outcome = "failed"
            failed.append((case.name, f"{type(exc).__name__}: {exc}"))
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        times.append(dt)
        cpu_times.append(cpu)
        counts[outcome] += 1
        if verbose:
            print(f"{outcome:8s} {dt:6.2f} s  cpu {cpu:6.2f} s  {case.name}", flush=True)
    return {"counts": counts, "refused": refused, "failed": failed, "times": times,
            "cpu_times": cpu_times, "fastest_failed": fast_failed}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20261214)
    ap.add_argument("--paths", type=int, default=24, help="random paths (x targets x eps)")
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--timeout", type=float, default=120.0, help="wall-time limit per case, s")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--only", default="",
                    help="run only these path indices (comma-separated, e.g. 13,22); the "
                         "paths are drawn in order, so each is the one of the full corpus")
    ap.add_argument("--eps", default="", help="run only these eps (comma-separated)")
    ap.add_argument("--fastest", action="store_true",
                    help="also call fastest((0, 0)) on every solved case whose set holds it")
    args = ap.parse_args(argv)
    robots = tuple(r for r in args.robots.split(",") if r)
    t0 = time.perf_counter()
    only = {int(k) for k in args.only.split(",") if k}
    n_paths = max(args.paths, max(only) + 1) if only else args.paths
    cases = build_cases(args.seed, n_paths, robots)
    if only:
        cases = [c for c in cases if int(re.search(r"/path(\d+)", c.name).group(1)) in only]
    if args.eps:
        keep = [float(e) for e in args.eps.split(",")]
        cases = [c for c in cases if any(np.isclose(c.eps, e) for e in keep)]
    res = run(cases, args.timeout, args.verbose, args.fastest)
    c = res["counts"]
    print(f"seed {args.seed}, {args.paths} paths on {', '.join(robots)}, eps {EPS}, "
          f"{time.perf_counter() - t0:.0f} s in all")
    print(f"tried {c['tried']}  solved {c['solved']}  refused {c['refused']}  "
          f"failed {c['failed']}")
    if res["times"]:
        tt = np.array(res["times"])
        ct = np.array(res["cpu_times"])
        print(f"time per case: median {np.median(tt):.2f} s, max {tt.max():.2f} s "
              f"(process CPU: median {np.median(ct):.2f} s, max {ct.max():.2f} s)")
    for key, n in res["refused"].most_common():
        print(f"  refused x{n}: {key}")
    for name, msg in res["failed"]:
        print(f"  FAILED {name}: {msg}")
    if args.fastest:
        print(f"fastest((0, 0)): ok {c['fastest ok']}  failed {c['fastest failed']}  "
              f"(0, 0) not in the set {c['fastest skipped']}")
        for name, msg in res["fastest_failed"]:
            print(f"  FASTEST FAILED {name}: {msg}")
    return 1 if c["failed"] or c["fastest failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
