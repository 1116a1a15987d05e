"""The command line's figure process (issue #13): a child forked before the run
computes imports matplotlib meanwhile and draws the figures from their data; the
files are the same as drawn here, and a child that fails, hangs or is left over
when a run fails never changes the files nor outlives the command."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tomllib

import pytest

import kinoreach as kr
from helpers import PLANAR2R_PROBLEM
from kinoreach.io import figures, outputs
from kinoreach.io.problem_file import build, parse_problem

X0 = [0.1, 3.0]
TIMINGS = {"build": 0.0, "reach_avoid_set": 0.0, "simulate": 0.0}


@pytest.fixture(scope="module")
def run():
    built = build(parse_problem(tomllib.loads(PLANAR2R_PROBLEM)))
    ras = kr.reach_avoid_set(built.problem, built.target, built.eps, options=built.options,
                             n_scan=built.n_scan)
    loop = kr.simulate(built.problem, ras.controller(), X0, built.target)
    return ras, loop


def _write(out, run, **kw):
    ras, loop = run
    outputs.write_outputs(out, ras, loop, {"file": "p.toml"}, TIMINGS,
                         chosen=loop.path_trajectory(), dt=0.01, **kw)
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def _reaped(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def test_the_figure_process_draws_the_same_files(tmp_path, run, monkeypatch):
    here = _write(tmp_path / "here", run)
    drawer = figures.FigureProcess.start(three_d=False)
    assert drawer is not None

    def not_here(*args, **kwargs):
        raise AssertionError("the figures were to be drawn by the child")

    monkeypatch.setattr(outputs, "render_figures", not_here)  # the child forked before
    try:
        there = _write(tmp_path / "there", run, figure_process=drawer)
    finally:
        drawer.stop()
    assert there == here
    assert {"phase_plane.png", "triptych.png", "time_histories.png"} <= set(there)
    assert _reaped(drawer.pid)


@pytest.mark.parametrize("fault", ["killed", "hangs"])
def test_a_figure_process_that_fails_or_hangs_is_redone_here(tmp_path, run, monkeypatch,
                                                             fault):
    here = _write(tmp_path / "here", run)
    monkeypatch.setattr(figures, "FIGURE_CHILD_TIMEOUT", 1.0)
    drawer = figures.FigureProcess.start(three_d=False)
    assert drawer is not None
    os.kill(drawer.pid, signal.SIGKILL if fault == "killed" else signal.SIGSTOP)
    try:
        there = _write(tmp_path / "there", run, figure_process=drawer)
    finally:
        drawer.stop()
    assert there == here
    assert _reaped(drawer.pid)


def test_a_figure_process_is_stopped_when_the_run_fails(tmp_path, monkeypatch, capsys):
    import kinoreach.reachavoid as ra
    from kinoreach.app.cli import main

    started = []
    start = figures.FigureProcess.start.__func__  # type: ignore[attr-defined]
    monkeypatch.setattr(figures.FigureProcess, "start",
                        classmethod(lambda cls, **kw: started.append(start(cls, **kw))
                                    or started[-1]))

    def fails(*args, **kwargs):
        raise kr.InfeasibleError("no set today")

    monkeypatch.setattr(ra, "reach_avoid_set", fails)
    f = tmp_path / "p.toml"
    f.write_text(PLANAR2R_PROBLEM)
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    if (os.cpu_count() or 1) > 1 and sys.platform.startswith("linux"):
        assert started and started[0] is not None
        assert _reaped(started[0].pid)


def test_a_figure_process_sent_nothing_exits_on_its_own():
    drawer = figures.FigureProcess.start(three_d=False)
    assert drawer is not None
    os.close(drawer._jobs)  # type: ignore[arg-type]  # as when the parent is gone
    drawer._jobs = None
    _, status = os.waitpid(drawer.pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
    os.close(drawer._results)  # type: ignore[arg-type]
    drawer._results = None


def test_plot_imports_matplotlib_only_to_draw():
    probe = ("import sys, json\nimport kinoreach.io.plot\n"
             "before = 'matplotlib' in sys.modules\n"
             "import kinoreach.io.plot as p\np.load_matplotlib(three_d=False)\n"
             "print(json.dumps([before, 'matplotlib.figure' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, timeout=120, env={**os.environ, "MPLBACKEND": "Agg"})
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [False, True]


def test_a_run_writes_the_manifest_once_before_its_files(tmp_path, run, monkeypatch):
    saved = []
    save = outputs.OutputDir._save_manifest

    def counted(self):
        saved.append(sorted(p.name for p in self.path.iterdir() if not p.name.startswith(".")))
        save(self)

    monkeypatch.setattr(outputs.OutputDir, "_save_manifest", counted)
    files = _write(tmp_path / "o", run, figures=False)
    assert saved == [[]]  # one manifest write, before any output
    manifest = json.loads(files[".kinoreach-manifest.json"])["files"]
    assert manifest == sorted(n for n in files if not n.startswith("."))


def _module_run(*args: str) -> subprocess.CompletedProcess:
    """``python -m kinoreach ARGS`` with an atexit handler that prints "teardown"."""
    probe = ("import atexit, runpy, sys\n"
             "atexit.register(lambda: print('teardown', flush=True))\n"
             f"sys.argv = ['kinoreach', *{list(args)!r}]\n"
             "runpy.run_module('kinoreach', run_name='__main__')\n")
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "MPLBACKEND": "Agg"})


def test_the_command_leaves_without_the_interpreters_teardown(tmp_path):
    """kinoreach.app.cli.run (python -m kinoreach, the console script) flushes its output
    and exits with main's code, skipping the interpreter's teardown; batch keeps the
    ordinary exit."""
    from kinoreach.model.catalog import available

    listed = _module_run("robots")
    assert listed.returncode == 0 and listed.stdout.split() == available()
    missing = _module_run("check", str(tmp_path / "none.toml"), "--json")
    assert missing.returncode == 2 and json.loads(missing.stdout)["exit_code"] == 2
    assert "cannot read" in missing.stderr and "teardown" not in missing.stdout
    f = tmp_path / "p.toml"
    f.write_text(PLANAR2R_PROBLEM)
    solved = _module_run("solve", str(f), "--out", str(tmp_path / "o"), "--json")
    assert solved.returncode == 0 and "teardown" not in solved.stdout
    assert json.loads(solved.stdout)["closed_loop"]["status"] == "reached"
    assert (tmp_path / "o" / "time_histories.png").exists()
    helped = _module_run("batch", "--help")
    assert helped.returncode == 0 and helped.stdout.rstrip().endswith("teardown")
