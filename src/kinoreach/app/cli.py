"""The ``kinoreach`` command: ``demo``, ``solve``, ``retime``, ``check``, ``robots``
and ``batch``.

Exit codes: 0 success, 2 bad input (file, field, value or output folder, also a
full disk or a folder that cannot be written), 3
infeasible problem (empty R_ε, X empty, target outside X, x0 outside R_ε, or a
trajectory.duration outside the range the set allows), 4 the closed loop did
not reach the target (status ``missed``, ``timeout``, ``left_upper`` or
``left_lower``; the outputs are still written), 130 interrupted (Ctrl-C: the output
folder keeps the earlier run's files or holds this run's, never a mix), 1 anything
else. Every error is one
line on stderr; with ``--json`` it is also a JSON object on stdout
(``{"error": type, "field": dotted name or null, "message": text}``): the field is
the exception's own, else the dotted name its message starts with; null only for an
error about no field (an interrupt, an internal error).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path as FsPath

from .._util.memory import keep_freed_memory
from ..errors import InfeasibleError, InvalidInputError, KinoreachError
from ._fields import error_field
from ._out import EMPTY_OUT_HELP, check_out_argument

EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_INFEASIBLE, EXIT_NOT_REACHED = 0, 1, 2, 3, 4
#: the shell's code of a command stopped by Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130

DEMOS = ("ur5", "planar2r")


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", action="store_true", help="print nothing but errors")
    common.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    timed = argparse.ArgumentParser(add_help=False)
    timed.add_argument("--verbose", action="store_true",
                       help="print each phase (problem, dynamics cache, set, trajectory, "
                            "exports) with its time on stderr")
    parser = argparse.ArgumentParser(
        prog="kinoreach",
        description="Reach-avoid sets and safe velocity control of manipulators along a path.")
    from .._version import __version__
    parser.add_argument("--version", action="version", version=f"kinoreach {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser("demo", parents=[common, timed], help="run a built-in example (default: the "
                          "paper's UR5 experiment)",
                          description="Run a built-in example and write its outputs.")
    demo.add_argument("name", nargs="?", default="ur5", choices=DEMOS,
                      help="ur5 (the paper's Section VI) or planar2r (its Fig. 1)")
    demo.add_argument("--out", default="kinoreach-demo", help="output folder (default: "
                      f"%(default)s; {EMPTY_OUT_HELP})")
    demo.add_argument("--no-figures", action="store_true",
                      help="skip the PNG figures and report.html")
    solve = sub.add_parser("solve", parents=[common, timed], help="solve a problem file",
                           description="Solve a TOML problem file and write its outputs.")
    solve.add_argument("problem", help="PROBLEM.toml")
    solve.add_argument("--out", default=None, help="output folder (default: next to the file, "
                       f"named after it; {EMPTY_OUT_HELP})")
    solve.add_argument("--no-figures", action="store_true",
                       help="skip the PNG figures and report.html")
    solve.add_argument("--export-c", nargs="?", const="", default=None, metavar="FILE",
                       help="also write the controller as a C99 header: controller.h among "
                            "the outputs, or at FILE")
    from .retime import add_retime_parser

    add_retime_parser(sub, [common, timed])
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
        print(json.dumps({"error": type(exc).__name__, "field": error_field(exc),
                          "message": message, "exit_code": code}, indent=1))
    return code


def _run(args: argparse.Namespace) -> int:
    # each command imports only what it uses: `kinoreach --help` and `kinoreach
    # robots` load neither SciPy nor matplotlib, `check` no matplotlib
    if args.command == "robots":
        return _robots(args)
    check_out_argument(getattr(args, "out", None))
    if args.command == "retime":
        from .retime import retime_command

        return retime_command(args)
    from ..io.problem_file import load_problem_file
    from .solve import solve_command

    if args.command == "demo":
        from importlib import resources

        with resources.as_file(resources.files("kinoreach") / "data" / f"{args.name}.toml") as f:
            spec = load_problem_file(f)
        return solve_command(spec, FsPath(args.out), args, with_fastest=True)
    spec = load_problem_file(args.problem)
    if args.command == "check":
        from .check import run_check

        return run_check(spec, args.json, args.quiet)
    out = FsPath(args.out) if args.out is not None else FsPath(args.problem).with_suffix("")
    if args.out is None and out == FsPath(args.problem):
        out = out.with_name(out.name + "-out")
    return solve_command(spec, out, args)


def _robots(args: argparse.Namespace) -> int:
    """``kinoreach robots``: the names ``robot.name`` accepts, one per line."""
    from ..model.catalog import available

    names = available()
    if args.json:
        print(json.dumps({"robots": names}))
    elif not args.quiet:
        print("\n".join(names))
    return EXIT_OK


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
    kept by malloc (:func:`kinoreach._util.memory.keep_freed_memory`)."""
    argv = sys.argv[1:]
    if argv[:1] != ["batch"]:
        gc.disable()
        keep_freed_memory()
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
