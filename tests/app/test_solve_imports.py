"""What ``kinoreach solve --no-figures`` loads, on the paper's UR5 problem (the file
``kinoreach demo`` solves), run in a fresh interpreter: neither ``scipy.integrate``
nor matplotlib, unless a figure is asked for. The probe records, for each of those
modules, the kinoreach frames that imported it, so a failure names the line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

WATCHED = ("scipy.integrate", "matplotlib")

#: a fresh interpreter runs the command (kinoreach.app.cli.main, what the console
#: script runs) and prints its exit code, the watched modules loaded at the end and,
#: for each, the kinoreach frames (file:line) of its first import
PROBE = """
import json, sys, traceback
watched = {watched!r}
importers = {{}}

def hook(event, args):
    if event == "import" and args[0] in watched and args[0] not in importers:
        importers[args[0]] = [f"{{f.filename}}:{{f.lineno}}" for f in traceback.extract_stack()
                              if "kinoreach" in f.filename]

sys.addaudithook(hook)
from kinoreach.app.cli import main
code = main({argv!r})
print(json.dumps({{"code": code, "importers": importers,
                  "loaded": sorted(m for m in watched if m in sys.modules)}}))
"""


def _solve(problem: Path, out: Path, *flags: str) -> dict:
    """Run ``kinoreach solve problem --out out --quiet *flags`` in a fresh interpreter."""
    argv = ["solve", str(problem), "--out", str(out), "--quiet", *flags]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-c", PROBE.format(watched=WATCHED, argv=argv)],
                          capture_output=True, text=True, env=env, timeout=300, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def paper_problem(tmp_path_factory) -> Path:
    """The paper's UR5 problem file, as ``kinoreach demo`` reads it."""
    text = (resources.files("kinoreach") / "data" / "ur5.toml").read_text()
    assert "[simulate]" in text and 'name = "ur5"' in text
    path = tmp_path_factory.mktemp("paper") / "ur5.toml"
    path.write_text(text)
    return path


def test_the_paper_set_without_figures_loads_no_integrator_or_matplotlib(paper_problem,
                                                                        tmp_path):
    """The paper's problem without its closed loop (the set, result.json): no module
    of the watched ones is loaded at all."""
    text = paper_problem.read_text()
    set_only = tmp_path / "ur5_set.toml"
    set_only.write_text(text[:text.index("[simulate]")])
    run = _solve(set_only, tmp_path / "out", "--no-figures")
    assert run["code"] == 0
    assert run["loaded"] == [], run["importers"]
    assert json.loads((tmp_path / "out" / "result.json").read_text())["reach_avoid_set"]["situation"]


def test_the_paper_problem_without_figures_loads_no_integrator_or_matplotlib(paper_problem,
                                                                            tmp_path):
    """The paper's problem as it is (its Theorem 1 closed loop from x0 = (0.1, 2)):
    none of the watched modules either (the closed loop's last arc runs scipy's DOP853
    on floats, kinoreach.motion._dop853)."""
    run = _solve(paper_problem, tmp_path / "out", "--no-figures")
    assert run["code"] == 0
    assert run["loaded"] == [], run["importers"]
    assert (tmp_path / "out" / "trajectory.csv").exists()


def test_figures_are_still_drawn_when_asked_for(paper_problem, tmp_path):
    """Without --no-figures the run draws its figures (matplotlib is loaded, in the
    figures' child process on two cores or more, else here), so the watch above
    does not pass by drawing nothing."""
    set_only = tmp_path / "ur5_set.toml"
    text = paper_problem.read_text()
    set_only.write_text(text[:text.index("[simulate]")])
    run = _solve(set_only, tmp_path / "out")
    assert run["code"] == 0
    pngs = sorted(p.name for p in (tmp_path / "out").glob("*.png"))
    assert "phase_plane.png" in pngs, pngs
