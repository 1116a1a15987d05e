"""``kinoreach batch``: the command line of :func:`kinoreach.app.batch.run`."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from ...errors import InvalidInputError, KinoreachError
from .._out import EMPTY_OUT_HELP, check_out_argument
from .engine import DEFAULT_TIMEOUT, run
from .jobs import parse_vary

EXIT_OK, EXIT_ERROR, EXIT_INPUT = 0, 1, 2
#: the shell's code of a command stopped by Ctrl-C (128 + SIGINT), as the other commands
EXIT_INTERRUPTED = 130


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="kinoreach batch",
        description="Solve many problems on a Dask cluster (an embedded LocalCluster by "
                    "default) and store one JSON result per job in --out; a rerun skips "
                    "jobs that are done.")
    p.add_argument("jobs", nargs="+", metavar="JOBS",
                   help="problem files (.toml), folders of them, or .jsonl files of tables")
    p.add_argument("--out", required=True, help="results folder (jobs/<id>.json, manifest.json;"
                   f" one batch at a time; {EMPTY_OUT_HELP})")
    p.add_argument("--workers", type=int, default=None,
                   help="workers of the embedded cluster, each solving in a process of its "
                        "own (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="S",
                   help="seconds per job before it is stopped (default: %(default)g; 0: none)")
    p.add_argument("--vary", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="sweep a dotted field of the problem file, e.g. target.sd_max=1,2,3 "
                        "(repeat: cartesian product; an unknown field is refused)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    return p


def _json_error(as_json: bool, exc: BaseException, code: int) -> int:
    """With ``--json``, the error as the other commands print it on stdout; the code."""
    if as_json:
        from .._fields import error_field

        message = " ".join(str(exc).split()) or type(exc).__name__
        print(json.dumps({"error": type(exc).__name__, "field": error_field(exc),
                          "message": message, "exit_code": code}, indent=1))
    return code


def batch_main(argv: Sequence[str] | None = None) -> int:
    """``kinoreach batch``: returns the exit code (0: every job has a result, whatever
    its status; 2: bad command line, jobs or --out, a full disk, or --out in use by
    another batch; 130: interrupted, the manifest saying which jobs are done, so a
    rerun resumes; 1: the engine failed)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # argparse already printed usage / help
        return EXIT_OK if exc.code in (0, None) else EXIT_INPUT
    try:
        check_out_argument(args.out)
        vary = parse_vary(args.vary)
        report = run(args.jobs, args.out, scheduler=args.scheduler,
                     timeout=None if args.timeout == 0 else args.timeout,
                     workers=args.workers, vary=vary, progress=not args.quiet)
    except InvalidInputError as exc:
        print(f"kinoreach: error: {exc}", file=sys.stderr)
        return _json_error(args.json, exc, EXIT_INPUT)
    except (KinoreachError, ConnectionError) as exc:
        print(f"kinoreach: failed: {exc}", file=sys.stderr)
        return _json_error(args.json, exc, EXIT_ERROR)
    except KeyboardInterrupt as exc:
        print("kinoreach: interrupted (finished jobs are kept; rerun to resume)",
              file=sys.stderr)
        return _json_error(args.json, exc, EXIT_INTERRUPTED)
    if args.json:
        print(json.dumps(report.to_dict(), indent=1))
    elif not args.quiet:
        print(report.table())
    return EXIT_OK
