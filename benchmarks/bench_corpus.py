"""kinoreach against toppra at equal accuracy over the benchmark corpus (issue #13).

Run: python benchmarks/bench_corpus.py [--quick] [--eps 1e-2 1e-3 1e-4 1e-6]
                                      [--engine auto python] [--clock wall|cpu]
     python benchmarks/bench_corpus.py --profile [--profile-case ur10_uniform --profile-eps 1e-2]
     python benchmarks/bench_corpus.py --check-over CASE --profile-eps EPS  (is Z_u too high?)

For each case of benchmarks/corpus.py:

* reference: toppra's controllable set of X_T on a *graded* grid of REF_N cells
  (uniform grids do not converge on the planner cases within minutes: C_u(s) has
  spikes and V-shaped valleys where the spline nearly stops), Richardson-extrapolated
  against the REF_N / 2 grid it contains. The grid equidistributes a monitor built
  from |C_u'(s)| and sqrt|x''(s)| (x = ṡ² of a coarse toppra solution), since toppra's
  step error is ~ h² x'' where the set is smooth and ~ h |C_u'| where it follows C_u.
  Its accuracy is estimated as |R(REF_N) − R(REF_N / 2)| (two Richardson values) on the
  REF_N / 4 grid; every error below is measured only where that estimate is below
  REF_TOL · C_u(c) (the excluded share of [0, c] is printed: a few cells at the
  corners of C_u, where a grid method's error stays O(h) and ṡ is ill-conditioned
  in s), and on s ≤ c − TARGET_GAP (away from the target, as bench_toppra.py does).
* kinoreach: R_ε(X_T) at each ε (best of --repeats runs, a fresh Problem each run);
  its error = max |Z_u − reference| on the reference grid where both are defined.
* toppra: controllable sets on the uniform grids of LADDER (best of --repeats for
  N ≤ 6400, one run above), error = max |K_u − reference| at its grid points
  (reference interpolated). Two equal-accuracy criteria: the smallest N with error
  ≤ ε · C_u(c) (the issue's), and the smallest N with error ≤ kinoreach's measured
  error at that ε (the stricter one: kinoreach's error is ≈ ε, absolute), but not
  below twice the reference's resolution (its largest estimated error where errors
  are measured).
  Beyond the ladder the ratio is a lower bound (">").

--engine times kinoreach with each engine given (IntegrationOptions.engine: "auto", the
compiled one where it applies; "python", the NumPy reference) against the same reference
and toppra ladder; the table is printed once per engine.

Timings include building the Problem (kinoreach) and the toppra instance (toppra).
The machine may be shared: the load average is printed with the numbers.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import io
import os
import pstats
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path as FsPath

import numpy as np
import pinocchio as pin
import toppra as ta
import toppra.constraint as tc
from numpy.typing import NDArray

sys.path.insert(0, str(FsPath(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(FsPath(__file__).resolve().parent))

import corpus

import kinoreach as kr
from kinoreach import engine as kr_engine
from oracle.toppra_oracle import ToppraPath, torque_constraint

Array = NDArray[np.float64]

#: cells of the graded reference grid (and the quick variant)
REF_N = 64000
REF_N_QUICK = 32000
#: cells of the coarse toppra solution whose x'' shapes the reference grid
COARSE_N = 8000
#: samples of C_u(s) on [0, c] for the monitor
MONITOR_SAMPLES = 20001
#: errors are measured where the reference's estimated error is below REF_TOL·C_u(c)
REF_TOL = 1e-5
#: the reference follows C_u where it is within this relative distance of it (toppra's
#: values on C_u scatter by ~1e-8 relative: 1e-9 flips on and off along C_u)
ON_CU_RTOL = 1e-7
#: reference cells excluded on each side of a corner of its upper boundary
CORNER_CELLS = 16
#: errors are measured on s ≤ c − TARGET_GAP
TARGET_GAP = 0.01
#: toppra's uniform grid sizes
LADDER = (50, 100, 200, 400, 800, 1600, 3200, 6400, 12800, 25600, 51200)
#: toppra grids up to this size are timed best of --repeats, larger ones once
REPEAT_MAX_N = 6400
LEVELS = (1e-2, 1e-3, 1e-4, 1e-6)


# ---------------------------------------------------------------- toppra
class SquaredSpeedCap(tc.LinearConstraint):
    """ṡ² ≤ f(s) as a toppra constraint (xbound), for the kinetic-energy cap
    ½ ṡ² q'ᵀ M(q) q' ≤ E, evaluated with Pinocchio's CRBA (independent of kinoreach)."""

    def __init__(self, model: pin.Model, e_max: float) -> None:
        super().__init__()
        self.model, self.data, self.e_max = model, model.createData(), e_max
        self.dof = model.nv

    def compute_constraint_params(self, path, gridpoints):
        q, dq = path(gridpoints, 0), path(gridpoints, 1)
        inertia = np.array([d @ pin.crba(self.model, self.data, qq) @ d
                            for qq, d in zip(q, dq)])
        xb = np.zeros((gridpoints.size, 2))
        xb[:, 1] = np.where(inertia > 0, 2 * self.e_max / np.maximum(inertia, 1e-300), 1e12)
        return None, None, None, None, None, None, xb


def toppra_constraints(built: corpus.Built, problem: kr.Problem) -> list:
    cons = [torque_constraint(problem)]
    if built.case.joint_velocity_limits:
        v = np.asarray(built.robot.velocity_limits, dtype=float)
        cons.append(tc.JointVelocityConstraint(np.c_[-v, v]))
    if built.case.joint_acceleration_limits is not None:
        a = np.asarray(built.case.joint_acceleration_limits, dtype=float)
        cons.append(tc.JointAccelerationConstraint(
            np.c_[-a, a], discretization_scheme=tc.DiscretizationType.Collocation))
    if built.case.kinetic_energy is not None:
        cons.append(SquaredSpeedCap(built.robot.model, built.case.kinetic_energy))
    return cons


def toppra_upper(built: corpus.Built, grid: Array) -> Array:
    """toppra's controllable set of X_T on ``grid`` (ending at c): its upper ṡ."""
    t = built.target
    problem = built.problem()
    inst = ta.algorithm.TOPPRA(toppra_constraints(built, problem), ToppraPath(problem.path, t.s),
                               gridpoints=grid, solver_wrapper="seidel")
    K = inst.compute_controllable_sets(t.sd_min, t.sd_max)
    return np.sqrt(K[:, 1])


# ---------------------------------------------------------------- reference
def _spread_max(w: Array, k: int) -> Array:
    """Running max over ±k samples (a spike's monitor reaches its neighbours)."""
    out = w.copy()
    for j in range(1, k + 1):
        out[j:] = np.maximum(out[j:], w[:-j])
        out[:-j] = np.maximum(out[:-j], w[j:])
    return out


def _equidistribute(u: Array, w: Array, n: int) -> Array:
    """n cells with equal ∫ w ds each (w sampled at u)."""
    cum = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 * np.diff(u))])
    g = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, u)
    g[0], g[-1] = u[0], u[-1]
    return g


def _unit_mean(w: Array, u: Array) -> Array:
    return w / (np.trapezoid(w, u) / (u[-1] - u[0]))


def monitor(built: corpus.Built) -> tuple[Array, Array]:
    """(u, w): the grading monitor on a fine uniform grid of [0, c]."""
    c = built.target.s
    u = np.linspace(0.0, c, MONITOR_SAMPLES)
    cu = built.problem().velocity_limit(u)
    cu = np.where(np.isfinite(cu), cu, np.nanmax(np.where(np.isfinite(cu), cu, np.nan)))
    w_c = _unit_mean(_spread_max(np.abs(np.gradient(cu, u)), 2) + 1e-12, u)
    g0 = _equidistribute(u, 1.0 + w_c, COARSE_N)
    x = toppra_upper(built, g0) ** 2
    x = np.where(np.isfinite(x), x, 0.0)
    curv = np.abs(np.gradient(np.gradient(x, g0), g0))
    w_x = _spread_max(np.sqrt(curv / max(curv.mean(), 1e-300)), 4)
    w_x = _unit_mean(np.interp(u, g0, w_x) + 1e-12, u)
    return u, 1.0 + w_c + w_x


def near_corners(s: Array, hi: Array, problem: kr.Problem) -> Array:
    """Reference points within CORNER_CELLS cells of a corner of the set's upper
    boundary: where it starts or stops following C_u, and the kinks of C_u. A grid
    method's error stays O(h) there (the corner moves with the grid), so neither a
    Richardson value nor its error estimate is trustworthy."""
    cu = problem.velocity_limit(s)
    on = np.abs(hi - cu) <= ON_CU_RTOL * np.maximum(cu, 1e-300)
    corner = np.zeros(s.size, dtype=bool)
    corner[1:] |= on[1:] != on[:-1]
    corner[:-1] |= on[1:] != on[:-1]
    kinks = problem.kinks("upper", (float(s[0]), float(s[-1])))
    corner[np.clip(np.searchsorted(s, kinks), 0, s.size - 1)] = True
    corner[np.clip(np.searchsorted(s, kinks) - 1, 0, s.size - 1)] = True
    return _spread_max(corner.astype(float), CORNER_CELLS) > 0


@dataclass
class Reference:
    s: Array        # the REF_N / 2 grid
    hi: Array       # Richardson value 2 K(REF_N) − K(REF_N / 2) there
    est: Array      # its estimated error (|R(N) − R(N/2)| at the N/4 points, spread)
    ok: Array       # where errors are measured
    raw_change: float
    excluded: float  # share of [0, c − TARGET_GAP] not measured
    seconds: float
    cu_c: float
    resolution: float  # the largest estimated error where errors are measured

    def at(self, s: Array) -> tuple[Array, Array]:
        """Reference values at ``s`` (linear interpolation) and whether both
        neighbouring reference points are measurable."""
        idx = np.clip(np.searchsorted(self.s, s), 1, self.s.size - 1)
        ok = self.ok[idx - 1] & self.ok[idx]
        # linear interpolation error in a cell <= h/4 · the change of slope next to it
        h = np.diff(self.s)
        slope = np.diff(self.hi) / h
        bend = np.zeros(self.s.size)
        bend[1:-1] = np.abs(np.diff(slope))
        cell = np.maximum(bend[:-1], bend[1:]) * h / 4
        ok &= cell[idx - 1] <= REF_TOL * self.cu_c
        return np.interp(s, self.s, self.hi), ok


def reference(built: corpus.Built, n: int) -> Reference:
    t0 = time.perf_counter()
    c = built.target.s
    u, w = monitor(built)
    g = _equidistribute(u, w, n)
    k1 = toppra_upper(built, g)
    k2 = toppra_upper(built, g[::2])
    k4 = toppra_upper(built, g[::4])
    r_half = 2 * k1[::2] - k2               # on the N/2 grid
    r_quarter = 2 * k2[::2] - k4            # on the N/4 grid
    e4 = np.abs(r_half[::2] - r_quarter)   # at the N/4 points
    e4 = np.where(np.isfinite(e4), e4, np.inf)
    est = np.empty(r_half.size)
    est[0::2] = e4
    est[1::2] = np.maximum(e4[:-1], e4[1:])  # midpoints: the worse neighbour
    s = g[::2]
    problem = built.problem()
    cu_c = float(problem.velocity_limit([c])[0])
    inside = s <= c - TARGET_GAP
    ok = inside & (est <= REF_TOL * cu_c) & np.isfinite(r_half)
    ok &= ~near_corners(s, r_half, problem)
    widths = np.diff(s)
    cell_ok = ok[:-1] & ok[1:]
    measured = widths[inside[1:]]
    excluded = 1.0 - widths[cell_ok].sum() / max(measured.sum(), 1e-300)
    change = np.abs(k1[::2] - k2)
    raw = float(np.nanmax(np.where(inside, change, 0.0)))
    res = float(est[ok].max()) if ok.any() else np.inf
    return Reference(s, r_half, est, ok, raw, float(excluded), time.perf_counter() - t0, cu_c,
                     res)


# ---------------------------------------------------------------- runs
#: the clock of the timings: wall time, or with --clock cpu the process's CPU time (on a
#: shared machine the wall time of a run includes the time other processes ran)
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}
clock = CLOCKS["wall"]


def best_of(fn, repeats: int):
    gc.collect()
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


@dataclass
class KrRun:
    eps: float
    seconds: float = np.nan
    error: float = np.nan
    over: float = np.nan  # max(Z_u − reference): > 0 where Z_u holds states it should not
    evaluations: int = 0
    counts: dict = field(default_factory=dict)
    kinks: int = 0
    failure: str = ""
    over_at: float = np.nan


def run_kinoreach(built: corpus.Built, eps: float, repeats: int, ref: Reference,
                  engine: str = "auto") -> KrRun:
    out = KrRun(eps)
    options = kr.IntegrationOptions(engine=engine)

    def once():
        problem = built.problem()
        return problem, kr.reach_avoid_set(problem, built.target, eps=eps, options=options)
    try:
        out.seconds, (problem, ras) = best_of(once, repeats)
    except kr.KinoreachError as exc:
        out.failure = f"{type(exc).__name__}: {exc}"
        return out
    zu = ras.upper(ref.s)
    m = ref.ok & np.isfinite(zu)
    if m.any():
        out.error = float(np.abs(zu[m] - ref.hi[m]).max())
        out.over = float((zu[m] - ref.hi[m]).max())
        out.over_at = float(ref.s[m][np.argmax(zu[m] - ref.hi[m])])
    out.evaluations = problem.n_evaluations
    out.counts = ras.interval_counts()
    out.kinks = int(problem.kinks().size)
    return out


@dataclass
class ToppraRow:
    n: int
    seconds: float
    error: float
    over: float = np.nan  # max(toppra − reference)


def toppra_rung(built: corpus.Built, n: int, repeats: int, ref: Reference) -> ToppraRow:
    grid = np.linspace(0.0, built.target.s, n + 1)
    t, hi = best_of(lambda: toppra_upper(built, grid), repeats if n <= REPEAT_MAX_N else 1)
    r, ok = ref.at(grid)
    if np.any(ok & ~np.isfinite(hi)):  # toppra's set empty where the reference is not
        return ToppraRow(n, t, np.inf)
    if not ok.any():
        return ToppraRow(n, t, np.inf)
    d = hi[ok] - r[ok]
    return ToppraRow(n, t, float(np.abs(d).max()), float(d.max()))


def ladder(built: corpus.Built, tol: float, repeats: int, ref: Reference, n_max: int
           ) -> list[ToppraRow]:
    rows: list[ToppraRow] = []
    for n in LADDER:
        if n > n_max:
            break
        rows.append(toppra_rung(built, n, repeats, ref))
        if rows[-1].error <= tol:
            break
    return rows


def pick(rows: list[ToppraRow], tol: float) -> tuple[ToppraRow, bool]:
    """The first rung with error ≤ tol (True), else the last one (False)."""
    for r in rows:
        if r.error <= tol:
            return r, True
    return rows[-1], False


# ---------------------------------------------------------------- output
def fmt_ratio(t_top: float, t_kr: float, reached: bool) -> str:
    if not np.isfinite(t_kr):
        return "-"
    return f"{'' if reached else '>'}{t_top / t_kr:.2f}"


def fmt_n(row: ToppraRow, reached: bool) -> str:
    return f"{row.n}" if reached else f">{row.n}"


@dataclass
class CaseResult:
    case: corpus.Case
    cu_c: float
    ref: Reference
    kr: dict[float, KrRun]
    toppra: list[ToppraRow]
    traj: dict[str, float] = field(default_factory=dict)
    #: kinoreach's runs per engine (``kr`` is the first engine's)
    by_engine: dict[str, dict[float, KrRun]] = field(default_factory=dict)


def run_case(case: corpus.Case, levels: tuple[float, ...], repeats: int, ref_n: int,
             n_max: int, engines: tuple[str, ...] = ("auto",)) -> CaseResult:
    built = corpus.build(case)
    cu_c = float(built.problem().velocity_limit([built.target.s])[0])
    ref = reference(built, ref_n)
    by_engine = {e: {eps: run_kinoreach(built, eps, repeats, ref, e) for eps in levels}
                 for e in engines}
    krs = by_engine[engines[0]]
    errs = [k.error for k in krs.values() if np.isfinite(k.error)]
    tol = max(min([eps * cu_c for eps in levels] + errs), 2 * ref.resolution)
    rows = ladder(built, tol, repeats, ref, n_max)
    return CaseResult(case, cu_c, ref, krs, rows, by_engine=by_engine)


def print_case(res: CaseResult) -> None:
    r = res.ref
    print(f"\n== {res.case.name}: {res.case.note}; C_u(c) = {res.cu_c:.4g}, target "
          f"{res.case.target}", flush=True)
    print(f"   reference: graded grid {r.s.size * 2 - 2} cells, {r.seconds:.1f} s; raw change "
          f"|K(N) - K(N/2)| <= {r.raw_change:.2e}; estimated error <= {REF_TOL:g}·C_u(c) "
          f"except on {100 * r.excluded:.2f}% of [0, c - {TARGET_GAP}] (not measured there); "
          f"resolution {r.resolution:.1e}")
    for k in res.kr.values():
        if k.failure:
            print(f"   kinoreach eps={k.eps:g}: FAILED {k.failure}")
        else:
            up, lo = k.counts["upper"], k.counts["lower"]
            print(f"   kinoreach eps={k.eps:g}: {k.seconds * 1e3:.1f} ms, error {k.error:.3e} "
                  f"(max Z_u - ref {k.over:+.2e} at s = {k.over_at:.6f}), RNEA evaluations "
                  f"{k.evaluations}, V^u I_in/I_out {up['in']}/{up['out']}, "
                  f"V^l {lo['in']}/{lo['out']}, kinks {k.kinks}")
    print("   toppra ladder (N: ms, error, max toppra - ref): " + ", ".join(
        f"{t.n}: {t.seconds * 1e3:.1f}, {t.error:.2e}, {t.over:+.1e}" for t in res.toppra))


def summary_table(results: list[CaseResult], levels: tuple[float, ...]) -> None:
    print("\nEqual accuracy (time ratio = t_toppra / t_kinoreach; '>' = toppra's largest grid "
          "still less accurate: a lower bound)")
    head = (f"{'case':<14} {'eps':>6} {'kr ms':>8} {'kr err':>9} {'kr over':>9} | "
            f"{'tol=eps*Cu':>10} "
            f"{'N':>7} {'tp ms':>8} {'tp err':>9} {'ratio':>7} | {'tol=kr err':>10} {'N':>7} "
            f"{'tp ms':>8} {'ratio':>7}")
    print(head)
    print("-" * len(head))
    for res in results:
        for eps in levels:
            k = res.kr[eps]
            tol_a = max(eps * res.cu_c, 2 * res.ref.resolution)
            ra, ok_a = pick(res.toppra, tol_a)
            left = f"{res.case.name:<14} {eps:>6g} "
            if k.failure:
                left += f"{'FAILED':>8} {k.failure.split(':')[0][:19]:>19} | "
            else:
                mark = "*" if k.error <= 2 * res.ref.resolution else " "
                left += f"{k.seconds * 1e3:8.1f} {k.error:8.2e}{mark} {max(k.over, 0.0):9.2e} | "
            mid = (f"{tol_a:10.2e} {fmt_n(ra, ok_a):>7} {ra.seconds * 1e3:8.1f} {ra.error:9.2e} "
                   f"{fmt_ratio(ra.seconds, k.seconds, ok_a):>7} | ")
            if k.failure or not np.isfinite(k.error):
                right = f"{'-':>10} {'-':>7} {'-':>8} {'-':>7}"
            else:  # no tolerance below what the reference resolves
                tol_b = max(k.error, 2 * res.ref.resolution)
                rb, ok_b = pick(res.toppra, tol_b)
                right = (f"{tol_b:10.2e} {fmt_n(rb, ok_b):>7} {rb.seconds * 1e3:8.1f} "
                         f"{fmt_ratio(rb.seconds, k.seconds, ok_b):>7}")
            print(left + mid + right)
    print("* kinoreach's error is within twice the reference's resolution (its largest "
          "estimated error where errors are measured); no tolerance is set below that")


def cost_fit(results: list[CaseResult], eps: float) -> None:
    """Least squares t = a + b·(stretches + kinks) over the cases that ran at eps."""
    pts = []
    for res in results:
        k = res.kr.get(eps)
        if k is None or k.failure:
            continue
        st = sum(v["in"] + v["out"] for v in k.counts.values())
        pts.append((res.case.name, st, k.kinks, k.evaluations, k.seconds,
                    res.traj.get("steps", np.nan)))
    if len(pts) < 3:
        return
    t = np.array([p[4] for p in pts])
    x = np.array([p[1] + p[2] for p in pts], dtype=float)
    (a, b), *_ = np.linalg.lstsq(np.c_[np.ones_like(x), x], t, rcond=None)
    y = np.array([p[5] for p in pts], dtype=float)
    (a2, b2), *_ = np.linalg.lstsq(np.c_[np.ones_like(y), y], t, rcond=None)
    print(f"\nkinoreach cost at eps={eps:g}: fit 1: t = {a * 1e3:.1f} ms + {b * 1e3:.2f} ms x "
          "(stretches + kinks)   [stretches = I_in + I_out on both boundaries]; fit 2: t = "
          f"{a2 * 1e3:.1f} ms + {b2 * 1e6:.0f} us x (accepted integrator steps)")
    print(f"{'case':<14} {'stretches':>9} {'kinks':>6} {'RNEA':>6} {'steps':>6} {'t ms':>8} "
          f"{'fit1 ms':>8} {'fit2 ms':>8}")
    for (name, st, kn, ev, tt, sp), xx, yy in zip(pts, x, y):
        print(f"{name:<14} {st:>9} {kn:>6} {ev:>6} {sp:>6.0f} {tt * 1e3:8.1f} "
              f"{(a + b * xx) * 1e3:8.1f} {(a2 + b2 * yy) * 1e3:8.1f}")


def trajectory_costs(built: corpus.Built, eps: float) -> dict[str, float]:
    """Time each backward trajectory of one run (wrapping integrate_backward where
    algorithm1 and extend call it; kinoreach itself is not changed)."""
    import importlib

    # (the package re-exports the function extend, which hides the module's name)
    algorithm1 = importlib.import_module("kinoreach.reachavoid.algorithm1")
    extend = importlib.import_module("kinoreach.reachavoid.algorithm2")

    rows: list[tuple[str, float, float, int, float]] = []
    originals = (algorithm1.integrate_backward, extend.integrate_backward)

    def wrap(where: str, fn):
        def timed(problem, s0, sd0, lam, *args, **kw):
            t0 = time.perf_counter()
            traj = fn(problem, s0, sd0, lam, *args, **kw)
            rows.append((where, float(s0), float(traj.s_end), int(traj.s_steps.size),
                         time.perf_counter() - t0))
            return traj
        return timed
    algorithm1.integrate_backward = wrap("T*", originals[0])
    extend.integrate_backward = wrap("extend", originals[1])
    try:
        t0 = time.perf_counter()
        problem = built.problem()
        ras = kr.reach_avoid_set(problem, built.target, eps=eps)
        wall = time.perf_counter() - t0
    finally:
        algorithm1.integrate_backward, extend.integrate_backward = originals
    n_out = ras.interval_counts()["upper"]["out"] + ras.interval_counts()["lower"]["out"]
    ext = [r for r in rows if r[0] == "extend"]
    t_traj = sum(r[4] for r in rows)
    t_ext = sum(r[4] for r in ext)
    print(f"\n{built.case.name} eps={eps:g}, no profiler: {wall * 1e3:.0f} ms total; "
          f"{len(rows)} backward trajectories {t_traj * 1e3:.0f} ms "
          f"({100 * t_traj / wall:.0f}%), of which {len(ext)} from the {n_out} I_out right "
          f"ends {t_ext * 1e3:.0f} ms: {t_ext / max(n_out, 1) * 1e3:.1f} ms per I_out stretch")
    steps = np.array([r[3] for r in rows])
    span = np.array([r[1] - r[2] for r in rows])
    sec = np.array([r[4] for r in rows])
    print(f"  per trajectory: median {np.median(sec) * 1e3:.1f} ms, {np.median(steps):.0f} "
          f"accepted steps, span {np.median(span):.3g} in s; {sec.sum() / steps.sum() * 1e6:.0f} "
          "us per accepted step (all trajectories)")
    print(f"  rest (classification of V^u/V^l, kinks, tables, sets): "
          f"{(wall - t_traj) * 1e3:.0f} ms")
    return {"trajectories": len(rows), "steps": int(steps.sum()), "wall": wall}


def profile(case_name: str, eps: float, top: int) -> None:
    built = corpus.build(corpus.case_by_name(case_name))
    kr.reach_avoid_set(built.problem(), built.target, eps=eps)  # warm imports and caches
    trajectory_costs(built, eps)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    problem = built.problem()
    ras = kr.reach_avoid_set(problem, built.target, eps=eps)
    prof.disable()
    wall = time.perf_counter() - t0
    counts = ras.interval_counts()
    print(f"profile {case_name} eps={eps:g}: {wall:.3f} s under cProfile, intervals {counts}, "
          f"kinks {problem.kinks().size}, RNEA evaluations {problem.n_evaluations}")
    for key in ("tottime", "cumulative"):
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).strip_dirs().sort_stats(key).print_stats(top)
        print(buf.getvalue())


class Braking:
    """An independent check that a state is outside the reach-avoid set: from (s0, ṡ0),
    brake as hard as the torque (and acceleration) limits allow (s̈ = D, the smallest admissible, from
    Pinocchio's RNEA directly; RK4 in s on y = ṡ²). Every admissible trajectory from
    (s0, ṡ0) stays above this one while both are in X (comparison principle for
    y' = 2 s̈ ≥ 2 D(s, y)), so if it leaves X through the top (D > A, or above a
    joint-velocity limit), no admissible trajectory from (s0, ṡ0) stays in X."""

    def __init__(self, built: corpus.Built) -> None:
        self.built, self.model = built, built.robot.model
        self.data = self.model.createData()
        problem = built.problem()
        self.tau_min, self.tau_max = problem.torque.nominal()
        self.v = (np.asarray(built.robot.velocity_limits, dtype=float)
                  if built.case.joint_velocity_limits else None)
        self.acc = (np.asarray(built.case.joint_acceleration_limits, dtype=float)
                    if built.case.joint_acceleration_limits is not None else None)

    def bounds(self, s: float, y: float) -> tuple[float, float, float]:
        """(D, A, cap): the s̈ bounds at (s, ṡ² = y) and the joint-velocity cap on ṡ²."""
        path, m, d = self.built.path, self.model, self.data
        q, dq, ddq = path.q([s])[0], path.dq([s])[0], path.ddq([s])[0]
        zero = np.zeros(m.nv)
        g = pin.rnea(m, d, q, zero, zero)
        a = pin.rnea(m, d, q, zero, dq) - g
        b = pin.rnea(m, d, q, dq, ddq) - g
        use = np.abs(a) > 1e-12
        lo = (self.tau_min - b * y - g)[use] / a[use]
        hi = (self.tau_max - b * y - g)[use] / a[use]
        pos = a[use] > 0
        D, A = float(np.where(pos, lo, hi).max()), float(np.where(pos, hi, lo).min())
        if self.acc is not None:  # |q' s̈ + q'' ṡ²| ≤ a_max
            mv = np.abs(dq) > 1e-12
            lo_a = (-self.acc[mv] - ddq[mv] * y) / dq[mv]
            hi_a = (self.acc[mv] - ddq[mv] * y) / dq[mv]
            pa = dq[mv] > 0
            if mv.any():
                D = max(D, float(np.where(pa, lo_a, hi_a).max()))
                A = min(A, float(np.where(pa, hi_a, lo_a).min()))
        cap = np.inf
        if self.v is not None:
            moving = np.abs(dq) > 1e-12
            cap = float(np.min((self.v[moving] / np.abs(dq[moving])) ** 2))
        return D, A, cap

    def run(self, s0: float, sd0: float, s1: float, steps: int = 20000
            ) -> tuple[str, float, float]:
        """Brake from (s0, sd0) to s1: ("left X", s, ṡ), ("stopped", s, 0) or
        ("stayed", s1, ṡ)."""
        h, s, y = (s1 - s0) / steps, s0, sd0 * sd0
        f = lambda s_, y_: 2.0 * self.bounds(s_, y_)[0]  # noqa: E731
        for _ in range(steps):
            D, A, cap = self.bounds(s, y)
            if D > A + 1e-9 * max(1.0, abs(A)) or y > cap * (1 + 1e-9):
                return "left X", s, float(np.sqrt(y))
            k1 = 2.0 * D
            k2 = f(s + h / 2, y + h / 2 * k1)
            k3 = f(s + h / 2, y + h / 2 * k2)
            k4 = f(s + h, y + h * k3)
            y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            s += h
            if y <= 0.0:
                return "stopped", s, 0.0
        return "stayed", s, float(np.sqrt(y))


def check_over(case_name: str, eps: float, span: float) -> None:
    """Where Z_u is furthest above the reference, brake from Z_u(s) (and from the
    reference's value) over ``span`` in s with :class:`Braking`."""
    built = corpus.build(corpus.case_by_name(case_name))
    ref = reference(built, REF_N_QUICK)
    ras = kr.reach_avoid_set(built.problem(), built.target, eps=eps)
    zu = ras.upper(ref.s)
    m = ref.ok & np.isfinite(zu)
    i = int(np.argmax(np.where(m, zu - ref.hi, -np.inf)))
    s0 = float(ref.s[i])
    print(f"{case_name} eps={eps:g}: max Z_u - reference = {zu[i] - ref.hi[i]:+.3e} at s = "
          f"{s0:.7f} (Z_u {zu[i]:.6f}, reference {ref.hi[i]:.6f}, C_u "
          f"{built.problem().velocity_limit([s0])[0]:.6f})")
    brake = Braking(built)
    for label, sd0 in (("Z_u", zu[i]), ("reference", ref.hi[i])):
        how, s_end, sd_end = brake.run(s0, float(sd0), min(s0 + span, built.target.s))
        print(f"  braking hardest from ({s0:.7f}, {label} = {sd0:.6f}): {how} at s = "
              f"{s_end:.7f}, sd = {sd_end:.6f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="the quick cases only, a smaller reference and ladder")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                    help="time kinoreach and toppra by wall time or by CPU time")
    ap.add_argument("--eps", type=float, nargs="+", default=list(LEVELS))
    ap.add_argument("--cases", nargs="+", help="case names (default: all, or the quick ones)")
    ap.add_argument("--engine", nargs="+", default=["auto"],
                    choices=["auto", "native", "python"],
                    help="kinoreach's engines to time (IntegrationOptions.engine), each "
                         "against the same reference and toppra runs")
    ap.add_argument("--profile", action="store_true",
                    help="cProfile one case (--profile-case, --profile-eps) instead")
    ap.add_argument("--profile-case", default="ur10_uniform")
    ap.add_argument("--profile-eps", type=float, default=1e-2)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--check-over", metavar="CASE",
                    help="brake from the point where Z_u is furthest above the reference "
                         "(eps from --profile-eps) instead")
    ap.add_argument("--span", type=float, default=2e-3,
                    help="how far in s --check-over brakes")
    args = ap.parse_args(argv)
    if args.profile:
        profile(args.profile_case, args.profile_eps, args.top)
        return 0
    if args.check_over:
        check_over(args.check_over, args.profile_eps, args.span)
        return 0
    global clock
    clock = CLOCKS[args.clock]
    levels = tuple(sorted(args.eps, reverse=True))
    chosen = [c for c in corpus.cases()
              if (args.cases and c.name in args.cases) or
              (not args.cases and (c.quick or not args.quick))]
    ref_n = REF_N_QUICK if args.quick else REF_N
    n_max = LADDER[-3] if args.quick else LADDER[-1]
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start; "
          f"reference {ref_n} graded cells, toppra ladder up to N={n_max}, best of "
          f"{args.repeats}, {args.clock} clock", flush=True)
    t_all = time.perf_counter()
    results = []
    for case in chosen:
        res = run_case(case, levels, args.repeats, ref_n, n_max, tuple(args.engine))
        print_case(res)
        if not res.kr[levels[0]].failure:
            res.traj = trajectory_costs(corpus.build(case), levels[0])
        results.append(res)
    for engine in args.engine:
        print(f"\nkinoreach engine: {engine!r} (compiled engine built: "
              f"{kr_engine.available()})")
        for res in results:
            res.kr = res.by_engine[engine]
        summary_table(results, levels)
        cost_fit(results, levels[0])
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s; load average "
          f"{os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
