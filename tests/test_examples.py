"""Every example script runs as a user would run it, and makes what its docstring says.

Each runs in a subprocess (so a script's ``__main__`` guard, argument parsing and
imports are exercised as from a shell), from an empty working folder, with an output
folder as its argument; the checks read back what it printed and wrote, and that it
wrote nothing anywhere else.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: seconds one example may take on a loaded 2-core machine (each takes 3-16 s alone)
TIMEOUT = 300
UR5_Q0 = np.array([np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3])


def run_example(name: str, tmp_path: Path, *args: str) -> tuple[str, Path]:
    """Run ``examples/<name>`` with ``out`` as its output folder; return its stdout and
    that folder. The working folder must stay empty but for ``out``."""
    work = tmp_path / "work"
    work.mkdir()
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg")
    # the kinoreach this test imports (an installed one, or src/ on PYTHONPATH)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(kr.__file__).resolve().parents[1]), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), str(out), *args], cwd=work,
                          env=env, capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout}\n{proc.stderr}"
    assert list(work.iterdir()) == [], f"{name} wrote into its working folder"
    return proc.stdout, out


def test_every_example_is_tested():
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    tested = sorted(name for name in globals() if name.startswith("test_0"))
    assert len(scripts) == len(tested) == 7
    assert all(script.startswith(f"{k:02d}_") for k, script in enumerate(scripts, 1))


def test_01_paper_ur5(tmp_path):
    stdout, out = run_example("01_paper_ur5.py", tmp_path)
    assert "situation: 6 (Fig. 2f)" in stdout
    assert "closed loop: reached in 0.392 s" in stdout
    assert "4.174308" in stdout  # C_u(0)
    assert (out / "phase_plane.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_02_retime_csv(tmp_path):
    stdout, out = run_example("02_retime_csv.py", tmp_path)
    assert "6 joints, retimed to" in stdout
    # kr.retime in one call and the same in its steps give the same trajectory
    one_call = stdout.split("retimed to ")[1].split()[0]
    assert f"in steps: {one_call} s" in stdout
    jt = kr.read_joint_trajectory(out / "joint_trajectory.yaml")
    robot = kr.robots.load("ur10")
    assert jt["joint_names"] == robot.joint_names
    assert jt["t"][0] == 0.0 and np.all(np.diff(jt["t"]) > 0)
    # rest to rest through the CSV's first and last waypoints
    waypoints = np.loadtxt(EXAMPLES / "ur10_50_waypoints.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(jt["positions"][[0, -1]], waypoints[[0, -1]], atol=1e-9)
    np.testing.assert_allclose(jt["velocities"][[0, -1]], 0.0, atol=1e-9)
    # the URDF's velocity limits hold on every exported point, and one of them binds
    ratio = np.abs(jt["velocities"]).max(axis=0) / robot.velocity_limits
    assert ratio.max() <= 1 + 1e-6 and ratio.max() > 0.99
    json_jt = kr.read_joint_trajectory(out / "joint_trajectory.json")
    np.testing.assert_allclose(json_jt["positions"], jt["positions"], atol=1e-9)
    csv = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert csv.shape[1] == 2 + 4 * 6
    assert csv[-1, 0] == pytest.approx(jt["t"][-1], abs=1e-9)


def test_03_fastest_and_duration(tmp_path):
    stdout, out = run_example("03_fastest_and_duration.py", tmp_path)
    assert "any duration in [0.2324, inf] s" in stdout
    fast = kr.read_joint_trajectory(out / "fastest.yaml")
    slow = kr.read_joint_trajectory(out / "slow.yaml")
    assert slow["t"][-1] == pytest.approx(1.5 * fast["t"][-1], rel=1e-6)
    # both start at x0 = (0.1, 2.0) on the line q(s) = (1 - s) q0 and end at s = 0.9
    for jt in (fast, slow):
        np.testing.assert_allclose(jt["positions"][0], 0.9 * UR5_Q0, atol=1e-9)
        np.testing.assert_allclose(jt["velocities"][0], -2.0 * UR5_Q0, atol=1e-7)
        np.testing.assert_allclose(jt["positions"][-1], 0.1 * UR5_Q0, atol=1e-7)
    rest = kr.read_joint_trajectory(out / "rest_to_rest.json")
    np.testing.assert_allclose(rest["velocities"][[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(rest["positions"][-1], 0.0, atol=1e-9)


def test_04_moving_start(tmp_path):
    stdout, out = run_example("04_moving_start.py", tmp_path)
    assert "x = (0.1, 2.0) safe: True" in stdout
    assert "closed loop from (0.1, 2.0): reached" in stdout
    assert "refused: x0: [0.1, 5.0] is not in R_eps" in stdout
    run = kr.read_joint_trajectory(out / "closed_loop.json")
    np.testing.assert_allclose(run["positions"][0], 0.9 * UR5_Q0, atol=1e-9)
    # it ends in X_T: s = 0.9 with ṡ in [2, 4]
    np.testing.assert_allclose(run["positions"][-1], 0.1 * UR5_Q0, atol=1e-6)
    speed = np.linalg.norm(run["velocities"][-1]) / np.linalg.norm(UR5_Q0)
    assert 2.0 * (1 - 1e-6) <= speed <= 4.0 * (1 + 1e-6)


def test_05_chain_and_roadmap(tmp_path):
    stdout, _ = run_example("05_chain_and_roadmap.py", tmp_path)
    lines = stdout.splitlines()
    assert "junctions: ('smooth', 'corner')" in lines[0]
    assert "= 1.167 s" in lines[1]
    assert "closed loop from (0.1, 3): reached" in lines[2]
    # routes fastest first
    assert [line.split()[0] for line in lines[3:6]] == ["A-D", "A-B-D", "A-B-C-D"]


def test_06_batch_on_dask(tmp_path):
    pytest.importorskip("distributed")
    stdout, out = run_example("06_batch_on_dask.py", tmp_path)
    assert "2 jobs" in stdout
    results = kr.batch.load(out)
    assert sorted(r.table["target"]["sd_max"] for r in results.values()) == [3.0, 4.0]
    assert {r.status for r in results.values()} == {"ok"}
    assert all(r.situation.startswith("6 (Fig. 2f)") for r in results.values())


def test_07_uncertain_payload(tmp_path):
    stdout, out = run_example("07_uncertain_payload.py", tmp_path)
    worst = {line.split(":")[0].split("for")[1].strip(): float(line.split("masses")[1].split("%")[0])
             for line in stdout.splitlines() if line.startswith("planned for")}
    assert worst["empty"] > 10 and worst["5 kg"] > 1  # each end's plan breaks at the other
    assert worst["0-5 kg"] <= 1e-4                     # the robust one holds for all
    assert "which end binds the set:" in stdout
    assert "#define UR5_HEAVY 1" in (out / "ur5_any_payload.h").read_text()
