"""A run's output folder: the files kinoreach wrote there (its manifest), refusing
to replace a user's file, and :func:`write_outputs`, which writes a run's result.json,
trajectory.csv, JointTrajectory files and figures into it.

An output folder is reused without deleting anything of the user's: kinoreach keeps a
manifest (``.kinoreach-manifest.json``) of the files it wrote there, refuses to replace
a file it did not write, and after a run removes its own files of an earlier run that
this run did not write (a ``trajectory.csv`` of a run with ``x0`` after a run without).
Every file is written to a temporary file in the same folder and then renamed over the
target, so a reader never sees half a file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

from .._util.files import (
    atomic_write,
    discard_temp,
    interrupts_deferred,
    json_text,
    out_errors,
    write_temp,
)
from ..errors import InvalidInputError
from ..motion.joint_trajectory import path_joint_trajectory_texts
from .export import trajectory_csv
from .figures import FigureProcess, FigureSpec, figure_jobs, png, render_figures
from .results import result_document

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..motion.closed_loop import ClosedLoopTrajectory
    from ..motion.path_trajectory import PathTrajectory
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
        with out_errors(self.path):
            self.path.mkdir(parents=True, exist_ok=True)
        self._manifest = self.path / MANIFEST
        with out_errors(self._manifest):
            try:
                self.owned: set[str] = set(json.loads(self._manifest.read_text())["files"])
            except (FileNotFoundError, ValueError, KeyError, TypeError):
                self.owned = set()
        self.written: list[str] = []
        self._staged: dict[str, str] = {}  # name -> its temporary file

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
            with out_errors(self._manifest):
                self._save_manifest()

    def write(self, name: str, data: bytes | str) -> FsPath:
        """Write ``name`` now (atomically; the manifest lists it first)."""
        target = self.stage(name, data)
        tmp = self._staged.pop(name)
        try:
            with out_errors(target):
                os.replace(tmp, target)
        except BaseException:
            discard_temp(tmp)
            raise
        self.written.append(name)
        return target

    def stage(self, name: str, data: bytes | str) -> FsPath:
        """Write ``name``'s content to a temporary file beside it (fsynced), to be
        renamed into place by :meth:`commit` with every other staged file."""
        target = self.path / name
        if target.exists() and name not in self.owned:
            raise InvalidInputError(
                f"out: {str(target)!r} exists and was not written by kinoreach", field="out")
        with out_errors(target):
            if name not in self.owned:  # the manifest lists it before it is written
                self.owned.add(name)
                self._save_manifest()
            old = self._staged.pop(name, None)
            if old is not None:
                discard_temp(old)
            self._staged[name] = write_temp(target, data)
        return target

    def commit(self, stale: list[str]) -> None:
        """Rename every staged file into place and remove the files among ``stale``
        that this run did not write, with Ctrl-C held back meanwhile: the folder
        holds either the earlier run's files or this run's, never a mix."""
        with interrupts_deferred():
            for name, tmp in list(self._staged.items()):
                with out_errors(self.path / name):
                    os.replace(tmp, self.path / name)
                del self._staged[name]
                self.written.append(name)
            self.remove_stale(stale)

    def discard(self) -> None:
        """Remove the staged files not committed (a run that failed or was stopped)."""
        for tmp in self._staged.values():
            discard_temp(tmp)
        self._staged = {}

    def remove_stale(self, names: list[str]) -> list[str]:
        """Delete the files among ``names`` that kinoreach wrote here in an earlier run
        (the manifest lists them) but not in this one; a user's file is never touched."""
        stale = [n for n in names if n in self.owned and n not in self.written]
        for name in stale:
            with out_errors(self.path / name):
                try:
                    (self.path / name).unlink()
                except FileNotFoundError:
                    pass
            self.owned.discard(name)
        if stale:
            with out_errors(self._manifest):
                self._save_manifest()
        return stale

    def _save_manifest(self) -> None:
        atomic_write(self._manifest, json.dumps({"files": sorted(self.owned)}, indent=1))

    def figure(self, name: str, fig: Figure, dpi: int = 130) -> FsPath:
        return self.write(name, png(fig, dpi))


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


#: every file a run may write: a re-run removes those of an earlier run it did not
#: write again (the fastest* files: ``kinoreach demo``)
OUTPUT_FILES = ["result.json", "trajectory.csv", "joint_trajectory.json",
                "joint_trajectory.yaml", "fastest.csv", "fastest_joint_trajectory.json",
                "phase_plane.png", "triptych.png", "time_histories.png", "joints.png",
                "report.html", "controller.h"]


def write_outputs(out: str | FsPath, ras: ReachAvoidSet,
                  trajectory: ClosedLoopTrajectory | None, inputs: dict[str, Any],
                  timings: dict[str, float], figures: bool = True, *,
                  chosen: PathTrajectory | None = None, dt: float = 1e-3,
                  info: dict[str, Any] | None = None,
                  fastest: PathTrajectory | None = None,
                  figure_processes: int = 1,
                  figure_process: FigureProcess | None = None,
                  extra: dict[str, bytes | str] | None = None,
                  figure_title: str | None = None,
                  fastest_label: str = "fastest") -> list[FsPath]:
    """Write result.json, trajectory.csv, the JointTrajectory files, the figures and
    the report into ``out``.

    ``trajectory`` is a closed-loop run (result.json's ``closed_loop``); ``chosen``
    the trajectory to export, sampled every ``dt`` seconds: joint_trajectory.json and
    .yaml (ROS 2 ``trajectory_msgs/JointTrajectory``). trajectory.csv, the time
    histories and the phase plane show the closed loop when there is one, else
    ``chosen``. ``info`` is result.json's ``trajectory`` entry. ``fastest`` (the demo's
    fastest trajectory from its x0) adds fastest.csv and fastest_joint_trajectory.json.
    ``figure_processes``: see :func:`render_figures`. ``figure_process``: a
    :class:`FigureProcess` started by the caller, which draws the figures while the
    other files are written (the caller stops it); the files are the same without.
    With ``figures`` the folder also gets joints.png (each joint's q, q̇, q̈ and jerk
    against its limits, for the trajectory shown) and report.html (the interactive
    page of :func:`kinoreach.io.report.report_html`, ``figure_title`` its heading;
    ``fastest_label`` the legend name of ``fastest`` in the figures and the report).
    ``extra``: more files by name (e.g. ``controller.h``), written with the others.

    The files are written beside their places first and renamed into place together
    at the end (Ctrl-C held back meanwhile), so an error or an interrupt leaves the
    folder with the earlier run's files, and a finished run leaves this run's.
    """
    folder = OutputDir(out)
    shown = trajectory if trajectory is not None else chosen
    names = ["result.json"] + ["trajectory.csv"] * (shown is not None) + \
        ["joint_trajectory.json", "joint_trajectory.yaml"] * (chosen is not None) + \
        ["fastest.csv", "fastest_joint_trajectory.json"] * (fastest is not None) + \
        (["phase_plane.png", "triptych.png"] + ["time_histories.png"] * (shown is not None)
         + ["joints.png"] * _has_joints(shown) + ["report.html"] if figures else []) + \
        sorted(extra or {})
    folder.check(names)  # before writing anything
    folder.claim(names)
    poly = ras.polylines()  # result.json's and the phase plane's
    specs: list[FigureSpec] | None = None
    if figures and figure_process is not None:
        try:
            specs = _figure_specs(ras, trajectory, chosen, fastest, info, poly, fastest_label)
        except Exception:  # raised again below, after the other files, as without the child
            specs = None
        if specs is not None:
            figure_process.send(specs)
    try:
        paths = _stage_outputs(folder, ras, trajectory, inputs, timings, figures, chosen, dt,
                               info, fastest, figure_processes, figure_process, poly, specs,
                               fastest_label)
        if figures:
            paths.append(folder.stage("report.html", _report(
                ras, trajectory, chosen, {fastest_label: fastest} if fastest else None,
                figure_title)))
        for name, data in sorted((extra or {}).items()):
            paths.append(folder.stage(name, data))
        folder.commit(OUTPUT_FILES)
    finally:  # a run that failed or was stopped leaves the earlier files as they were
        folder.discard()
    return paths


def _stage_outputs(folder: OutputDir, ras: ReachAvoidSet,
                   trajectory: ClosedLoopTrajectory | None, inputs: dict[str, Any],
                   timings: dict[str, float], figures: bool, chosen: PathTrajectory | None,
                   dt: float, info: dict[str, Any] | None, fastest: PathTrajectory | None,
                   figure_processes: int, figure_process: FigureProcess | None,
                   poly: dict[str, Any], specs: list[FigureSpec] | None,
                   fastest_label: str = "fastest") -> list[FsPath]:
    """Stage every file of :func:`write_outputs` in ``folder`` (not yet in place)."""
    shown = trajectory if trajectory is not None else chosen
    paths = [folder.stage("result.json", json_text(
        result_document(ras, trajectory, inputs, timings, info, polylines=poly)))]
    if shown is not None:
        paths.append(folder.stage("trajectory.csv", trajectory_csv(shown, dt)))
    if chosen is not None:
        json_doc, yaml_doc = path_joint_trajectory_texts(chosen, dt)
        paths.append(folder.stage("joint_trajectory.json", json_doc))
        paths.append(folder.stage("joint_trajectory.yaml", yaml_doc))
    if fastest is not None:
        paths.append(folder.stage("fastest.csv", trajectory_csv(fastest, dt)))
        paths.append(folder.stage("fastest_joint_trajectory.json",
                                  path_joint_trajectory_texts(fastest, dt)[0]))
    if figures:
        pngs = figure_process.collect() if specs is not None and figure_process else None
        if specs is None:
            specs = _figure_specs(ras, trajectory, chosen, fastest, info, poly, fastest_label)
        if pngs is None:  # no child, or it failed: drawn here, the same files
            pngs = render_figures(figure_jobs(specs), figure_processes)
        for name, _, _, _ in specs:
            paths.append(folder.stage(name, pngs[name]))
    return paths


def _has_joints(shown: object) -> bool:
    """Whether the joint-space figure can be drawn for ``shown`` (it knows its problem)."""
    return shown is not None and getattr(shown, "problem", None) is not None


def _report(ras: ReachAvoidSet, trajectory: ClosedLoopTrajectory | None,
            chosen: PathTrajectory | None, others: dict[str, PathTrajectory] | None,
            title: str | None) -> str:
    """report.html: the set, the trajectory shown (the closed loop, else ``chosen``)
    and ``others`` (by legend name), dashed."""
    from .report import report_html

    shown = trajectory if trajectory is not None else chosen
    return report_html(ras, shown, others=others, title=title)


def _figure_specs(ras: ReachAvoidSet, trajectory: ClosedLoopTrajectory | None,
                  chosen: PathTrajectory | None, fastest: PathTrajectory | None,
                  info: dict[str, Any] | None, polylines: dict[str, Any],
                  fastest_label: str = "fastest") -> list[FigureSpec]:
    """The figures of :func:`write_outputs` as data: the phase plane, the triptych
    and, with a trajectory to show, its time histories."""
    from . import plot  # no matplotlib: that is imported by the drawing

    shown = trajectory if trajectory is not None else chosen
    label = None if info is None or trajectory is not None else str(info.get("kind"))
    others: dict[str, PathTrajectory | ClosedLoopTrajectory] | None = (
        None if fastest is None else {fastest_label: fastest})
    phase = plot.phase_plane_data(ras, shown, label=label, others=others, polylines=polylines)
    specs: list[FigureSpec] = [
        ("phase_plane.png", "phase_plane", phase, 130),
        ("triptych.png", "triptych", plot.triptych_data(ras, shown, phase=phase), 100)]
    if shown is not None:
        title = None if trajectory is not None else \
            f"{label} trajectory: {shown.duration:.3f} s"  # type: ignore[union-attr]
        specs.append(("time_histories.png", "time_histories",
                      plot.time_histories_data(shown, title), 100))
    if _has_joints(shown):
        from .plot_joints import joint_histories_data

        specs.append(("joints.png", "joints", joint_histories_data(shown), 100))
    return specs
