"""Where a job runs: a child process of each Dask worker (:func:`_serve`), the
runners that start, feed and kill those children, the worker plugin that owns them
and the Dask task (:func:`_execute`)."""

from __future__ import annotations

import functools
import gc
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import IO, Any

from ..._util.memory import keep_freed_memory
from .store import record_line

#: time a worker's child process may take to start (import kinoreach) before its job fails
RUNNER_START_TIMEOUT = 300.0
PLUGIN_NAME = "kinoreach-batch-runner"


def _serve(parent_pid: int) -> int:
    """The loop of a worker's child process: one JSON job per line on stdin, one JSON
    record per line on stdout, until stdin closes or the parent is gone."""
    # Ctrl-C reaches the whole process group; the batch in front stops this process
    # itself (and it exits when its parent is gone), so a job is never recorded as
    # crashed because the user interrupted the batch
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    protocol = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)  # stray prints (Python or C) go to stderr, never into the protocol
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    from .solve import ModelCache, solve_table  # the problem stack: here, not in the client

    # a job process lives for the whole batch: malloc keeps what a set frees for the
    # next one (Dask's own setting returns it at once, :func:`keep_freed_memory`), and
    # the collector's full passes skip the imported modules' objects, which stay
    keep_freed_memory()
    gc.freeze()
    cache = ModelCache()
    protocol.write(json.dumps({"ready": True, "pid": os.getpid()}) + "\n")
    protocol.flush()
    for line in sys.stdin:
        msg = json.loads(line)
        record = solve_table(msg["table"], source=msg["source"], base_dir=msg["base_dir"],
                             cache=cache)
        protocol.write(record_line(record) + "\n")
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
        code = "import sys; from kinoreach.app.batch.worker import _serve; sys.exit(_serve(int(sys.argv[1])))"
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
    """The Dask worker plugin that owns each worker's :class:`_RunnerPool` (made on
    first use, so that importing kinoreach does not import Dask).

    A plugin registered on a cluster is a copy per worker, which starts its pool at
    setup. The embedded cluster's workers, which run in the calling process, share
    one plugin made with ``pools`` started ahead (one per worker, so that the job
    processes import kinoreach while the calling process imports Dask); each
    worker's setup takes one."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class _RunnerPlugin(WorkerPlugin):
        name = PLUGIN_NAME
        idempotent = True  # registered again by the next batch: keep the running pool

        def __init__(self, pools: Sequence[_RunnerPool] = ()) -> None:
            self._ahead = list(pools)
            self._pools: dict[Any, _RunnerPool] = {}  # by worker
            self._lock = threading.Lock()

        def setup(self, worker: Any) -> None:
            with self._lock:
                pool = self._ahead.pop() if self._ahead else None
            self._pools[worker] = pool or _RunnerPool(max(int(worker.state.nthreads), 1))

        def teardown(self, worker: Any) -> None:
            pool = self._pools.pop(worker, None)
            if pool is not None:
                pool.close()

        def pool(self, worker: Any) -> _RunnerPool:
            """The pool of ``worker``."""
            return self._pools[worker]

        def __reduce__(self) -> tuple[type, tuple[()]]:
            return type(self), ()  # the pools live on the workers only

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
        pool: _RunnerPool = worker.plugins[PLUGIN_NAME].pool(worker)  # type: ignore[attr-defined]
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
