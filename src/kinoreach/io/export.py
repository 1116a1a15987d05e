"""Writing results: atomic files, result.json, trajectory.csv, the ROS 2
JointTrajectory files (joint_trajectory.json / .yaml) and figures.

Every file is written to a temporary file in the same folder and then renamed over
the target, so a reader never sees half a file. An output folder is reused without
deleting anything of the user's: kinoreach keeps a manifest (``.kinoreach-manifest.json``)
of the files it wrote there, refuses to replace a file it did not write, and after a
run removes its own files of an earlier run that this run did not write (a
``trajectory.csv`` of a run with ``x0`` after a run without).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import math
import os
import pickle
import re
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from .._util.files import atomic_write, json_text
from ..errors import InvalidInputError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..motion.closed_loop import ClosedLoopTrajectory
    from ..motion.trajectory import PathTrajectory
    from ..reachavoid import ReachAvoidSet

MANIFEST = ".kinoreach-manifest.json"


class OutputDir:
    """A folder kinoreach writes into, guarding files it did not write.

    Every failure to create, read or write in it (read-only file system, a parent
    that is a file, ``/proc``, a manifest that is a folder) is an
    :class:`InvalidInputError` naming ``out``.
    """

    def __init__(self, path: str | FsPath) -> None:
        self.path = FsPath(path)
        check_output_folder(self.path)
        with _out_errors(self.path):
            self.path.mkdir(parents=True, exist_ok=True)
        self._manifest = self.path / MANIFEST
        with _out_errors(self._manifest):
            try:
                self.owned: set[str] = set(json.loads(self._manifest.read_text())["files"])
            except (FileNotFoundError, ValueError, KeyError, TypeError):
                self.owned = set()
        self.written: list[str] = []

    def check(self, names: list[str]) -> None:
        """Refuse before writing anything if a name is taken by a user's file."""
        for name in names:
            if (self.path / name).exists() and name not in self.owned:
                raise InvalidInputError(
                    f"out: {str(self.path / name)!r} exists and was not written by kinoreach; "
                    "move it or choose another --out folder", field="out")

    def claim(self, names: list[str]) -> None:
        """Record ``names`` in the manifest before any of them is written: one manifest
        write for a run's files instead of one per file (the manifest names a file
        before it exists, as :meth:`write` does for one file)."""
        new = set(names) - self.owned
        if new:
            self.owned |= new
            with _out_errors(self._manifest):
                self._save_manifest()

    def write(self, name: str, data: bytes | str) -> FsPath:
        target = self.path / name
        if target.exists() and name not in self.owned:
            raise InvalidInputError(
                f"out: {str(target)!r} exists and was not written by kinoreach", field="out")
        with _out_errors(target):
            if name not in self.owned:  # the manifest lists it before it is written
                self.owned.add(name)
                self._save_manifest()
            atomic_write(target, data)
        self.written.append(name)
        return target

    def remove_stale(self, names: list[str]) -> list[str]:
        """Delete the files among ``names`` that kinoreach wrote here in an earlier run
        (the manifest lists them) but not in this one; a user's file is never touched."""
        stale = [n for n in names if n in self.owned and n not in self.written]
        for name in stale:
            with _out_errors(self.path / name):
                try:
                    (self.path / name).unlink()
                except FileNotFoundError:
                    pass
            self.owned.discard(name)
        if stale:
            with _out_errors(self._manifest):
                self._save_manifest()
        return stale

    def _save_manifest(self) -> None:
        atomic_write(self._manifest, json.dumps({"files": sorted(self.owned)}, indent=1))

    def figure(self, name: str, fig: Figure, dpi: int = 130) -> FsPath:
        return self.write(name, png(fig, dpi))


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


def check_output_folder(path: str | FsPath) -> None:
    """Refuse an output folder that cannot be one, before any work is done: an
    existing non-folder (e.g. the problem file itself), a manifest that is not a
    regular file, or a nearest existing ancestor that is not a folder."""
    path = FsPath(path)
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"out: {str(path)!r} exists and is not a folder", field="out")
    manifest = path / MANIFEST
    if (manifest.exists() or manifest.is_symlink()) and not manifest.is_file():
        raise InvalidInputError(f"out: {str(manifest)!r} (kinoreach's manifest) is not a "
                                "regular file; remove it or choose another --out folder",
                                field="out")
    parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise InvalidInputError(f"out: cannot create {str(path)!r}: {str(parent)!r} is not a "
                                "folder", field="out")


@contextmanager
def _out_errors(path: FsPath) -> Iterator[None]:
    """An OS error while creating, reading or writing ``path`` as a one-line input error."""
    try:
        yield
    except OSError as exc:
        raise InvalidInputError(f"out: cannot write {str(path)!r}: {exc.strerror or exc}",
                                field="out") from exc


def json_safe(obj: Any) -> Any:
    """JSON-safe copy: arrays to lists, non-finite floats (inf, NaN) to None (null)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "biu" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()  # what the element-wise copy below gives, at once
        return json_safe(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if np.isfinite(x) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


#: version of the layout of result.json: 2 added schema_version, versions,
#: model_sha256 and the trajectory entry
RESULT_SCHEMA_VERSION = 2

#: the distributions whose versions decide a result
VERSIONED_PACKAGES = ("kinoreach", "pin", "numpy", "scipy", "example-robot-data",
                      "example-robot-data-loaders")


def package_versions() -> dict[str, str | None]:
    """Installed versions of :data:`VERSIONED_PACKAGES` (None where not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def model_sha256(model: Any) -> str:
    """SHA-256 of the Pinocchio model actually used (its text serialisation): the
    URDF with every lock, payload and limit change applied, so two results with the
    same hash come from the same dynamics."""
    return hashlib.sha256(model.saveToString().encode()).hexdigest()


def file_sha256(path: str | FsPath) -> str:
    """SHA-256 of a file's bytes (the URDF or waypoint file a problem names)."""
    return hashlib.sha256(FsPath(path).read_bytes()).hexdigest()


def result_document(ras: ReachAvoidSet, trajectory: ClosedLoopTrajectory | None,
                    inputs: dict[str, Any], timings: dict[str, float],
                    info: dict[str, Any] | None = None,
                    polylines: dict[str, Any] | None = None) -> dict[str, Any]:
    """The content of result.json; ``info`` (the chosen trajectory's kind, x0,
    duration, ...) becomes its ``trajectory`` entry; ``polylines``: the set's
    :meth:`~kinoreach.ReachAvoidSet.polylines` when the caller has them."""
    from .._version import __version__

    poly = ras.polylines() if polylines is None else polylines
    doc: dict[str, Any] = {
        "schema_version": RESULT_SCHEMA_VERSION,
        "kinoreach_version": __version__,
        "versions": package_versions(),
        "model_sha256": model_sha256(ras.problem.robot.model),
        "inputs": inputs,
        "problem": ras.problem.describe(),
        "reach_avoid_set": {**ras.summary(),
                            "upper": {"s": poly["s"], "sd": poly["upper"]},
                            "lower": {"s": poly["s"], "sd": poly["lower"]}},
        "timings_s": timings,
    }
    if trajectory is not None:
        doc["closed_loop"] = {"x0": [trajectory.s[0], trajectory.sd[0]],
                              "status": trajectory.status, "reached": trajectory.reached,
                              "time_to_target_s": trajectory.t_final,
                              "max_torque_violation": trajectory.max_torque_violation()}
    if info is not None:
        doc["trajectory"] = info
    return json_safe(doc)


def trajectory_csv(trajectory: ClosedLoopTrajectory | PathTrajectory,
                   dt: float | None = None) -> str:
    """t, s, ṡ, s̈, λ and per joint q, q̇, q̈, τ: the columns a ROS JointTrajectory
    point needs (positions, velocities, accelerations, effort, time_from_start).

    A closed-loop run gives its own samples (λ of its controller); a
    :class:`~kinoreach.PathTrajectory` is sampled every ``dt`` seconds and at its end
    (λ its actuation level, :meth:`~kinoreach.PathTrajectory.sample`).
    """
    from ..motion.trajectory import PathTrajectory

    if isinstance(trajectory, PathTrajectory):
        if dt is None:
            raise InvalidInputError("dt: a PathTrajectory is written sampled every dt "
                                    "seconds; got dt = None", field="dt")
        smp = trajectory.sample(dt)
        columns = [smp[k] for k in ("t", "s", "sd", "sdd", "lam", "q", "qd", "qdd", "tau")]
    else:
        columns = [trajectory.t, trajectory.s, trajectory.sd, trajectory.sdd, trajectory.lam,
                   trajectory.q, trajectory.dq, trajectory.ddq, trajectory.tau]
    nv = columns[-1].shape[1]
    names = trajectory.joint_names or tuple(f"joint{j}" for j in range(nv))
    header = ["t", "s", "sd", "sdd", "lambda"]
    for prefix in ("q", "dq", "ddq", "tau"):
        header += [f"{prefix}_{n}" for n in names]
    data = np.column_stack(columns)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(header)  # names may need quoting
    # numbers never do: every row in one %-format (the text f"{v:.12g}" gives)
    row = ",".join(["%.12g"] * data.shape[1]) + "\n"
    buf.write((row * data.shape[0]) % tuple(data.ravel().tolist()))
    return buf.getvalue()


#: every file a run may write: a re-run removes those of an earlier run it did not
#: write again (the fastest* files: ``kinoreach demo``)
OUTPUT_FILES = ["result.json", "trajectory.csv", "joint_trajectory.json",
                "joint_trajectory.yaml", "fastest.csv", "fastest_joint_trajectory.json",
                "phase_plane.png", "triptych.png", "time_histories.png"]


def write_outputs(out: str | FsPath, ras: ReachAvoidSet,
                  trajectory: ClosedLoopTrajectory | None, inputs: dict[str, Any],
                  timings: dict[str, float], figures: bool = True, *,
                  chosen: PathTrajectory | None = None, dt: float = 1e-3,
                  info: dict[str, Any] | None = None,
                  fastest: PathTrajectory | None = None,
                  figure_processes: int = 1,
                  figure_process: FigureProcess | None = None) -> list[FsPath]:
    """Write result.json, trajectory.csv, the JointTrajectory files and the figures
    into ``out``.

    ``trajectory`` is a closed-loop run (result.json's ``closed_loop``); ``chosen``
    the trajectory to export, sampled every ``dt`` seconds: joint_trajectory.json and
    .yaml (ROS 2 ``trajectory_msgs/JointTrajectory``). trajectory.csv, the time
    histories and the phase plane show the closed loop when there is one, else
    ``chosen``. ``info`` is result.json's ``trajectory`` entry. ``fastest`` (the demo's
    fastest trajectory from its x0) adds fastest.csv and fastest_joint_trajectory.json.
    ``figure_processes``: see :func:`render_figures`. ``figure_process``: a
    :class:`FigureProcess` started by the caller, which draws the figures while the
    other files are written (the caller stops it); the files are the same without.
    """
    folder = OutputDir(out)
    shown = trajectory if trajectory is not None else chosen
    names = ["result.json"] + ["trajectory.csv"] * (shown is not None) + \
        ["joint_trajectory.json", "joint_trajectory.yaml"] * (chosen is not None) + \
        ["fastest.csv", "fastest_joint_trajectory.json"] * (fastest is not None) + \
        (["phase_plane.png", "triptych.png"] + ["time_histories.png"] * (shown is not None)
         if figures else [])
    folder.check(names)  # before writing anything
    folder.claim(names)
    poly = ras.polylines()  # result.json's and the phase plane's
    specs: list[FigureSpec] | None = None
    if figures and figure_process is not None:
        try:
            specs = _figure_specs(ras, trajectory, chosen, fastest, info, poly)
        except Exception:  # raised again below, after the other files, as without the child
            specs = None
        if specs is not None:
            figure_process.send(specs)
    paths = [folder.write("result.json", json_text(
        result_document(ras, trajectory, inputs, timings, info, polylines=poly)))]
    if shown is not None:
        paths.append(folder.write("trajectory.csv", trajectory_csv(shown, dt)))
    if chosen is not None:
        json_doc, yaml_doc = path_joint_trajectory_texts(chosen, dt)
        paths.append(folder.write("joint_trajectory.json", json_doc))
        paths.append(folder.write("joint_trajectory.yaml", yaml_doc))
    if fastest is not None:
        paths.append(folder.write("fastest.csv", trajectory_csv(fastest, dt)))
        paths.append(folder.write("fastest_joint_trajectory.json",
                                  path_joint_trajectory_texts(fastest, dt)[0]))
    if figures:
        pngs = figure_process.collect() if specs is not None and figure_process else None
        if specs is None:
            specs = _figure_specs(ras, trajectory, chosen, fastest, info, poly)
        if pngs is None:  # no child, or it failed: drawn here, the same files
            pngs = render_figures(figure_jobs(specs), figure_processes)
        for name, _, _, _ in specs:
            paths.append(folder.write(name, pngs[name]))
    folder.remove_stale(OUTPUT_FILES)
    return paths


def _figure_specs(ras: ReachAvoidSet, trajectory: ClosedLoopTrajectory | None,
                  chosen: PathTrajectory | None, fastest: PathTrajectory | None,
                  info: dict[str, Any] | None, polylines: dict[str, Any]) -> list[FigureSpec]:
    """The figures of :func:`write_outputs` as data: the phase plane, the triptych
    and, with a trajectory to show, its time histories."""
    from . import plot  # no matplotlib: that is imported by the drawing

    shown = trajectory if trajectory is not None else chosen
    label = None if info is None or trajectory is not None else str(info.get("kind"))
    others: dict[str, PathTrajectory | ClosedLoopTrajectory] | None = (
        None if fastest is None else {"fastest": fastest})
    phase = plot.phase_plane_data(ras, shown, label=label, others=others, polylines=polylines)
    specs: list[FigureSpec] = [
        ("phase_plane.png", "phase_plane", phase, 130),
        ("triptych.png", "triptych", plot.triptych_data(ras, shown, phase=phase), 100)]
    if shown is not None:
        title = None if trajectory is not None else \
            f"{label} trajectory: {shown.duration:.3f} s"  # type: ignore[union-attr]
        specs.append(("time_histories.png", "time_histories",
                      plot.time_histories_data(shown, title), 100))
    return specs


#: the keys of a JointTrajectory point as PathTrajectory.to_joint_trajectory writes them
_POINT_KEYS = ["positions", "velocities", "accelerations", "effort", "time_from_start"]


def joint_trajectory_texts(doc: dict[str, Any]) -> tuple[str, str]:
    """The JSON (``json.dumps(doc, indent=1)``) and YAML (``yaml.safe_dump(doc,
    sort_keys=False)``) text of a JointTrajectory document.

    A document as :meth:`~kinoreach.PathTrajectory.to_joint_trajectory` makes it
    (joint names, points of four equally long lists of finite floats and a
    ``time_from_start`` of two ints) is written from one template per file filled
    with one repr per number, shared by both; any other document by
    :func:`~kinoreach._util.files.json_text` and :func:`_yaml`.
    """
    texts = _joint_trajectory_texts(doc)
    return texts if texts is not None else (json_text(doc), _yaml(doc))


def path_joint_trajectory_texts(trajectory: PathTrajectory, dt: float) -> tuple[str, str]:
    """``joint_trajectory_texts(trajectory.to_joint_trajectory(dt))``, the same text,
    filled in from the sampled arrays without making the document's dicts."""
    rows, times = trajectory._joint_trajectory_rows(dt)
    m = rows.shape[1] // 4
    if m and times and bool(np.isfinite(rows).all()):
        texts = _joint_trajectory_template(list(trajectory.joint_names), m,
                                           rows.ravel().tolist(),
                                           [v for sec_nanosec in times for v in sec_nanosec])
        if texts is not None:
            return texts
    return joint_trajectory_texts(trajectory.to_joint_trajectory(dt))


def _joint_trajectory_texts(doc: Any) -> tuple[str, str] | None:
    if type(doc) is not dict or list(doc) != ["joint_names", "points"]:
        return None
    points = doc["points"]
    if type(points) is not list or not points or type(points[0]) is not dict:
        return None
    m = len(points[0].get("positions", ()))
    floats: list[float] = []
    ints: list[int] = []
    for p in points:
        if type(p) is not dict or list(p) != _POINT_KEYS:
            return None
        for key in _POINT_KEYS[:4]:
            v = p[key]
            if type(v) is not list or len(v) != m:
                return None
            floats += v
        tfs = p["time_from_start"]
        if type(tfs) is not dict or list(tfs) != ["sec", "nanosec"] or \
                type(tfs["sec"]) is not int or type(tfs["nanosec"]) is not int:
            return None
        ints += (tfs["sec"], tfs["nanosec"])
    if m == 0 or set(map(type, floats)) != {float} or not all(map(math.isfinite, floats)):
        return None
    return _joint_trajectory_template(doc["joint_names"], m, floats, ints)


def _joint_trajectory_template(names: Any, m: int, floats: list[float], ints: list[int]
                               ) -> tuple[str, str] | None:
    """The two texts of the points: each 4 ``m`` finite floats of ``floats`` (positions,
    velocities, accelerations, effort) and 2 ints of ``ints`` (sec, nanosec), in order;
    None for joint names PyYAML writes in its own way."""
    head_lines: list[str] = []
    if not _yaml_block({"joint_names": names}, 0, head_lines, {}):
        return None  # names PyYAML writes in its own way (also not a list of strings)
    reprs = list(map(float.__repr__, floats))
    n, k = len(ints) // 2, 4 * m

    def merged(texts: list[str]) -> tuple[Any, ...]:
        out: list[Any] = []
        for i in range(n):  # a point's 4 m numbers, then its sec and nanosec
            out += texts[i * k:(i + 1) * k]
            out += ints[2 * i:2 * i + 2]
        return tuple(out)

    values = merged(reprs)
    # PyYAML writes a float's repr with ".0" before a bare exponent ("1.0e-05")
    yaml_reprs = [r.replace("e", ".0e", 1) if "e" in r and "." not in r else r for r in reprs]
    yaml_values = values if yaml_reprs == reprs else merged(yaml_reprs)
    json_point = "  {\n" + ",\n".join(
        f'   "{key}": [\n' + ",\n".join(["    %s"] * m) + "\n   ]"
        for key in _POINT_KEYS[:4]) + \
        ',\n   "time_from_start": {\n    "sec": %d,\n    "nanosec": %d\n   }\n  }'
    yaml_point = "- " + "\n  ".join(
        f"{key}:\n" + "\n".join(["  - %s"] * m) for key in _POINT_KEYS[:4]) + \
        "\n  time_from_start:\n    sec: %d\n    nanosec: %d"
    head = json_text({"joint_names": names})[:-2]  # without "\n}"
    json_doc = head + ',\n "points": [\n' + ",\n".join([json_point] * n) % values + "\n ]\n}"
    body = "\n".join([yaml_point] * n) % yaml_values
    yaml_doc = "\n".join(head_lines) + "\npoints:\n" + body + "\n"
    return json_doc, yaml_doc


def _yaml(doc: dict[str, Any]) -> str:
    """``yaml.safe_dump(doc, sort_keys=False)``: the block-style text written here
    directly for documents of plain keys, short plain strings, numbers, booleans,
    None, lists and mappings (a JointTrajectory: 50x faster than libyaml's emitter),
    else by PyYAML (libyaml's emitter when it has it). Tests compare the two.
    PyYAML is imported only for a string that is not a plain word and for the
    documents it writes itself."""
    lines: list[str] = []
    if _yaml_block(doc, 0, lines, {}):
        return "\n".join(lines) + "\n"
    import yaml

    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return yaml.dump(doc, Dumper=dumper, sort_keys=False)


#: a float's repr with an exponent and no point ("1e-05"), one per line: PyYAML
#: writes "1.0e-05"
_BARE_EXPONENT = re.compile(r"^(-?\d)e", re.MULTILINE)


#: a word PyYAML writes plain (unquoted) unless it is one of :data:`_YAML_WORDS`
_PLAIN_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: the words PyYAML's resolver reads as booleans or null (YAML 1.1): quoted
_YAML_WORDS = frozenset(
    w for base in ("yes", "no", "true", "false", "on", "off", "null")
    for w in (base, base.capitalize(), base.upper()))


def _yaml_scalar(x: Any, strings: dict[str, str | None]) -> str | None:
    """PyYAML's text of a scalar (SafeRepresenter rules), None if not one handled here."""
    if x is None:
        return "null"
    if x is True or x is False:
        return "true" if x else "false"
    if type(x) is int:
        return str(x)
    if type(x) is float:
        if x != x:
            return ".nan"
        if x in (math.inf, -math.inf):
            return ".inf" if x > 0 else "-.inf"
        text = repr(x).lower()
        return text.replace("e", ".0e", 1) if "." not in text and "e" in text else text
    if type(x) is str:
        if x not in strings:  # plain (no quotes, no folding) when PyYAML writes it so
            if 0 < len(x) <= 60 and _PLAIN_WORD.match(x) and x not in _YAML_WORDS:
                strings[x] = x  # a joint name or a key: no need to ask PyYAML
            else:
                ok = 0 < len(x) <= 60 and " " not in x and "\n" not in x
                out = _yaml_safe_dump(x) if ok else ""
                strings[x] = x if out in (x + "\n", x + "\n...\n") else None
        return strings[x]
    return None


def _yaml_safe_dump(x: str) -> str:
    import yaml

    return yaml.safe_dump(x)


def _yaml_block(node: Any, indent: int, lines: list[str], strings: dict[str, str | None],
                first: str | None = None) -> bool:
    """Append the block-style lines of a mapping or list ``node`` at ``indent``
    (``first``: the prefix of its first line, "- " of an enclosing list item)."""
    pad = " " * indent
    lead = pad if first is None else first
    if isinstance(node, dict):
        if not node:
            return False
        for key, value in node.items():
            k = _yaml_scalar(key, strings) if type(key) is str else None
            if k is None:
                return False
            if isinstance(value, (dict, list)):
                if not value:
                    lines.append(f"{lead}{k}: {'{}' if isinstance(value, dict) else '[]'}")
                else:  # a nested mapping is indented, a list in a mapping is not
                    lines.append(f"{lead}{k}:")
                    inner = indent + 2 if isinstance(value, dict) else indent
                    if not _yaml_block(value, inner, lines, strings):
                        return False
            else:
                v = _yaml_scalar(value, strings)
                if v is None:
                    return False
                lines.append(f"{lead}{k}: {v}")
            lead = pad
        return True
    if isinstance(node, list):
        if node and set(map(type, node)) == {float}:  # a JointTrajectory's vectors
            text = "\n".join(map(float.__repr__, node))
            if "n" not in text:  # no nan, no inf: _yaml_scalar's text, all at once
                text = _BARE_EXPONENT.sub(r"\1.0e", text) if "e" in text else text
                lines.append(lead + "- " + text.replace("\n", "\n" + pad + "- "))
                return True
        for item in node:
            if isinstance(item, dict) and item:
                if not _yaml_block(item, indent + 2, lines, strings, first=lead + "- "):
                    return False
            elif isinstance(item, (dict, list)):
                return False  # lists of lists and empty containers: PyYAML's own layout
            else:
                v = _yaml_scalar(item, strings)
                if v is None:
                    return False
                lines.append(f"{lead}- {v}")
            lead = pad
        return True
    return False
