"""Many problems at once on a Dask distributed cluster, with resumable results.

:func:`run` takes problem files, folders of them, JSONL files of problem tables (one
TOML-equivalent table per line) or tables given in Python, optionally multiplied by
a sweep (``vary={"target.sd_max": [1, 2, 3]}``: the cartesian product over every
varied field), and solves every job on a Dask cluster: an embedded
:class:`distributed.LocalCluster` (one single-threaded worker process per core) by
default, or an existing cluster (``client=`` or ``scheduler="tcp://host:8786"``).

Each job's result is one compact JSON file ``OUT/jobs/<job-id>.json`` (the job-id is
a hash of the job's table, so it is stable across runs), written atomically by the
client as soon as the job finishes, and ``OUT/manifest.json`` indexes them. A rerun
into the same folder skips every job that already has a result (except ``failed``
and ``timeout`` ones, which are tried again), so an interrupted batch resumes where
it stopped. :func:`load` reads a folder back as :class:`JobResult` objects.

Where a job runs
----------------
Every worker runs its jobs in a child process (one per worker thread) that it keeps
for the whole batch. The child holds the worker's cache of built problems and is
killed when a job passes its timeout (Python cannot stop a thread; killing the child
stops the job for certain and frees the worker for the next one). A child that
crashes or is killed is replaced for the next job; a worker that dies is replaced by
Dask, which reruns the jobs it held, so no job is lost.

The cache
---------
:func:`kinoreach.io.problem_file.build` builds a problem's robot, path and limits
together, so the unit a worker can reuse is the built :class:`~kinoreach.Problem`:
the cache maps the job's ``robot``, ``path`` and ``limits`` tables (as validated) to
the problem built from them. A sweep over the target or the solver settings then
loads each robot once per worker (a UR5 takes about 0.5 s to load, its reach-avoid
set about 0.03 s) and also reuses the problem's dynamics cache and boundary tables.
A Problem's cached state is a deterministic function of the problem, so a reused
problem gives the same set as a fresh one (the tests compare them to 1e-12). The
cache is the only state kept between jobs; it lives in the worker's child process
(a local of :func:`_serve`), never in this module, and is bounded
(:data:`MODEL_CACHE_SIZE` problems, least recently used dropped first).
"""

from __future__ import annotations

import argparse
import copy
import functools
import hashlib
import itertools
import json
import logging
import math
import os
import queue
import re
import subprocess
import sys
import threading
import time
import tomllib
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import IO, TYPE_CHECKING, Any, TextIO

import numpy as np

from .._version import __version__
from ..errors import InfeasibleError, InvalidInputError, KinoreachError
from ..flow.options import IntegrationOptions
from ..io.export import atomic_write
from ..io.problem_file import build, load_problem_file, parse_problem
from ..reachavoid import reach_avoid_set
from ..xset.target import Target

if TYPE_CHECKING:
    from distributed import Client

    from ..reachavoid import ReachAvoidSet
    from ..xset.problem import Problem

#: the statuses of a job, in the order of the summary table
STATUSES = ("ok", "infeasible", "bad_input", "failed", "timeout")
#: statuses a rerun computes again (they may depend on the machine or the timeout)
REDO_DEFAULT = ("failed", "timeout")
#: per-job time limit in seconds (the reach-avoid set of the paper's UR5 takes ~0.03 s)
DEFAULT_TIMEOUT = 600.0
#: time a worker's child process may take to start (import kinoreach) before its job fails
RUNNER_START_TIMEOUT = 300.0
#: built problems a worker keeps (a UR5 problem holds a few MB of tables)
MODEL_CACHE_SIZE = 8
#: seconds between two rewrites of the manifest while a batch runs
MANIFEST_INTERVAL = 2.0
#: seconds to wait for an existing scheduler to answer
CONNECT_TIMEOUT = 30.0
#: version of the layout of a job's result file
RESULT_FORMAT = 1
MANIFEST = "manifest.json"
JOBS_DIR = "jobs"
PLUGIN_NAME = "kinoreach-batch-runner"

__all__ = ["BatchReport", "Job", "JobResult", "ModelCache", "STATUSES", "batch_main",
           "expand_jobs", "job_id", "load", "parse_vary", "release", "run", "set_document",
           "solve_table"]

_FIELD_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_JOB_ID = re.compile(r"^[0-9a-f]{16}$")


# ===================================================================== jobs
@dataclass(frozen=True)
class Job:
    """One problem of a batch.

    ``table`` is the TOML-equivalent problem table (``None`` when the input could not
    be read; ``error`` then says why), ``source`` where it came from (``file``,
    ``file:line`` or ``<table k>``) and ``base_dir`` the folder a relative
    ``robot.urdf`` is read from.
    """

    id: str
    table: dict[str, Any] | None
    source: str
    base_dir: str | None = None
    error: dict[str, Any] | None = None


def job_id(table: Mapping[str, Any], base_dir: str | os.PathLike[str] | None = None) -> str:
    """The stable id of a job: 16 hex digits of the SHA-256 of its table as canonical
    JSON (sorted keys), plus the resolved ``base_dir`` when the table reads a
    relative ``robot.urdf`` (the same table in another folder is another robot)."""
    doc: dict[str, Any] = {"table": table}
    if _relative_urdf(table):
        doc["base_dir"] = str(FsPath(base_dir or ".").resolve())
    return _digest(doc)


def _digest(doc: Any) -> str:
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      default=repr)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def _relative_urdf(table: Mapping[str, Any]) -> bool:
    robot = table.get("robot") if isinstance(table, Mapping) else None
    return (isinstance(robot, Mapping) and isinstance(robot.get("urdf"), str)
            and not FsPath(robot["urdf"]).is_absolute())


def parse_vary(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["target.sd_max=1,2,3", ...]`` (the CLI's ``--vary``) as ``{field: values}``.

    Each value is read as a TOML value (``1`` an integer, ``1e-3`` a float, ``true``,
    ``[1.0, 0.8]``, ``"ur5"``); anything that is not TOML is taken as a string.
    Commas inside brackets or quotes do not split.

    Raises
    ------
    InvalidInputError
        An item is not ``FIELD=V1,V2,...``, has no value or repeats a field.
    """
    out: dict[str, list[Any]] = {}
    for item in items:
        name, sep, rest = item.partition("=")
        name = name.strip()
        if not sep or not _FIELD_NAME.match(name):
            raise InvalidInputError(f"vary: {item!r} is not FIELD=V1,V2,... with a dotted "
                                    "field such as target.sd_max", field="vary")
        if name in out:
            raise InvalidInputError(f"vary: {name!r} is given twice", field="vary")
        texts = [t.strip() for t in _split_values(rest)]
        if not texts or any(not t for t in texts):
            raise InvalidInputError(f"vary: {item!r} has an empty value", field="vary")
        out[name] = [_toml_value(t) for t in texts]
    return out


def _split_values(text: str) -> list[str]:
    """Split at the commas outside brackets and quotes."""
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def _toml_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _set_field(table: dict[str, Any], name: str, value: Any) -> None:
    """Set the dotted field ``name`` of ``table`` (making missing tables)."""
    parts = name.split(".")
    cur = table
    for k, part in enumerate(parts[:-1]):
        nxt = cur.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise InvalidInputError(f"vary: {name}: {'.'.join(parts[:k + 1])} is "
                                    f"{type(nxt).__name__} {nxt!r}, not a table", field="vary")
        cur = nxt
    cur[parts[-1]] = copy.deepcopy(value)


def expand_jobs(jobs: Any, vary: Mapping[str, Sequence[Any]] | None = None) -> list[Job]:
    """The jobs of a batch, in order and without duplicates.

    Parameters
    ----------
    jobs
        A problem file (``.toml``), a folder (its ``*.toml`` and ``*.jsonl`` files,
        sorted by name), a ``.jsonl`` file (one problem table per line), a table
        (a dict), or a list of these.
    vary
        ``{dotted field: values}``: every job is repeated for each combination of
        values (the last field varies fastest).

    Raises
    ------
    InvalidInputError
        A path does not exist, a folder holds no problem, or ``vary`` is malformed.
        (A file or line that cannot be read is a job with status ``bad_input``.)
    """
    vary = dict(vary or {})
    for name, values in vary.items():
        if not isinstance(name, str) or not _FIELD_NAME.match(name):
            raise InvalidInputError(f"vary: {name!r} is not a dotted field name", field="vary")
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise InvalidInputError(f"vary: {name}: expected a non-empty list of values, "
                                    f"got {values!r}", field="vary")
    combos = list(itertools.product(*vary.values())) if vary else [()]
    out: dict[str, Job] = {}
    for base in _base_jobs(jobs):
        variants = [base] if base.table is None else [_vary(base, dict(zip(vary, c)))
                                                      for c in combos]
        for job in variants:
            out.setdefault(job.id, job)
    return list(out.values())


def _vary(base: Job, values: Mapping[str, Any]) -> Job:
    assert base.table is not None
    table = copy.deepcopy(base.table)
    for name, value in values.items():
        _set_field(table, name, value)
    return Job(job_id(table, base.base_dir), table, base.source, base.base_dir)


def _base_jobs(jobs: Any) -> Iterator[Job]:
    items = [jobs] if isinstance(jobs, (str, os.PathLike, Mapping)) else list(jobs)
    for k, item in enumerate(items):
        if isinstance(item, Mapping):
            table = copy.deepcopy(dict(item))
            cwd = os.getcwd()  # a relative robot.urdf is read from here, on any worker
            yield Job(job_id(table, cwd), table, f"<table {k}>", cwd)
            continue
        if not isinstance(item, (str, os.PathLike)):
            raise InvalidInputError(f"jobs[{k}]: expected a path or a problem table, got "
                                    f"{type(item).__name__}", field="jobs")
        path = FsPath(item)
        if path.is_dir():
            files = sorted([*path.glob("*.toml"), *path.glob("*.jsonl")])
            if not files:
                raise InvalidInputError(f"jobs: folder {str(path)!r} has no .toml or .jsonl "
                                        "files", field="jobs")
            for f in files:
                yield from _file_jobs(f)
        elif path.exists():
            yield from _file_jobs(path)
        else:
            raise InvalidInputError(f"jobs: no such file or folder {str(path)!r}", field="jobs")


def _file_jobs(path: FsPath) -> Iterator[Job]:
    source, base_dir = str(path), str(path.parent.resolve())
    if path.suffix == ".jsonl":
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            yield _unreadable(source, base_dir, "file", f"{source}: file: cannot read: {exc}")
            return
        for n, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            where = f"{source}:{n}"
            try:
                table = json.loads(line)
            except ValueError as exc:
                yield _unreadable(where, base_dir, "file", f"{where}: file: invalid JSON: {exc}")
                continue
            if not isinstance(table, dict):
                yield _unreadable(where, base_dir, "file", f"{where}: file: expected a JSON "
                                  f"object (a problem table), got {type(table).__name__}")
                continue
            yield Job(job_id(table, base_dir), table, where, base_dir)
        return
    try:
        table = tomllib.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        try:  # the library's own message for an unreadable problem file
            load_problem_file(path)
            message = f"{source}: file: cannot read"
        except InvalidInputError as exc:
            message = str(exc)
        yield _unreadable(source, base_dir, "file", message)
        return
    yield Job(job_id(table, base_dir), table, source, base_dir)


def _unreadable(source: str, base_dir: str, field_name: str, message: str) -> Job:
    error = {"type": "ProblemFileError", "field": field_name, "message": message}
    return Job(_digest({"unreadable": source, "message": message}), None, source, base_dir,
               error)


# ========================================================= one job (any process)
class ModelCache:
    """Built problems by the job's ``robot``, ``path`` and ``limits`` tables (LRU).

    Parameters
    ----------
    size
        How many problems to keep; the least recently used is dropped first.
    """

    def __init__(self, size: int = MODEL_CACHE_SIZE) -> None:
        self.size = size
        self._items: OrderedDict[str, Problem] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> Problem | None:
        problem = self._items.get(key)
        if problem is None:
            self.misses += 1
        else:
            self.hits += 1
            self._items.move_to_end(key)
        return problem

    def put(self, key: str, problem: Problem) -> None:
        self._items[key] = problem
        self._items.move_to_end(key)
        while len(self._items) > self.size:
            self._items.popitem(last=False)


def _model_key(echo: Mapping[str, Any], base_dir: str | None) -> str:
    doc = {k: echo[k] for k in ("robot", "path", "limits")}
    if "urdf" in doc["robot"]:
        doc["base_dir"] = str(FsPath(base_dir or ".").resolve())
    return json.dumps(doc, sort_keys=True, default=repr)


def _settings(echo: Mapping[str, Any]) -> tuple[Target, float, IntegrationOptions, int]:
    """The per-job part of a validated table (defaults filled in by ``parse_problem``):
    the target, ε, the integrator options and n_scan, as ``build`` makes them."""
    tg, sv = echo["target"], echo["solver"]
    return (Target(tg["s"], tg["sd_min"], tg["sd_max"]), float(sv["eps"]),
            IntegrationOptions(rtol=sv["rtol"], atol=sv["atol"]), int(sv["n_scan"]))


def solve_table(table: Mapping[str, Any], *, source: str = "<job>",
                base_dir: str | os.PathLike[str] | None = None,
                cache: ModelCache | None = None) -> dict[str, Any]:
    """Solve one problem table; never raises for a problem's own error.

    Returns a JSON-ready record: ``status`` (``ok``, ``infeasible``, ``bad_input`` or
    ``failed``), ``error`` (``type``, ``field``, ``message``) or ``None``,
    ``result`` (see :func:`set_document`) or ``None``, ``timings_s`` and ``cached``
    (whether the problem came from ``cache``).
    """
    t0 = time.perf_counter()
    timings = {"build": 0.0, "reach_avoid_set": 0.0}
    cached = False
    try:
        kw: dict[str, Any] = {} if base_dir is None else {"base_dir": FsPath(base_dir)}
        spec = parse_problem(dict(table), source, **kw)
        echo = spec.echo()
        key = _model_key(echo, None if base_dir is None else str(base_dir))
        problem = cache.get(key) if cache is not None else None
        cached = problem is not None
        if problem is None:
            problem = build(spec).problem
            if cache is not None:
                cache.put(key, problem)
        target, eps, options, n_scan = _settings(echo)
        t1 = time.perf_counter()
        timings["build"] = t1 - t0
        ras = reach_avoid_set(problem, target, eps, options=options, n_scan=n_scan)
        timings["reach_avoid_set"] = time.perf_counter() - t1
        result = set_document(ras, echo["simulate"].get("x0"))
        status, error = "ok", None
    except Exception as exc:
        status, error, result = _status_of(exc), _error_record(exc), None
    timings["total"] = time.perf_counter() - t0
    return {"status": status, "error": error, "result": result, "timings_s": timings,
            "cached": cached}


def _status_of(exc: BaseException) -> str:
    if isinstance(exc, InfeasibleError):
        return "infeasible"
    if isinstance(exc, InvalidInputError):
        return "bad_input"
    return "failed"


def _error_record(exc: BaseException) -> dict[str, Any]:
    return {"type": type(exc).__name__, "field": getattr(exc, "field", None),
            "message": str(exc) or repr(exc)}


def set_document(ras: ReachAvoidSet, x0: Sequence[float] | None = None) -> dict[str, Any]:
    """The compact JSON record of a reach-avoid set: the summary (situation, x_a,
    x_d, intervals, ...), the windows ``[Z_l(s), Z_u(s)]`` at s_min (0 when the set
    reaches the start) and at the target c, both boundaries as polylines
    (:meth:`~kinoreach.ReachAvoidSet.polylines`) and, when the table gives
    ``simulate.x0``, whether x0 lies in the set.

    ``n_dynamics_evaluations`` counts the evaluations this job made: on a problem
    reused from the cache it leaves out those the problem had already made.
    """
    poly = ras.polylines()
    s_w = np.array([ras.s_min, ras.target.s])
    lo, up = ras.lower(s_w), ras.upper(s_w)
    doc: dict[str, Any] = dict(ras.summary())
    doc["windows"] = {name: {"s": float(s_w[k]), "sd_min": float(lo[k]), "sd_max": float(up[k])}
                      for k, name in enumerate(("start", "target"))}
    doc["boundaries"] = {"s": poly["s"], "upper": poly["upper"], "lower": poly["lower"]}
    if x0 is not None:
        doc["x0"] = list(x0)
        doc["x0_inside"] = bool(ras.contains([x0[0]], [x0[1]])[0])
    return _jsonable(doc)


def _jsonable(obj: Any) -> Any:
    """JSON-safe copy: arrays to lists, numpy scalars to Python, non-finite floats
    to None."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


def _table_json(obj: Any) -> Any:
    """A job's table for its result file: like :func:`_jsonable` but a non-finite
    number is kept as its name (``"nan"``, ``"inf"``) rather than dropped."""
    if isinstance(obj, Mapping):
        return {str(k): _table_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_table_json(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)


# ============================================== the worker's child process
def _serve(parent_pid: int) -> int:
    """The loop of a worker's child process: one JSON job per line on stdin, one JSON
    record per line on stdout, until stdin closes or the parent is gone."""
    protocol = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)  # stray prints (Python or C) go to stderr, never into the protocol
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    cache = ModelCache()
    protocol.write(json.dumps({"ready": True, "pid": os.getpid()}) + "\n")
    protocol.flush()
    for line in sys.stdin:
        msg = json.loads(line)
        record = solve_table(msg["table"], source=msg["source"], base_dir=msg["base_dir"],
                             cache=cache)
        protocol.write(json.dumps(record, allow_nan=False) + "\n")
        protocol.flush()
    return 0


def _watch_parent(parent_pid: int, period: float = 0.5) -> None:
    """Exit when the parent (the Dask worker) is gone, even in the middle of a job."""
    while True:
        time.sleep(period)
        if os.getppid() != parent_pid:
            os._exit(3)


def _pump(stream: IO[str], lines: queue.Queue[str | None]) -> None:
    """Move the child's output lines to a queue (read with a timeout); None at EOF."""
    try:
        for line in stream:
            lines.put(line)
    except (OSError, ValueError):  # the pipe was closed under us
        pass
    lines.put(None)


class _Runner:
    """A child process solving one job at a time (see :func:`_serve`)."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[str] | None = None
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._ready = False
        self.pid: int | None = None

    def start(self) -> None:
        code = "import sys; from kinoreach.app.batch import _serve; sys.exit(_serve(int(sys.argv[1])))"
        self._proc = subprocess.Popen([sys.executable, "-c", code, str(os.getpid())],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, encoding="utf-8", bufsize=1)
        self._lines = queue.Queue()
        self._ready = False
        assert self._proc.stdout is not None
        threading.Thread(target=_pump, args=(self._proc.stdout, self._lines),
                         daemon=True).start()

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> None:
        proc, self._proc, self._ready = self._proc, None, False
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            try:  # its stdout is left to the reader thread, which sees the end of it
                if proc.stdin is not None:
                    proc.stdin.close()
            except OSError:
                pass

    def run(self, payload: dict[str, Any], timeout: float | None) -> str | dict[str, Any]:
        """Solve one job in the child, killing it after ``timeout`` seconds. Returns
        the child's record as its JSON line (parsed only by the client), or the
        record of a timeout or of a child that failed."""
        if not self.alive():
            self.stop()
            self.start()
        if not self._ready:
            try:
                hello = self._lines.get(timeout=RUNNER_START_TIMEOUT)
            except queue.Empty:
                hello = None
            if hello is None:
                self.stop()
                return _failure("RunnerError", "runner: the job's process did not start "
                                f"within {RUNNER_START_TIMEOUT:g} s")
            self.pid = json.loads(hello)["pid"]
            self._ready = True
        assert self._proc is not None and self._proc.stdin is not None
        t0 = time.perf_counter()
        try:
            self._proc.stdin.write(json.dumps(payload, default=str) + "\n")
            self._proc.stdin.flush()
            line = self._lines.get(timeout=timeout)
        except queue.Empty:
            self.stop()
            return {"status": "timeout", "result": None, "cached": False,
                    "timings_s": {"total": time.perf_counter() - t0},
                    "error": {"type": "Timeout", "field": "timeout",
                              "message": f"timeout: the job ran longer than {timeout:g} s "
                                         "and was stopped"}}
        except OSError:  # the child is gone (broken pipe)
            line = None
        if line is None:
            proc = self._proc
            self.stop()
            return _failure("RunnerCrashed", f"runner: the job's process ended (exit code "
                                             f"{proc.returncode}) while solving the job")
        return line


def _failure(kind: str, message: str) -> dict[str, Any]:
    return {"status": "failed", "result": None, "cached": False, "timings_s": {},
            "error": {"type": kind, "field": None, "message": message}}


class _RunnerPool:
    """A worker's runners: one per worker thread, started ahead of the first job."""

    def __init__(self, n: int) -> None:
        self._lock = threading.Lock()
        self._idle: list[_Runner] = []
        self._all: list[_Runner] = []
        for _ in range(n):
            runner = _Runner()
            runner.start()
            self._idle.append(runner)
            self._all.append(runner)

    def acquire(self) -> _Runner:
        with self._lock:
            if self._idle:
                return self._idle.pop()
            runner = _Runner()
            self._all.append(runner)
            return runner

    def release(self, runner: _Runner) -> None:
        with self._lock:
            self._idle.append(runner)

    def close(self) -> None:
        with self._lock:
            for runner in self._all:
                runner.stop()
            self._all, self._idle = [], []


@functools.cache
def _plugin_class() -> type:
    """The Dask worker plugin that owns a worker's :class:`_RunnerPool` (made on first
    use, so that importing kinoreach does not import Dask)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class _RunnerPlugin(WorkerPlugin):
        name = PLUGIN_NAME
        idempotent = True  # registered again by the next batch: keep the running pool

        def setup(self, worker: Any) -> None:
            self.pool = _RunnerPool(max(int(worker.state.nthreads), 1))

        def teardown(self, worker: Any) -> None:
            pool = getattr(self, "pool", None)
            if pool is not None:
                pool.close()

        def __getstate__(self) -> dict[str, Any]:
            return {}  # the pool lives on the worker only

    _RunnerPlugin.__module__ = __name__
    _RunnerPlugin.__qualname__ = "_RunnerPlugin"
    return _RunnerPlugin


def __getattr__(name: str) -> Any:  # PEP 562: workers unpickle the plugin class by name
    if name == "_RunnerPlugin":
        return _plugin_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _execute(payload: dict[str, Any], timeout: float | None) -> dict[str, Any]:
    """The Dask task: solve one job in a child process of this worker. Returns
    ``{"record": JSON text or dict, "worker": {address, pid, runner_pid, wall_s}}``."""
    from distributed import get_worker

    t0 = time.perf_counter()
    worker = get_worker()
    runner_pid = None
    try:
        pool: _RunnerPool = worker.plugins[PLUGIN_NAME].pool  # type: ignore[attr-defined]
        runner = pool.acquire()
        try:
            record: str | dict[str, Any] = runner.run(payload, timeout)
            runner_pid = runner.pid
        finally:
            pool.release(runner)
    except Exception as exc:
        record = _failure(type(exc).__name__, f"runner: {exc}")
    return {"record": record, "worker": {"address": worker.address, "pid": os.getpid(),
                                         "runner_pid": runner_pid,
                                         "wall_s": time.perf_counter() - t0}}


# ================================================================ results
@dataclass(frozen=True, eq=False)
class JobResult:
    """One job's result as stored in ``OUT/jobs/<id>.json``.

    ``summary`` is the reach-avoid set's summary (situation, x_a, x_d, intervals,
    ...; ``None`` unless ``status == "ok"``), ``windows`` the speed windows at the
    start (s_min) and at the target, ``s``/``upper``/``lower`` the boundaries as
    polylines, ``error`` the error record (``type``, ``field``, ``message``) of a
    job that did not succeed.
    """

    id: str
    status: str
    source: str
    table: dict[str, Any] | None
    error: dict[str, Any] | None
    timings: dict[str, float]
    summary: dict[str, Any] | None = field(default=None, repr=False)
    windows: dict[str, dict[str, float]] | None = None
    s: np.ndarray | None = field(default=None, repr=False)
    upper: np.ndarray | None = field(default=None, repr=False)
    lower: np.ndarray | None = field(default=None, repr=False)
    worker: dict[str, Any] | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def situation(self) -> str | None:
        return None if self.summary is None else self.summary["situation"]

    @property
    def time(self) -> float:
        """Seconds the job took where it ran (0 if unknown)."""
        return float(self.timings.get("total", 0.0) or 0.0)

    @classmethod
    def from_document(cls, doc: Mapping[str, Any]) -> JobResult:
        result = doc.get("result")
        summary = windows = s = upper = lower = None
        if result is not None:
            b = result["boundaries"]
            s, upper, lower = (np.array(b[k], dtype=float) for k in ("s", "upper", "lower"))
            windows = result["windows"]
            summary = {k: v for k, v in result.items() if k not in ("boundaries", "windows")}
        return cls(id=doc["id"], status=doc["status"], source=doc.get("source", ""),
                   table=doc.get("table"), error=doc.get("error"),
                   timings=dict(doc.get("timings_s") or {}), summary=summary, windows=windows,
                   s=s, upper=upper, lower=lower, worker=doc.get("worker"))


def _document(job: Job, record: Mapping[str, Any]) -> dict[str, Any]:
    return {"format": RESULT_FORMAT, "kinoreach_version": __version__, "id": job.id,
            "status": record["status"], "source": job.source,
            "table": None if job.table is None else _table_json(job.table),
            "error": record.get("error"), "timings_s": record.get("timings_s", {}),
            "cached_problem": record.get("cached", False), "worker": record.get("worker"),
            "result": record.get("result")}


class _Store:
    """The output folder: ``jobs/<id>.json`` per job and ``manifest.json``."""

    def __init__(self, out: str | os.PathLike[str]) -> None:
        self.path = FsPath(out)
        if self.path.exists() and not self.path.is_dir():
            raise InvalidInputError(f"out: {str(self.path)!r} exists and is not a folder",
                                    field="out")
        self.jobs = self.path / JOBS_DIR
        self.jobs.mkdir(parents=True, exist_ok=True)
        try:
            old = json.loads((self.path / MANIFEST).read_text())["jobs"]
            self.entries: dict[str, dict[str, Any]] = {e["id"]: e for e in old}
        except (OSError, ValueError, KeyError, TypeError):
            self.entries = {}
        self._written = 0.0
        self._pool: ThreadPoolExecutor | None = None
        self._pending: list[Future[None]] = []

    @contextmanager
    def writing_behind(self, threads: int = 2) -> Iterator[None]:
        """Within this block result files are written by background threads (the
        fsync of each file then does not hold up the next result); all are on disk,
        or the first write error is raised, when the block ends."""
        with ThreadPoolExecutor(threads, thread_name_prefix="kinoreach-batch-write") as pool:
            self._pool = pool
            try:
                yield
            finally:
                self._pool = None
        pending, self._pending = self._pending, []
        for fut in pending:
            fut.result()

    def read(self, jid: str) -> JobResult | None:
        try:
            return JobResult.from_document(json.loads((self.jobs / f"{jid}.json").read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            return None  # missing, or half-written by another tool: computed again

    def write(self, job: Job, record: Mapping[str, Any]) -> JobResult:
        doc = _document(job, record)
        path = self.jobs / f"{job.id}.json"
        text = json.dumps(doc, separators=(",", ":"), allow_nan=False)
        if self._pool is None:
            atomic_write(path, text)
        else:  # keep only the writes still running or failed
            self._pending = [f for f in self._pending if not f.done() or f.exception()]
            self._pending.append(self._pool.submit(atomic_write, path, text))
        result = JobResult.from_document(doc)
        self.note(job, result)
        return result

    def note(self, job: Job, result: JobResult | None) -> None:
        self.entries[job.id] = {"id": job.id, "source": job.source,
                                "status": "pending" if result is None else result.status,
                                "file": f"{JOBS_DIR}/{job.id}.json",
                                "time_s": None if result is None else result.time}

    def save_manifest(self, force: bool = True) -> None:
        now = time.monotonic()
        if not force and now - self._written < MANIFEST_INTERVAL:
            return
        counts = {st: 0 for st in (*STATUSES, "pending")}
        for e in self.entries.values():
            counts[e["status"]] = counts.get(e["status"], 0) + 1
        doc = {"format": RESULT_FORMAT, "kinoreach_version": __version__,
               "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "counts": counts, "jobs": list(self.entries.values())}
        atomic_write(self.path / MANIFEST, json.dumps(doc, indent=0))
        self._written = now


def load(out: str | os.PathLike[str]) -> dict[str, JobResult]:
    """Read the results of a batch folder: ``{job id: JobResult}``, in the manifest's
    order, then any result file the manifest does not list (a batch stopped between
    two manifest writes).

    Raises
    ------
    InvalidInputError
        ``out`` is not a batch folder.
    """
    path = FsPath(out)
    jobs = path / JOBS_DIR
    if not jobs.is_dir():
        raise InvalidInputError(f"out: {str(path)!r} is not a batch folder (no {JOBS_DIR}/)",
                                field="out")
    try:
        order = [e["id"] for e in json.loads((path / MANIFEST).read_text())["jobs"]]
    except (OSError, ValueError, KeyError, TypeError):
        order = []
    files = {f.stem: f for f in jobs.glob("*.json") if _JOB_ID.match(f.stem)}
    out_: dict[str, JobResult] = {}
    for jid in [*[j for j in order if j in files], *sorted(set(files) - set(order))]:
        try:
            out_[jid] = JobResult.from_document(json.loads(files[jid].read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return out_


@dataclass(frozen=True, eq=False)
class BatchReport:
    """What :func:`run` did: every job's result, how many were computed now and how
    many were already done, and the wall time."""

    out: str
    results: dict[str, JobResult]
    computed: int
    skipped: int
    wall_time: float
    workers: int | None

    @property
    def counts(self) -> dict[str, int]:
        counts = {st: 0 for st in STATUSES}
        for r in self.results.values():
            counts[r.status] = counts.get(r.status, 0) + 1
        return counts

    def times(self) -> dict[str, dict[str, float]]:
        """Per status: ``n``, ``total`` and ``mean`` seconds per job (where it ran)."""
        out: dict[str, dict[str, float]] = {}
        for st in (*STATUSES, "all"):
            t = [r.time for r in self.results.values() if st in ("all", r.status)]
            out[st] = {"n": len(t), "total": float(sum(t)),
                       "mean": float(sum(t) / len(t)) if t else 0.0,
                       "max": float(max(t)) if t else 0.0}
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"out": self.out, "jobs": len(self.results), "computed": self.computed,
                "skipped": self.skipped, "workers": self.workers,
                "wall_time_s": self.wall_time, "counts": self.counts, "time_s": self.times(),
                "problems": [{"id": r.id, "source": r.source, "status": r.status,
                              "error": r.error} for r in self.results.values() if not r.ok]}

    def table(self) -> str:
        """The summary table printed by ``kinoreach batch``."""
        where = f" on {self.workers} workers" if self.workers else ""
        lines = [(f"kinoreach batch: {len(self.results)} jobs in {self.out}/ ({self.computed} "
                  f"computed, {self.skipped} already done){where}, {self.wall_time:.2f} s"),
                 (f"  {'status':<11}{'jobs':>6}{'total (s)':>12}{'per job (s)':>13}"
                  f"{'max (s)':>10}")]
        for st, t in self.times().items():
            lines.append(f"  {st:<11}{t['n']:>6}{t['total']:>12.3f}{t['mean']:>13.4f}"
                         f"{t['max']:>10.3f}")
        return "\n".join(lines)


# ================================================================ engine
class _Progress:
    """A status line on stderr, only on a terminal."""

    def __init__(self, enabled: bool, total: int, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = enabled and self.stream.isatty()
        self.total = total
        self.t0 = time.perf_counter()

    def update(self, done: int, counts: Mapping[str, int]) -> None:
        if self.enabled:
            parts = " ".join(f"{st} {counts.get(st, 0)}" for st in STATUSES)
            self.stream.write(f"\r\033[K[kinoreach batch {time.perf_counter() - self.t0:7.1f} s]"
                              f" {done}/{self.total}  {parts}")
            self.stream.flush()

    def done(self) -> None:
        if self.enabled:
            self.stream.write("\r\033[K")
            self.stream.flush()


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def _engine(client: Client | None, scheduler: str | None, workers: int | None
            ) -> Iterator[tuple[Client, int | None]]:
    """The Dask client to run on: the given one, one connected to ``scheduler``, or an
    embedded LocalCluster of ``workers`` single-threaded worker processes."""
    if client is not None:
        yield client, None
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            c = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"scheduler: cannot connect to {scheduler!r}: {exc}") from exc
        with c:
            try:
                yield c, None
            finally:
                release(c)  # a cluster we only visit keeps no processes of ours
        return
    n = workers or _cpu_count()
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as c:
        yield c, n


def run(jobs: Any, out: str | os.PathLike[str], *, client: Client | None = None,
        timeout: float | None = DEFAULT_TIMEOUT, workers: int | None = None,
        scheduler: str | None = None, vary: Mapping[str, Sequence[Any]] | None = None,
        redo: Iterable[str] = REDO_DEFAULT, progress: bool = False,
        on_result: Callable[[JobResult], None] | None = None) -> BatchReport:
    """Solve many problems on a Dask cluster and store one result per job in ``out``.

    Parameters
    ----------
    jobs
        Problem files, folders, JSONL files of tables, tables (dicts), or a list of
        these (see :func:`expand_jobs`).
    out
        The results folder (created if needed): ``jobs/<job-id>.json`` and
        ``manifest.json``. Jobs that already have a result there are not computed
        again (unless their status is in ``redo``).
    client
        A :class:`distributed.Client` to run on (used as is, not closed).
    timeout
        Seconds one job may take (``None``: no limit); a job past it is stopped and
        recorded as ``timeout``.
    workers
        Worker processes of the embedded LocalCluster (default: one per core).
    scheduler
        Address of an existing scheduler (``"tcp://host:8786"``) instead of the
        embedded cluster. Its workers need kinoreach installed.
    vary
        ``{dotted field: values}``: a sweep, the cartesian product over the fields.
    redo
        Statuses of earlier results to compute again (default failed and timeout).
    progress
        Show a status line on stderr (only on a terminal).
    on_result
        Called in the client with each new :class:`JobResult` as it is stored.

    Returns
    -------
    BatchReport
        Every job's result (new and earlier ones), counts and times.

    Raises
    ------
    InvalidInputError
        No jobs, a missing path, a malformed ``vary``, a bad ``timeout`` or
        ``workers``, or ``out`` is a file.
    ConnectionError
        The scheduler cannot be reached.
    """
    t0 = time.perf_counter()
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not timeout > 0 or not math.isfinite(timeout)):
        raise InvalidInputError(f"timeout: must be a number of seconds > 0 or None, got "
                                f"{timeout!r}", field="timeout")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InvalidInputError(f"workers: must be an integer >= 1, got {workers!r}",
                                field="workers")
    if workers is not None and (client is not None or scheduler is not None):
        raise InvalidInputError("workers: only for the embedded cluster (not with client or "
                                "scheduler)", field="workers")
    if client is not None and scheduler is not None:
        raise InvalidInputError("scheduler: give a client or a scheduler address, not both",
                                field="scheduler")
    redo = set(redo)
    if not redo <= set(STATUSES):
        raise InvalidInputError(f"redo: unknown status {min(redo - set(STATUSES))!r} "
                                f"(statuses: {', '.join(STATUSES)})", field="redo")
    job_list = expand_jobs(jobs, vary)
    if not job_list:
        raise InvalidInputError("jobs: no jobs", field="jobs")
    store = _Store(out)
    results: dict[str, JobResult | None] = {}
    todo: list[Job] = []
    skipped = 0
    for job in job_list:
        prev = store.read(job.id)
        if prev is not None and prev.status not in redo:
            results[job.id] = prev
            store.note(job, prev)
            skipped += 1
        elif job.table is None:  # unreadable input: its result needs no engine
            results[job.id] = store.write(job, {"status": "bad_input", "error": job.error,
                                                "timings_s": {"total": 0.0}})
        else:
            results[job.id] = None
            todo.append(job)
            store.note(job, None)
    store.save_manifest()
    bar = _Progress(progress, len(job_list))
    n_workers: int | None = None
    try:
        if todo:
            with _engine(client, scheduler, workers) as (cl, n_workers):
                n_workers = n_workers or len(cl.scheduler_info().get("workers", {}))
                _compute(cl, todo, timeout, store, results, bar,
                         len(job_list) - len(todo), on_result)
    finally:  # also when interrupted: the manifest lists what is done
        store.save_manifest()
        bar.done()
    final = {jid: r for jid, r in results.items() if r is not None}
    return BatchReport(out=str(out), results=final, computed=len(job_list) - skipped,
                       skipped=skipped,
                       wall_time=time.perf_counter() - t0, workers=n_workers)


def _compute(cl: Client, todo: Sequence[Job], timeout: float | None, store: _Store,
             results: dict[str, JobResult | None], bar: _Progress, done: int,
             on_result: Callable[[JobResult], None] | None) -> None:
    """Submit ``todo``, store each result as it arrives (``done`` jobs of the batch
    have their result already)."""
    from distributed import as_completed

    cl.register_plugin(_plugin_class()(), name=PLUGIN_NAME)
    counts = {st: 0 for st in STATUSES}
    for r in results.values():
        if r is not None:
            counts[r.status] += 1
    futures = {}
    tag = uuid.uuid4().hex[:8]  # a fresh key per submission: no stale result reused
    try:
        with store.writing_behind():
            for job in todo:
                payload = {"table": job.table, "source": job.source, "base_dir": job.base_dir}
                fut = cl.submit(_execute, payload, timeout, key=f"kinoreach-{job.id}-{tag}")
                futures[fut] = job
            for fut in as_completed(futures):
                job = futures[fut]
                try:
                    out = fut.result()
                    record = out["record"]
                    record = json.loads(record) if isinstance(record, str) else record
                    record["worker"] = out["worker"]
                except Exception as exc:
                    record = _failure(type(exc).__name__, f"engine: {exc}")
                result = store.write(job, record)
                results[job.id] = result
                counts[result.status] += 1
                done += 1
                bar.update(done, counts)
                store.save_manifest(force=False)
                if on_result is not None:
                    on_result(result)
                fut.release()
    finally:
        for fut in futures:
            fut.cancel()


def release(client: Client) -> None:
    """Stop the job processes that :func:`run` left on ``client``'s workers.

    A batch on a given client or scheduler leaves each worker's job process running
    (with its cache of built problems) for the next batch, since starting one means
    importing kinoreach; the embedded cluster stops them with itself.
    """
    try:
        client.unregister_worker_plugin(PLUGIN_NAME)
    except ValueError:  # not registered
        pass


# ================================================================== CLI
EXIT_OK, EXIT_ERROR, EXIT_INPUT = 0, 1, 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="kinoreach batch",
        description="Solve many problems on a Dask cluster (an embedded LocalCluster by "
                    "default) and store one JSON result per job in --out; a rerun skips "
                    "jobs that are done.")
    p.add_argument("jobs", nargs="+", metavar="JOBS",
                   help="problem files (.toml), folders of them, or .jsonl files of tables")
    p.add_argument("--out", required=True, help="results folder (jobs/<id>.json, manifest.json)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the embedded cluster (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="S",
                   help="seconds per job before it is stopped (default: %(default)g; 0: none)")
    p.add_argument("--vary", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="sweep a dotted field, e.g. target.sd_max=1,2,3 (repeat: cartesian "
                        "product)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    return p


def batch_main(argv: Sequence[str] | None = None) -> int:
    """``kinoreach batch``: returns the exit code (0: every job has a result, whatever
    its status; 2: bad command line or jobs; 1: the engine failed)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # argparse already printed usage / help
        return EXIT_OK if exc.code in (0, None) else EXIT_INPUT
    try:
        vary = parse_vary(args.vary)
        report = run(args.jobs, args.out, scheduler=args.scheduler,
                     timeout=None if args.timeout == 0 else args.timeout,
                     workers=args.workers, vary=vary, progress=not args.quiet)
    except InvalidInputError as exc:
        print(f"kinoreach: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except (KinoreachError, ConnectionError) as exc:
        print(f"kinoreach: failed: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("kinoreach: interrupted (finished jobs are kept; rerun to resume)",
              file=sys.stderr)
        return EXIT_ERROR
    if args.json:
        print(json.dumps(report.to_dict(), indent=1))
    elif not args.quiet:
        print(report.table())
    return EXIT_OK
