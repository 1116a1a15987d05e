"""Issue #24 in batch: ``[trajectory]`` jobs each write their JointTrajectory file
under --out, and a batch without Dask's ``distributed`` names ``kinoreach[dask]``."""

from __future__ import annotations

import json
import sys
import tomllib

import pytest

import kinoreach as kr
from helpers import PLANAR2R_REST as PLANAR
from kinoreach.app.cli import main


def test_batch_writes_one_joint_trajectory_per_job(tmp_path, capsys):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(PLANAR + '[trajectory]\nkind = "fastest"\ndt = 0.005\n')
    b.write_text(PLANAR.replace("end = [1.4, -0.9]", "end = [1.0, -0.5]")
                 + '[trajectory]\nkind = "duration"\nduration = 3.0\ndt = 0.005\n')
    out = tmp_path / "out"
    assert main(["batch", str(a), str(b), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    from kinoreach.app.batch import load

    results = load(out)
    assert len(results) == 2 and all(r.ok for r in results.values())
    durations = set()
    for r in results.values():
        entry = r.trajectory
        assert entry is not None and entry["file"] == f"trajectories/{r.id}.yaml"
        traj = kr.read_joint_trajectory(out / entry["file"])
        assert traj["t"][-1] == pytest.approx(entry["duration_s"], abs=1e-9)
        assert set(entry["peak_jerk"]) == set(traj["joint_names"])
        durations.add(round(entry["duration_s"], 6))
        doc = json.loads((out / "jobs" / f"{r.id}.json").read_text())
        assert "joint_trajectory_yaml" not in json.dumps(doc)  # the text is in its file
    assert 3.0 in durations and len(durations) == 2
    assert sorted(p.name for p in (out / "trajectories").iterdir()) == \
        sorted(f"{r.id}.yaml" for r in results.values())


def test_batch_trajectory_outside_the_set_is_infeasible_with_its_field():
    from kinoreach.app.batch import solve_table

    table = tomllib.loads(PLANAR + '[trajectory]\nkind = "duration"\nduration = 0.001\n')
    record = solve_table(table)
    assert record["status"] == "infeasible"
    assert record["error"]["field"] == "trajectory.duration"
    assert "joint_trajectory_yaml" not in record


def test_batch_without_distributed_names_the_extra(tmp_path, monkeypatch, capsys):
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR)
    for name in [m for m in sys.modules if m == "distributed" or m.startswith("distributed.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    from kinoreach.app import batch

    with pytest.raises(kr.InvalidInputError, match=r'pip install "kinoreach\[dask\]"') as info:
        batch.run([str(problem)], tmp_path / "out")
    assert info.value.field == "batch"
    assert main(["batch", str(problem), "--out", str(tmp_path / "out"), "--json"]) == 2
    captured = capsys.readouterr()
    assert 'pip install "kinoreach[dask]"' in captured.err
    assert json.loads(captured.out)["field"] == "batch"
