"""Running a batch: the Dask cluster it runs on, submitting the jobs and storing
each result as it arrives (:func:`run`)."""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import math
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, TextIO

from ..._util.files import interrupts_deferred
from ...errors import InvalidInputError
from .jobs import Job, expand_jobs
from .store import STATUSES, BatchReport, JobResult, _Store, split_record
from .worker import PLUGIN_NAME, _execute, _failure, _plugin_class, _RunnerPool

if TYPE_CHECKING:
    from distributed import Client

#: statuses a rerun computes again (they may depend on the machine or the timeout)
REDO_DEFAULT = ("failed", "timeout")
#: per-job time limit in seconds (the reach-avoid set of the paper's UR5 takes ~0.03 s)
DEFAULT_TIMEOUT = 600.0
#: seconds to wait for an existing scheduler to answer
CONNECT_TIMEOUT = 30.0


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


#: what to install for ``kinoreach batch`` (Dask is an extra of the package)
INSTALL_DASK = 'pip install "kinoreach[dask]"'


def require_distributed(load: bool = True) -> None:
    """Import Dask's ``distributed`` (``load`` False: only find it, without the cost of
    importing it), or say how to install it.

    Raises
    ------
    InvalidInputError
        ``distributed`` is not installed (field ``batch``): the message names
        :data:`INSTALL_DASK`.
    """
    try:
        if load:
            import distributed  # noqa: F401
        elif importlib.util.find_spec("distributed") is None:
            raise ImportError("No module named 'distributed'")
    except (ImportError, ValueError) as exc:  # ValueError: a module without a spec
        raise InvalidInputError(
            f"batch: runs on Dask, which is an extra of kinoreach and is not installed "
            f"({exc}); install it with: {INSTALL_DASK}", field="batch") from exc


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def _engine(client: Client | None, scheduler: str | None, workers: int | None
            ) -> Iterator[tuple[Client, int | None, bool]]:
    """The Dask client to run on: the given one, one connected to ``scheduler``, or an
    embedded LocalCluster of ``workers`` single-threaded workers.

    The embedded workers run in this process: a job runs in a worker's child process
    anyway (:mod:`.worker`), so a worker only passes jobs and records along, and a
    worker process of its own would cost a second Python start-up with Dask's imports
    (about 1 s of wall time and 0.5 s of CPU per worker, and 0.3 s to stop). Their job
    processes are started first, so that they import kinoreach while this process
    imports Dask, and the workers are made with them (the third value: the plugin
    that owns them is installed already, not to be registered).
    """
    if client is not None:
        yield client, None, False
        return
    if scheduler is not None:
        from distributed import Client

        try:
            c = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"scheduler: cannot connect to {scheduler!r}: {exc}") from exc
        with c:
            try:
                yield c, None, False
            finally:
                release(c)  # a cluster we only visit keeps no processes of ours
        return
    n = workers or _cpu_count()
    pools = [_RunnerPool(1) for _ in range(n)]
    try:
        require_distributed()
        from distributed import Client, LocalCluster

        plugin = _plugin_class()(pools)
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=False,
                          dashboard_address=":0", silence_logs=logging.ERROR,
                          plugins=(plugin,)) as cluster, Client(cluster) as c:
            yield c, n, True
    finally:
        for pool in pools:  # the workers stop theirs when they close; any left, here
            pool.close()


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
        Also when Dask's ``distributed`` is not installed (the message names
        ``pip install "kinoreach[dask]"``).
    ConnectionError
        The scheduler cannot be reached.
    """
    t0 = time.perf_counter()
    # the embedded cluster imports Dask once its job processes are started (_engine)
    require_distributed(load=client is not None or scheduler is not None)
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
    with _Store(out) as store:
        return _run_jobs(store, job_list, redo, client=client, scheduler=scheduler,
                         workers=workers, timeout=timeout, progress=progress,
                         on_result=on_result, t0=t0)


def _run_jobs(store: _Store, job_list: Sequence[Job], redo: set[str], *,
              client: Client | None, scheduler: str | None, workers: int | None,
              timeout: float | None, progress: bool,
              on_result: Callable[[JobResult], None] | None, t0: float) -> BatchReport:
    """:func:`run` in its locked folder: reuse the results there, compute the rest."""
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
            with _engine(client, scheduler, workers) as (cl, n_workers, installed):
                n_workers = n_workers or len(cl.scheduler_info().get("workers", {}))
                _compute(cl, todo, timeout, store, results, bar,
                         len(job_list) - len(todo), on_result, register=not installed)
    except BaseException:  # also when interrupted: the manifest lists what is done
        with interrupts_deferred(), contextlib.suppress(InvalidInputError):
            store.save_manifest()  # (a full disk: the first error is the one reported)
        raise
    else:
        store.save_manifest()
    finally:
        bar.done()
    final = {jid: r for jid, r in results.items() if r is not None}
    return BatchReport(out=store.name, results=final,
                       computed=len(job_list) - skipped, skipped=skipped,
                       wall_time=time.perf_counter() - t0, workers=n_workers)


def _compute(cl: Client, todo: Sequence[Job], timeout: float | None, store: _Store,
             results: dict[str, JobResult | None], bar: _Progress, done: int,
             on_result: Callable[[JobResult], None] | None, register: bool = True) -> None:
    """Submit ``todo``, store each result as it arrives (``done`` jobs of the batch
    have their result already; ``register``: install the job processes' plugin on the
    workers first)."""
    from distributed import as_completed

    if register:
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
                result_text = None
                try:
                    out = fut.result()
                    record = out["record"]
                    if isinstance(record, str):
                        record, result_text = split_record(record)
                    record["worker"] = out["worker"]
                except Exception as exc:
                    record = _failure(type(exc).__name__, f"engine: {exc}")
                    result_text = None
                result = store.write(job, record, result_text)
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
