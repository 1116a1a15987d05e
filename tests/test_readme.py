"""The README is a user document whose code runs as written.

Its ```python blocks are run in order in one interpreter (one namespace, named
``__main__`` as a script's would be, so the batch block's ``if __name__ ==
"__main__":`` guard runs), from a scratch folder with the repository's ``examples/``
copied beside it: a block may read ``examples/ur10_50_waypoints.csv``, and every file
a block reads is shipped or written by an earlier block.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def python_blocks(text: str) -> list[str]:
    """The README's ```python blocks, in order."""
    return _BLOCK.findall(text)


def test_readme_is_a_short_user_document():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    # the two commands, exactly
    assert "```bash\npip install . && kinoreach demo\n```" in text
    assert '```bash\npip install ".[test]" && python -m pytest\n```' in text
    # no dated history: that lives in benchmarks/RESULTS.md
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text)


def test_readme_python_blocks_run_in_order(tmp_path, monkeypatch):
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) >= 7  # the tour (5), chains and roadmaps, batch
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__main__"}
    for k, code in enumerate(blocks, 1):
        try:
            exec(compile(code, f"README.md python block {k}", "exec"), namespace)
        except Exception as exc:  # name the block: the traceback's file is synthetic
            pytest.fail(f"README python block {k} raised {type(exc).__name__}: {exc}\n{code}")

    import kinoreach as kr

    # what the tour says it makes, checked on the files it wrote
    ur10 = kr.read_joint_trajectory(tmp_path / "ur10.yaml")
    assert ur10["t"][-1] == pytest.approx(namespace["traj"].duration, abs=1e-9)
    vmax = kr.Robot.from_urdf(namespace["urdf"]).velocity_limits
    assert (abs(ur10["velocities"]) <= vmax * (1 + 1e-6)).all()
    slow = kr.read_joint_trajectory(tmp_path / "ur5_slow.json")
    shortest, _ = namespace["ras"].duration_range(namespace["x0"])
    assert slow["t"][-1] == pytest.approx(1.5 * shortest, rel=1e-6)
    assert (tmp_path / "closed_loop.yaml").is_file()
    jobs = sorted((tmp_path / "sweep" / "jobs").glob("*.json"))
    assert len(jobs) == 2
    statuses = {r.status for r in kr.batch.load(tmp_path / "sweep").values()}
    assert statuses == {"ok"}
