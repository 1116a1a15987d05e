"""Drawing a run's figures to PNG, in this process or in forked children: a child
started before the run computes (:class:`FigureProcess`) imports matplotlib meanwhile
and draws the figures from their data (:mod:`kinoreach.io.plot`)."""

from __future__ import annotations

import functools
import io
import os
import pickle
import select
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def png(fig: Figure, dpi: int) -> bytes:
    """The PNG of ``fig`` at ``dpi``: zlib level 1, not 6 (the same pixels, files
    ~10-15 % larger, a third of the encoding time: ~25 ms a figure)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    return buf.getvalue()


#: a figure to draw: file name, a function making the Figure, dpi
FigureJob = tuple[str, Callable[[], "Figure"], int]


def render_figures(jobs: list[FigureJob], processes: int = 1) -> dict[str, bytes]:
    """The PNG of each job's figure, by file name.

    With ``processes`` > 1 on Linux the last job is drawn in a forked child process
    while this one draws the others (drawing is CPU-bound Python: on two cores the
    CLI's figures take ~0.6 of the time). The child only sends its PNG back through
    a pipe; a child that fails or is stopped is redone here, so the files do not
    depend on it. Forking is left to the command line (``kinoreach solve``): a
    library caller keeps ``processes=1``.
    """
    child = None
    if processes > 1 and len(jobs) > 1 and sys.platform.startswith("linux"):
        child = _fork_png(jobs[-1])
    try:
        out = {name: png(make(), dpi) for name, make, dpi in
               (jobs if child is None else jobs[:-1])}
        if child is not None:
            data = _collect_or_stop(*child)
            child = None
            name, make, dpi = jobs[-1]
            out[name] = data if data is not None else png(make(), dpi)
    finally:
        if child is not None:  # this process failed or was interrupted first
            _stop(*child)
    return out


def _fork_png(job: FigureJob) -> tuple[int, int] | None:
    """Fork a child that draws ``job`` and writes its PNG to a pipe: (pid, read end),
    None if the fork failed."""
    read, write = os.pipe()
    try:
        pid = os.fork()
    except OSError:
        os.close(read)
        os.close(write)
        return None
    if pid == 0:  # the child: draw, send, leave without atexit handlers or flushing
        code = 1
        try:
            os.close(read)
            _, make, dpi = job
            data = png(make(), dpi)
            with os.fdopen(write, "wb") as pipe:
                pipe.write(data)
            code = 0
        finally:
            os._exit(code)
    os.close(write)
    return pid, read


#: seconds the CLI waits for the figure drawn in a child before it stops the child
#: and draws the figure itself (a child that hangs must not hang the command)
FIGURE_CHILD_TIMEOUT = 120.0

#: a figure as its data (:mod:`kinoreach.io.plot`): file name, kind, data, dpi
FigureSpec = tuple[str, str, dict[str, Any], int]


def figure_jobs(specs: list[FigureSpec]) -> list[FigureJob]:
    """The :data:`FigureJob` drawing each spec (:func:`kinoreach.io.plot.draw_figure`)."""
    from . import plot

    return [(name, functools.partial(plot.draw_figure, kind, data, dpi), dpi)
            for name, kind, data, dpi in specs]


class FigureProcess:
    """A child process forked before a run computes anything, which imports
    matplotlib meanwhile (~0.4 s) and then draws the figures it is sent.

    :meth:`send` hands it the figures' data (:data:`FigureSpec`, pickled through a
    pipe, from a thread, so the caller goes on writing its other files); the child
    draws them as :func:`render_figures` does with two processes and sends the PNGs
    back; :meth:`collect` returns them, or None when the child failed, was stopped
    or took longer than :data:`FIGURE_CHILD_TIMEOUT` (the caller then draws the
    figures itself: the files never depend on the child). :meth:`stop` ends the child
    in any state; a child whose parent is gone reads end-of-file and exits.
    """

    def __init__(self, pid: int, jobs: int, results: int) -> None:
        self.pid = pid
        self._jobs: int | None = jobs
        self._results: int | None = results
        self._writer: threading.Thread | None = None

    @classmethod
    def start(cls, three_d: bool = True) -> FigureProcess | None:
        """Fork the child (Linux only; None where it cannot be forked). ``three_d``:
        also import the 3-D Axes (a workspace that is not planar)."""
        if not sys.platform.startswith("linux"):
            return None
        jobs_read, jobs_write = os.pipe()
        results_read, results_write = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            for fd in (jobs_read, jobs_write, results_read, results_write):
                os.close(fd)
            return None
        if pid == 0:  # the child: leave without atexit handlers or flushing
            code = 1
            try:
                os.close(jobs_write)
                os.close(results_read)
                _serve_figures(jobs_read, results_write, three_d)
                code = 0
            finally:
                os._exit(code)
        os.close(jobs_read)
        os.close(results_write)
        return cls(pid, jobs_write, results_read)

    def send(self, specs: list[FigureSpec]) -> None:
        """Hand the child the figures to draw (once)."""
        assert self._jobs is not None, "FigureProcess.send called twice"
        payload = pickle.dumps(specs, protocol=pickle.HIGHEST_PROTOCOL)
        fd, self._jobs = self._jobs, None

        def feed() -> None:
            try:
                with os.fdopen(fd, "wb") as pipe:
                    pipe.write(payload)
            except OSError:  # the child is gone: collect() sees it
                pass

        self._writer = threading.Thread(target=feed, name="kinoreach-figures", daemon=True)
        self._writer.start()

    def collect(self) -> dict[str, bytes] | None:
        """The PNGs by file name, None if the child did not draw them all; the child
        is reaped either way."""
        if self._results is None or self._writer is None:
            return None
        results, self._results = self._results, None
        data = _collect_or_stop(self.pid, results)
        self._writer.join()
        if data is None:
            return None
        try:
            pngs = pickle.loads(data)
        except Exception:  # a truncated message
            return None
        return pngs if isinstance(pngs, dict) else None

    def stop(self) -> None:
        """Stop the child and release the pipes (nothing if collected already)."""
        if self._jobs is not None:
            os.close(self._jobs)
            self._jobs = None
        if self._results is not None:
            results, self._results = self._results, None
            _stop(self.pid, results)
        if self._writer is not None:
            self._writer.join()


def _serve_figures(jobs: int, results: int, three_d: bool) -> None:
    """The body of a :class:`FigureProcess` child: import matplotlib, read the specs
    (end-of-file without any: nothing to draw), draw them, write the PNGs back."""
    from . import plot

    plot.load_matplotlib(three_d)
    with os.fdopen(jobs, "rb") as pipe:
        payload = pipe.read()
    if not payload:
        return
    pngs = render_figures(figure_jobs(pickle.loads(payload)), processes=2)
    with os.fdopen(results, "wb") as pipe:
        pipe.write(pickle.dumps(pngs, protocol=pickle.HIGHEST_PROTOCOL))


def _collect(pid: int, read: int) -> bytes | None:
    """The child's PNG, None if it did not exit cleanly or took longer than
    :data:`FIGURE_CHILD_TIMEOUT` (then it is stopped and reaped)."""
    chunks = []
    deadline = time.monotonic() + FIGURE_CHILD_TIMEOUT
    poller = select.poll()  # not select.select: that refuses descriptors >= 1024
    poller.register(read, select.POLLIN | select.POLLHUP)
    while True:
        left = deadline - time.monotonic()
        if left <= 0.0 or not poller.poll(max(int(left * 1000), 1)):
            _stop(pid, read)
            return None
        chunk = os.read(read, 1 << 20)
        if not chunk:
            break
        chunks.append(chunk)
    os.close(read)
    _, status = os.waitpid(pid, 0)
    data = b"".join(chunks)
    return data if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0 and data else None


def _collect_or_stop(pid: int, read: int) -> bytes | None:
    """:func:`_collect`, or None with the child stopped where its exit status cannot be
    read (e.g. SIGCHLD ignored)."""
    try:
        return _collect(pid, read)
    except (OSError, ValueError):
        _stop(pid, read)
        return None


def _stop(pid: int, read: int) -> None:
    """Close the pipe, kill the child and reap it (each step tolerates having been
    done already)."""
    try:
        os.close(read)
    except OSError:
        pass
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
