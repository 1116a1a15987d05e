"""The ``kinoreach`` command: ``demo``, ``solve`` and ``check``.

Exit codes: 0 success, 2 bad input (file, field, value or output folder, also a
full disk or a folder that cannot be written), 3
infeasible problem (empty R_ε, X empty, target outside X, x0 outside R_ε, or a
trajectory.duration outside the range the set allows), 4 the closed loop did
not reach the target (status ``missed``, ``timeout``, ``left_upper`` or
``left_lower``; the outputs are still written), 130 interrupted (Ctrl-C: the output
folder keeps the earlier run's files or holds this run's, never a mix), 1 anything
else. Every error is one
line on stderr; with ``--json`` it is also a JSON object on stdout
(``{"error": type, "field": dotted name or null, "message": text}``).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path as FsPath
from typing import Any, TextIO

from ..errors import InfeasibleError, InvalidInputError, KinoreachError
from ._out import EMPTY_OUT_HELP, check_out_argument

EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_INFEASIBLE, EXIT_NOT_REACHED = 0, 1, 2, 3, 4
#: the shell's code of a command stopped by Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130

DEMOS = ("ur5", "planar2r")


class Progress:
    """A status line on stderr, shown only on a terminal and without ``--quiet``."""

    def __init__(self, enabled: bool, stream: TextIO = sys.stderr) -> None:
        self.enabled = enabled and stream.isatty()
        self.stream = stream
        self.t0 = time.perf_counter()

    def step(self, text: str) -> None:
        if self.enabled:
            self.stream.write(f"\r\033[K[kinoreach {time.perf_counter() - self.t0:6.2f} s] {text}")
            self.stream.flush()

    def done(self) -> None:
        if self.enabled:
            self.stream.write("\r\033[K")
            self.stream.flush()


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", action="store_true", help="print nothing but errors")
    common.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser = argparse.ArgumentParser(
        prog="kinoreach",
        description="Reach-avoid sets and safe velocity control of manipulators along a path.")
    from .._version import __version__
    parser.add_argument("--version", action="version", version=f"kinoreach {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser("demo", parents=[common], help="run a built-in example (default: the "
                          "paper's UR5 experiment)",
                          description="Run a built-in example and write its outputs.")
    demo.add_argument("name", nargs="?", default="ur5", choices=DEMOS,
                      help="ur5 (the paper's Section VI) or planar2r (its Fig. 1)")
    demo.add_argument("--out", default="kinoreach-demo", help="output folder (default: "
                      f"%(default)s; {EMPTY_OUT_HELP})")
    demo.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    solve = sub.add_parser("solve", parents=[common], help="solve a problem file",
                           description="Solve a TOML problem file and write its outputs.")
    solve.add_argument("problem", help="PROBLEM.toml")
    solve.add_argument("--out", default=None, help="output folder (default: next to the file, "
                       f"named after it; {EMPTY_OUT_HELP})")
    solve.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    check = sub.add_parser("check", parents=[common], help="validate a problem file",
                           description="Validate a problem file and print what was understood.")
    check.add_argument("problem", help="PROBLEM.toml")
    sub.add_parser("robots", parents=[common], help="list the robot names kinoreach can load",
                   description="List the robot names accepted by robot.name and kr.robots.load.")
    # parsed by kinoreach.app.batch itself (main hands it the rest of the command line)
    sub.add_parser("batch", add_help=False, help="solve many problem files on Dask "
                   "(kinoreach batch --help)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["batch"]:
        from .batch import batch_main
        return batch_main(argv[1:])
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed usage / help
        return EXIT_OK if exc.code in (0, None) else EXIT_INPUT
    as_json = bool(getattr(args, "json", False))
    try:
        with warnings.catch_warnings():
            # library warnings (matplotlib limits, scipy tolerances, NumPy overflow) are
            # not part of a run's output; errors are raised, never warned
            warnings.simplefilter("ignore")
            return _run(args)
    except InfeasibleError as exc:
        return _fail(exc, "infeasible", EXIT_INFEASIBLE, as_json)
    except InvalidInputError as exc:
        return _fail(exc, "error", EXIT_INPUT, as_json)
    except KinoreachError as exc:
        return _fail(exc, "failed", EXIT_ERROR, as_json)
    except KeyboardInterrupt as exc:
        return _fail(exc, "interrupted", EXIT_INTERRUPTED, as_json)
    except BrokenPipeError:  # the reader went away (kinoreach robots | head): say nothing
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_ERROR
    except (MemoryError, RecursionError) as exc:
        return _fail(exc, f"failed: {type(exc).__name__}", EXIT_ERROR, as_json)
    except Exception as exc:  # a bug: still one line, naming the exception
        return _fail(exc, f"internal error: {type(exc).__name__}", EXIT_ERROR, as_json)


def _fail(exc: BaseException, label: str, code: int, as_json: bool) -> int:
    """Report an error: one line on stderr and, with ``--json``, an object on stdout."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    print("kinoreach: interrupted" if isinstance(exc, KeyboardInterrupt)
          else f"kinoreach: {label}: {message}", file=sys.stderr)
    if as_json:
        print(json.dumps({"error": type(exc).__name__, "field": getattr(exc, "field", None),
                          "message": message, "exit_code": code}, indent=1))
    return code


def _run(args: argparse.Namespace) -> int:
    # each command imports only what it uses: `kinoreach --help` and `kinoreach
    # robots` load neither SciPy nor matplotlib, `check` no matplotlib
    if args.command == "robots":
        return _robots(args)
    check_out_argument(getattr(args, "out", None))
    from ..io.problem_file import load_problem_file

    if args.command == "demo":
        from importlib import resources

        with resources.as_file(resources.files("kinoreach") / "data" / f"{args.name}.toml") as f:
            spec = load_problem_file(f)
        return _solve(spec, FsPath(args.out), args, with_fastest=True)
    spec = load_problem_file(args.problem)
    if args.command == "check":
        return _check(spec, args)
    out = FsPath(args.out) if args.out is not None else FsPath(args.problem).with_suffix("")
    if args.out is None and out == FsPath(args.problem):
        out = out.with_name(out.name + "-out")
    return _solve(spec, out, args)


def _robots(args: argparse.Namespace) -> int:
    """``kinoreach robots``: the names ``robot.name`` accepts, one per line."""
    from ..model.catalog import available

    names = available()
    if args.json:
        print(json.dumps({"robots": names}))
    elif not args.quiet:
        print("\n".join(names))
    return EXIT_OK


def _check(spec, args) -> int:
    from ..io.problem_file import build
    from ..io.results import json_safe

    built = build(spec)
    problem = built.problem
    c_l, c_u = problem.constraint_bounds([built.target.s])
    built.target.check_inside(problem)
    summary = {"file": spec.source, "valid": True, "understood": spec.echo(),
               "robot": problem.robot.name, "joints": list(problem.robot.joint_names),
               "velocity_limit_at_target": float(c_u[0]),
               "lower_limit_at_target": float(c_l[0])}
    if args.json:  # inf (no limit binds) is written as null
        print(json.dumps(json_safe(summary), indent=1, allow_nan=False))
    elif not args.quiet:
        print(f"{spec.source}: valid")
        print(f"  robot   {problem.robot.name} ({problem.robot.nv} joints: "
              f"{', '.join(problem.robot.joint_names)})")
        print(f"  path    {spec.path.kind}")
        print(f"  limits  torque {type(problem.torque).__name__}"
              + "".join(f", {lim.name}" for lim in problem.limits))
        t = spec.target
        print(f"  target  s = {t.s}, sd in [{t.sd_min}, {t.sd_max}] "
              f"(X there: [{c_l[0]:.6g}, {c_u[0]:.6g}])")
        print(f"  solver  eps = {spec.solver.eps}")
        if spec.simulate.x0 is not None:
            print(f"  x0      {spec.simulate.x0}")
        if built.trajectory is not None:
            print(f"  traj    {_describe(built.trajectory)}")
    return EXIT_OK


def _describe(plan) -> str:
    """One line for a TrajectoryPlan: kind, duration, x0 and where it came from."""
    what = plan.kind + (f" ({plan.duration:g} s)" if plan.duration is not None else "")
    origin = "rest at s = 0, the default" if plan.x0_default else plan.x0_field
    return f"{what} from x0 = {plan.x0} ({origin}), exported every {plan.dt:g} s"


def _unenforced_velocity(problem: Any, trajectory: Any) -> list[dict[str, Any]]:
    """The robot's (URDF) joint velocity limits the problem did not enforce and the
    trajectory exceeds: joint, limit, peak |q̇| (rad/s or m/s) and the excess in %."""
    import numpy as np

    from ..model.limits import JointVelocityLimit

    v = problem.robot.velocity_limits
    if any(isinstance(lim, JointVelocityLimit) for lim in problem.limits) \
            or not np.isfinite(v).any():
        return []
    t = np.linspace(0.0, trajectory.duration, max(int(trajectory.duration * 2000), 2001))
    peak = np.abs(trajectory(t, order=1)).max(axis=0)
    return [{"joint": name, "limit": float(vi), "peak": float(pi),
             "excess_percent": 100.0 * (pi / vi - 1.0)}
            for name, vi, pi in zip(problem.robot.joint_names, v, peak) if pi > vi]


def _solve(spec, out: FsPath, args, with_fastest: bool = False) -> int:
    from ..io.figures import FigureProcess
    from ..io.outputs import check_output_folder
    from ..io.problem_file import build

    check_output_folder(out)  # before any work: e.g. --out naming the problem file
    progress = Progress(not args.quiet)
    t0 = time.perf_counter()
    progress.step("building the problem")
    built = build(spec)
    build_time = time.perf_counter() - t0
    drawer = None
    if not getattr(args, "no_figures", False) and (os.cpu_count() or 1) > 1:
        # the figures' child imports matplotlib while this process computes (two cores);
        # plot (no matplotlib) makes the figures' data here and draws them there
        from ..io import plot  # noqa: F401

        drawer = FigureProcess.start(three_d=built.problem.robot.nv != 2)
    try:
        return _solve_built(spec, built, out, args, progress, build_time, with_fastest, drawer)
    finally:
        if drawer is not None:
            drawer.stop()


def _solve_built(spec, built, out: FsPath, args, progress: Progress, build_time: float,
                 with_fastest: bool, drawer) -> int:
    from ..io.outputs import write_outputs
    from ..io.results import json_safe
    from ..reachavoid import reach_avoid_set

    t1 = time.perf_counter()
    progress.step("computing the reach-avoid set")
    ras = reach_avoid_set(built.problem, built.target, built.eps, options=built.options,
                          n_scan=built.n_scan)
    t2 = time.perf_counter()
    plan = built.trajectory
    closed_loop = chosen = fastest = None
    info: dict[str, Any] | None = None
    if plan is not None:
        _check_start(ras, plan)
        if plan.kind == "theorem1":
            progress.step("simulating the closed loop")
            from ..motion.closed_loop import simulate

            closed_loop = simulate(built.problem, ras.controller(), plan.x0, built.target,
                                   dt=1.0 / built.rate, t_max=built.t_max,
                                   method="collocation")
            # exported only when it reaches the target: a run that left X or missed
            # X_T is no trajectory to send to a robot (trajectory.csv still has it)
            chosen = closed_loop.path_trajectory() if closed_loop.reached else None
            duration = closed_loop.t_final
        else:
            progress.step(f"computing the {plan.kind} trajectory")
            chosen = _path_trajectory(ras, plan)
            duration = chosen.duration
        _check_samples(duration, plan.dt, plan.dt_field)
        info = {"kind": plan.kind, "x0": plan.x0, "x0_from": "default (rest at s = 0)"
                if plan.x0_default else plan.x0_field, "duration_s": duration,
                "dt_s": plan.dt, "exported": chosen is not None}
        if plan.kind == "duration":
            info["requested_duration_s"] = plan.duration
    if with_fastest and plan is not None:
        progress.step("computing the fastest trajectory")
        fastest = ras.fastest(plan.x0)
        _check_samples(fastest.duration, plan.dt, plan.dt_field)
        info = {**(info or {}), "fastest_duration_s": fastest.duration}
    checked = {"trajectory": chosen, "fastest trajectory": fastest}
    if closed_loop is not None and chosen is None:
        checked["closed loop"] = closed_loop.path_trajectory()
    excess = {k: _unenforced_velocity(built.problem, tr) for k, tr in checked.items()
              if tr is not None}
    excess = {k: v for k, v in excess.items() if v}
    if excess:
        info = {**(info or {}), "unenforced_velocity_limits": excess}
    t3 = time.perf_counter()
    progress.step(f"writing outputs to {out}")
    timings = {"build": build_time, "reach_avoid_set": t2 - t1, "simulate": t3 - t2}
    write_outputs(out, ras, closed_loop, {**spec.echo(), "file_sha256": spec.file_hashes()},
                  timings,
                  figures=not getattr(args, "no_figures", False), chosen=chosen,
                  dt=plan.dt if plan is not None else 1e-3, info=info, fastest=fastest,
                  figure_processes=min(os.cpu_count() or 1, 2), figure_process=drawer)
    progress.done()
    summary = _summary(ras, closed_loop, timings, out, info)
    if args.json:
        print(json.dumps(json_safe(summary), indent=1, allow_nan=False))
    elif not args.quiet:
        _print_summary(summary)
    if closed_loop is not None and closed_loop.status != "reached":
        print(f"kinoreach: closed loop: {closed_loop.status} (the target was not reached; "
              f"outputs written to {out})", file=sys.stderr)
        return EXIT_NOT_REACHED
    return EXIT_OK


def _check_start(ras, plan) -> None:
    """x0 in R_ε, or exit 3 naming the field x0 came from."""
    if not ras.contains([plan.x0[0]], [plan.x0[1]])[0]:
        what = " (rest at s = 0, the default)" if plan.x0_default else ""
        reach = ("no admissible controller reaches the target from it" if plan.kind ==
                 "theorem1" else "no trajectory reaches the target from it inside the set")
        raise InfeasibleError(f"{plan.x0_field}: {plan.x0}{what} is outside R_eps; {reach}")


def _path_trajectory(ras, plan):
    """The fastest trajectory, or the one of ``plan.duration`` (an infeasible duration
    is exit 3 naming trajectory.duration and the range the set allows)."""
    if plan.kind == "fastest":
        return ras.fastest(plan.x0)
    try:
        return ras.trajectory(plan.x0, duration=plan.duration)
    except InfeasibleError as exc:
        message = str(exc)
        if message.startswith("duration: "):
            message = message[len("duration: "):]
        raise InfeasibleError(f"trajectory.duration: {message}") from exc


def _check_samples(duration: float, dt: float, field: str) -> None:
    """At most MAX_SAMPLES rows in an export (duration / dt)."""
    from ..io.problem_file import MAX_SAMPLES

    if duration / dt > MAX_SAMPLES:
        raise InvalidInputError(
            f"{field}: {duration:.6g} s every {dt:g} s is {duration / dt:.3g} samples, more "
            f"than {MAX_SAMPLES}; use a larger step", field=field)


def _summary(ras, trajectory, timings, out, info=None) -> dict[str, Any]:
    import numpy as np

    s = np.unique(np.clip([0.0, 0.25, 0.5, 0.75, ras.target.s], ras.s_min, ras.target.s))
    summary: dict[str, Any] = {
        "robot": ras.problem.robot.name, "situation": ras.situation,
        "x_a": ras.x_a.tolist(), "x_a_boundary": ras.x_a_boundary,
        "x_d": ras.x_d.tolist(), "x_d_boundary": ras.x_d_boundary,
        "interval_counts": ras.interval_counts(), "lower_boundary_valid": ras.lower_boundary_valid,
        "s_min": ras.s_min,
        "set": [{"s": float(si), "sd_min": float(lo), "sd_max": float(up)}
                for si, lo, up in zip(s, ras.lower(s), ras.upper(s))],
        "compute_time_s": timings["reach_avoid_set"], "output": str(out)}
    if trajectory is not None:
        summary["closed_loop"] = {"status": trajectory.status,
                                  "time_to_target_s": trajectory.t_final}
    if info is not None:
        summary["trajectory"] = info
    return summary


def _print_summary(sm: dict[str, Any]) -> None:
    c = sm["interval_counts"]
    print(f"kinoreach: {sm['robot']}")
    print(f"  situation       {sm['situation']}")
    print(f"  x_a             ({sm['x_a'][0]:.6f}, {sm['x_a'][1]:.6f}) on {sm['x_a_boundary']}")
    print(f"  x_d             ({sm['x_d'][0]:.6f}, {sm['x_d'][1]:.6f}) on {sm['x_d_boundary']}")
    print(f"  intervals       upper: {c['upper']['in']} in / {c['upper']['out']} out; "
          f"lower: {c['lower']['in']} in / {c['lower']['out']} out "
          f"({'whole lower boundary valid' if sm['lower_boundary_valid'] else 'lower extended'})")
    print("  R_eps           " + "; ".join(f"s={r['s']:.2f}: [{r['sd_min']:.4f}, {r['sd_max']:.4f}]"
                                         for r in sm["set"]))
    if "closed_loop" in sm:
        cl = sm["closed_loop"]
        print(f"  closed loop     {cl['status']} in {cl['time_to_target_s']:.4f} s")
    tr = sm.get("trajectory")
    if tr and "kind" in tr:
        x0 = ", ".join(f"{v:g}" for v in tr["x0"])
        note = "" if tr["exported"] else " (not exported: the target was not reached)"
        print(f"  trajectory      {tr['kind']} from ({x0}): {tr['duration_s']:.4f} s{note}")
    for which, rows in ((tr or {}).get("unenforced_velocity_limits") or {}).items():
        worst = ", ".join(f"{r['joint']} {r['peak']:.4g} > {r['limit']:.4g} "
                          f"(+{r['excess_percent']:.0f} %)" for r in rows)
        print(f"  warning         the {which} exceeds URDF joint velocity limits that this "
              f"problem does not enforce (limits.joint_velocity = \"none\"): {worst}")
    if tr and "fastest_duration_s" in tr:
        print(f"  fastest         {tr['fastest_duration_s']:.4f} s from the same x0 "
              "(fastest.csv, fastest_joint_trajectory.json)")
    print(f"  compute time    {sm['compute_time_s']:.3f} s")
    print(f"  outputs         {sm['output']}/")


def _keep_freed_memory() -> None:
    """Have glibc's malloc keep freed blocks for reuse: by default it returns every
    block of more than 128 KB to the system when it is freed, and a solve allocates and
    frees arrays of a few MB many times, each then page-faulted in afresh (system time
    that grows with the solve). Nothing where the C library has no ``mallopt``."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    mallopt(m_mmap_threshold, 64 << 20)
    mallopt(m_trim_threshold, 256 << 20)


def run() -> None:
    """The ``kinoreach`` console script and ``python -m kinoreach``: :func:`main`, then
    exit without the interpreter's teardown (freeing SciPy's, Pinocchio's and
    matplotlib's modules one by one, which a short command would notice). Every file
    is written (atomically, fsynced) and every child process reaped when main returns;
    only the standard streams are flushed. The ordinary exit is kept for ``batch``
    (Dask's clusters shut down at exit), when other threads or child processes are
    still running, and when flushing fails (a closed pipe: reported as before).

    But for ``batch``, a command runs without the cyclic garbage collector (its passes
    over the imported modules' objects cost more than the little cyclic garbage a
    solve leaves, whose collection frees no measurable memory) and with freed memory
    kept by malloc (:func:`_keep_freed_memory`)."""
    argv = sys.argv[1:]
    if argv[:1] != ["batch"]:
        gc.disable()
        _keep_freed_memory()
    code = main(argv)
    threads, processes = sys.modules.get("threading"), sys.modules.get("multiprocessing")
    if argv[:1] == ["batch"] or (threads is not None and threads.active_count() > 1) or (
            processes is not None and processes.active_children()):
        sys.exit(code)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:
        sys.exit(code)
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
