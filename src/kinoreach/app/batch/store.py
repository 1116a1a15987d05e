"""The results folder of a batch: one JSON file per job, the manifest indexing
them, reading them back (:func:`load`) and the report of a run."""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from types import TracebackType
from typing import Any

import numpy as np

from ..._util.files import atomic_write, out_errors
from ..._version import __version__
from ...errors import InvalidInputError
from .jobs import Job
from .lock import FolderLock

#: the statuses of a job, in the order of the summary table
STATUSES = ("ok", "infeasible", "bad_input", "failed", "timeout")
#: seconds between two rewrites of the manifest while a batch runs
MANIFEST_INTERVAL = 2.0
#: version of the layout of a job's result file
RESULT_FORMAT = 1
MANIFEST = "manifest.json"
JOBS_DIR = "jobs"
#: the folder of the jobs' JointTrajectory files (``[trajectory]``): ``<job-id>.yaml``
TRAJECTORIES_DIR = "trajectories"
#: the key of a record's JointTrajectory text (:func:`.solve.solve_table`)
TRAJECTORY_TEXT = "joint_trajectory_yaml"

_JOB_ID = re.compile(r"^[0-9a-f]{16}$")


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
    def trajectory(self) -> dict[str, Any] | None:
        """The ``[trajectory]`` entry of an ``ok`` job that asked for one: kind, x0,
        duration, peak jerk and ``file`` (its JointTrajectory YAML, relative to the
        batch folder); None otherwise."""
        return None if self.summary is None else self.summary.get("trajectory")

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


def _document(job: Job, record: Mapping[str, Any]) -> dict[str, Any]:
    # "result" last: its text is spliced in as the job process wrote it (_document_text)
    return {"format": RESULT_FORMAT, "kinoreach_version": __version__, "id": job.id,
            "status": record["status"], "source": job.source,
            "table": None if job.table is None else _table_json(job.table),
            "error": record.get("error"), "timings_s": record.get("timings_s", {}),
            "cached_problem": record.get("cached", False), "worker": record.get("worker"),
            "result": record.get("result")}


def _compact(obj: Any) -> str:
    """The JSON text of the result files and of the job processes' records."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def _with_result_last(head: Mapping[str, Any], result_text: str) -> str:
    """The compact text of ``{**head, "result": <result_text>}`` (``head`` not empty,
    without "result")."""
    return _compact(head)[:-1] + ',"result":' + result_text + "}"


def record_line(record: Mapping[str, Any]) -> str:
    """A job process's record as one line of JSON, ``result`` last (the text
    :func:`split_record` gives back for the result file)."""
    head = {k: v for k, v in record.items() if k != "result"}
    return _with_result_last(head, _compact(record.get("result")))


def split_record(line: str) -> tuple[dict[str, Any], str | None]:
    """A record line of a job process: the record, and the text of its ``result`` as
    written there when the line is :func:`record_line`'s (else None). The result of
    a large set is ~100 kB of numbers whose text costs more than the set: the client
    writes that text into the result file instead of encoding it again."""
    line = line.rstrip("\n")
    record = json.loads(line)
    if not isinstance(record, dict) or "result" not in record or len(record) < 2:
        return record, None
    head = _compact({k: v for k, v in record.items() if k != "result"})
    prefix = head[:-1] + ',"result":'
    if line.startswith(prefix) and line.endswith("}"):
        return record, line[len(prefix):-1]
    return record, None


def _document_text(doc: dict[str, Any], result_text: str | None) -> str:
    """The compact text of a result file: ``doc``'s, with ``result_text`` (the text of
    ``doc["result"]``) written as it is."""
    if result_text is None:
        return _compact(doc)
    assert next(reversed(doc)) == "result"
    return _with_result_last({k: v for k, v in doc.items() if k != "result"}, result_text)


class _Store:
    """The output folder: ``jobs/<id>.json`` per job and ``manifest.json``."""

    def __init__(self, out: str | os.PathLike[str]) -> None:
        self.name = str(out)  # as given: the report's and the summary's
        self.path = FsPath(out)
        if self.path.exists() and not self.path.is_dir():
            raise InvalidInputError(f"out: {str(self.path)!r} exists and is not a folder",
                                    field="out")
        self.jobs = self.path / JOBS_DIR
        self.entries: dict[str, dict[str, Any]] = {}
        self._written = 0.0
        self._pool: ThreadPoolExecutor | None = None
        self._pending: list[Future[None]] = []
        self._lock = FolderLock(self.path)

    def __enter__(self) -> _Store:
        """Create the folder, take its lock (refusing while another batch holds it),
        then read its manifest: what is read is what the last batch left."""
        with out_errors(self.jobs):
            self.jobs.mkdir(parents=True, exist_ok=True)
        self._lock.__enter__()
        try:
            old = json.loads((self.path / MANIFEST).read_text())["jobs"]
            self.entries = {e["id"]: e for e in old}
        except (OSError, ValueError, KeyError, TypeError):
            self.entries = {}
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._lock.__exit__(kind, exc, tb)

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

    def write(self, job: Job, record: Mapping[str, Any],
              result_text: str | None = None) -> JobResult:
        """Store a job's record: its JointTrajectory file first (``[trajectory]``:
        ``trajectories/<id>.yaml``, named in the result as ``trajectory.file``), then
        its result file, each atomically, so a result never names a missing file.
        ``result_text``: the JSON text of ``record["result"]`` (:func:`split_record`)."""
        files: list[tuple[FsPath, str]] = []
        trajectory = record.get(TRAJECTORY_TEXT)
        if trajectory is not None and record.get("result") is not None:
            name = f"{TRAJECTORIES_DIR}/{job.id}.yaml"
            stored = dict(record["result"])
            stored["trajectory"] = {**stored.get("trajectory", {}), "file": name}
            record = {**record, "result": stored}
            result_text = None  # the result changed
            files.append((self.path / name, trajectory))
        doc = _document(job, record)
        files.append((self.jobs / f"{job.id}.json", _document_text(doc, result_text)))
        if self._pool is None:
            _write_files(files)
        else:  # keep only the writes still running or failed
            self._pending = [f for f in self._pending if not f.done() or f.exception()]
            self._pending.append(self._pool.submit(_write_files, files))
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
        _write_file(self.path / MANIFEST, json.dumps(doc, indent=0))
        self._written = now


def _write_files(files: list[tuple[FsPath, str]]) -> None:
    """Write the files in order (:func:`_write_file`), creating their folders."""
    for path, text in files:
        if not path.parent.is_dir():
            with out_errors(path.parent):
                path.parent.mkdir(parents=True, exist_ok=True)
        _write_file(path, text)


def _write_file(path: FsPath, text: str) -> None:
    """Write a file of the folder atomically; a full disk or any other OS error is the
    one-line error naming ``out`` and the file."""
    with out_errors(path):
        atomic_write(path, text)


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
