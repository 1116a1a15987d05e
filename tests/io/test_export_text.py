"""The outputs' text is written without the standard library's slow paths: the JSON
files must be ``json.dumps(doc, indent=1)`` and trajectory.csv the csv module's rows
of ``f"{v:.12g}"``, byte for byte."""

from __future__ import annotations

import csv
import enum
import io
import json
import math
import random

import numpy as np
import pytest

import kinoreach as kr
from kinoreach._util.files import json_text
from kinoreach.io import export, figures, results
from kinoreach.motion import joint_trajectory as jt

ODD = [0.1, -1e-17, 3.0, math.inf, -math.inf, math.nan, 1e17, -0.0, 0.0, 5e-324, 1e16,
       123456789012345678.0, 1.5e300, -2.5e-7, 1.0, 1e-05, 2 ** 63, -5, 0]
SCALARS = [*ODD, True, False, None, "", "a", "é", 'x"y\\z\n\t', "\u2028", "☃", "\x00", "𝄞"]


def _random_doc(rng: random.Random, depth: int = 0):
    r = rng.random()
    if depth > 4 or r < 0.3:
        return rng.choice(SCALARS)
    if r < 0.5:
        return [_random_doc(rng, depth + 1) for _ in range(rng.randint(0, 5))]
    if r < 0.6:
        return tuple(rng.choice(ODD) for _ in range(rng.randint(0, 6)))
    if r < 0.75:
        return [rng.choice(ODD) for _ in range(rng.randint(0, 6))]
    return {f"{rng.choice(SCALARS[-8:])}{k}": _random_doc(rng, depth + 1)
            for k in range(rng.randint(0, 4))}


def test_json_text_is_json_dumps_indent_1():
    rng = random.Random(3)
    for _ in range(3000):
        doc = _random_doc(rng)
        assert json_text(doc) == json.dumps(doc, indent=1), doc


class _Level(enum.IntEnum):
    LOW = 1


@pytest.mark.parametrize("doc", [
    {1: 2}, {None: 1, True: 2, 1.5: 3}, [np.float64(1.5)], {"a": _Level.LOW},
    [_Level.LOW, 2.0], [[[[]]]], {"deep": [[[[[[[[[[[[1.0]]]]]]]]]]]]}])
def test_json_text_leaves_other_documents_to_json(doc):
    assert json_text(doc) == json.dumps(doc, indent=1)


def test_json_text_raises_what_json_raises():
    cycle: list = []
    cycle.append(cycle)
    with pytest.raises(ValueError, match="Circular reference"):
        json_text(cycle)
    with pytest.raises(TypeError, match="not JSON serializable"):
        json_text({"a": object()})
    deep: list = []
    cur = deep
    for _ in range(400):
        cur.append([])
        cur = cur[0]
    assert json_text(deep) == json.dumps(deep, indent=1)


def test_json_safe_arrays_as_before():
    a = np.array([[1.0, np.inf], [np.nan, -0.0]])
    assert results.json_safe({"a": a, "b": np.arange(3), "c": np.array([True, False]),
                             "d": np.array([0.5, 2.0], np.float32)}) == \
        {"a": [[1.0, None], [None, -0.0]], "b": [0, 1, 2], "c": [True, False],
         "d": [0.5, 2.0]}


def _csv_as_before(trajectory, dt) -> str:
    """trajectory.csv as the csv module wrote it row by row."""
    text = export.trajectory_csv(trajectory, dt)
    header = next(csv.reader(io.StringIO(text)))
    smp = trajectory.sample(dt)
    data = np.column_stack([smp[k] for k in ("t", "s", "sd", "sdd", "lam", "q", "qd", "qdd",
                                             "tau")])
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[f"{v:.12g}" for v in row] for row in data])
    return buf.getvalue()


def test_trajectory_csv_rows_as_the_csv_module_wrote_them(ur5_problem):
    ras = kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), 0.01)
    fast = ras.fastest([0.1, 2.0])
    assert export.trajectory_csv(fast, 1e-3) == _csv_as_before(fast, 1e-3)
    assert export.trajectory_csv(fast, 1e-3).count("\n") == fast.sample(1e-3)["t"].size + 1


def test_percent_g_is_format_g():
    rng = np.random.default_rng(0)
    values = (rng.standard_normal(20_000) * 10.0 ** rng.integers(-320, 308, 20_000)).tolist()
    values += [math.inf, -math.inf, math.nan, -0.0, 0.0, 5e-324, 1e16, 999999999999.5]
    assert (("%.12g," * len(values)) % tuple(values)).split(",")[:-1] == \
        [f"{v:.12g}" for v in values]


def _point(rng: random.Random, m: int, t: int) -> dict:
    def number() -> float:
        return rng.choice([rng.gauss(0.0, 1.0) * 10.0 ** rng.randint(-12, 12), 1e-05, -3e-07,
                           2e20, -1e16, 0.0, -0.0, 5e-324])
    return {"positions": [number() for _ in range(m)], "velocities": [number() for _ in range(m)],
            "accelerations": [number() for _ in range(m)], "effort": [number() for _ in range(m)],
            "time_from_start": {"sec": t // 10**9, "nanosec": t % 10**9}}


def _both(doc) -> tuple[str, str]:
    yaml = pytest.importorskip("yaml")
    return json.dumps(doc, indent=1), yaml.safe_dump(doc, sort_keys=False)


def test_joint_trajectory_texts_are_json_dumps_and_safe_dump(ur5_problem):
    ras = kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), 0.01)
    doc = ras.fastest([0.1, 2.0]).to_joint_trajectory(1e-3)
    assert jt._joint_trajectory_texts(doc) is not None  # the template path
    assert jt.joint_trajectory_texts(doc) == _both(doc)
    rng = random.Random(7)
    for m in (1, 2, 6, 7):
        doc = {"joint_names": [f"j{k}" for k in range(m)],
               "points": [_point(rng, m, 10**7 * k + k) for k in range(rng.randint(1, 40))]}
        assert jt._joint_trajectory_texts(doc) is not None
        assert jt.joint_trajectory_texts(doc) == _both(doc)


@pytest.mark.parametrize("value", [None, 1e-05, -3e-07, math.nan])
def test_path_joint_trajectory_texts_are_those_of_its_document(ur5_problem, monkeypatch, value):
    """The texts filled in from a trajectory's sampled rows are the JSON and YAML of
    its to_joint_trajectory document: bare exponents (YAML's "1.0e-05") and a
    non-finite value (the general writers) included."""
    ras = kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), 0.01)
    fast = ras.fastest([0.1, 2.0])
    if value is not None:
        rows_of = type(fast)._joint_trajectory_rows

        def changed(self, dt):
            rows, times = rows_of(self, dt)
            rows[1, 2] = rows[-1, -1] = value
            return rows, times

        monkeypatch.setattr(type(fast), "_joint_trajectory_rows", changed)
    doc = fast.to_joint_trajectory(1e-2)
    assert jt.path_joint_trajectory_texts(fast, 1e-2) == _both(doc)


@pytest.mark.parametrize("change", [
    lambda d: d["joint_names"].__setitem__(0, "yes"),       # a name PyYAML quotes
    lambda d: d["joint_names"].__setitem__(1, "two words"),
    lambda d: d["points"][1]["effort"].__setitem__(0, math.nan),
    lambda d: d["points"][0]["positions"].__setitem__(1, math.inf),
    lambda d: d["points"][2]["velocities"].append(1.0),     # lists of other lengths
    lambda d: d["points"][0]["positions"].__setitem__(0, 1),  # an int among the floats
    lambda d: d["points"][1]["time_from_start"].__setitem__("sec", True),
    lambda d: d["points"][1]["time_from_start"].__setitem__("sec", 1.0),
    lambda d: d["points"][0].pop("effort"),
    lambda d: d["points"][0].__setitem__("extra", 1),
    lambda d: d.__setitem__("header", {"frame_id": "base"}),
    lambda d: d.__setitem__("points", []),
    lambda d: [p[k].clear() for p in d["points"] for k in jt._POINT_KEYS[:4]],
])
def test_other_joint_trajectory_documents_take_the_general_writers(change):
    rng = random.Random(11)
    doc = {"joint_names": ["a", "b"], "points": [_point(rng, 2, k) for k in range(3)]}
    change(doc)
    assert jt._joint_trajectory_texts(doc) is None
    assert jt.joint_trajectory_texts(doc) == _both(doc)


def _small_figure(k: int):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1.5))
    fig.add_subplot().plot([0, 1, 2], [0, k, 1])
    return fig


def test_figures_drawn_in_a_child_are_the_same_files():
    jobs = [(f"f{k}.png", lambda k=k: _small_figure(k), 50) for k in range(3)]
    alone = figures.render_figures(jobs, processes=1)
    assert list(alone) == ["f0.png", "f1.png", "f2.png"]
    assert figures.render_figures(jobs, processes=2) == alone


def test_a_failing_child_is_redone_here_and_a_failure_here_reaps_the_child(monkeypatch):
    import os

    here = os.getpid()

    def only_here():
        if os.getpid() != here:
            raise RuntimeError("the child fails")
        return _small_figure(5)

    jobs = [("a.png", lambda: _small_figure(1), 50), ("b.png", only_here, 50)]
    assert figures.render_figures(jobs, processes=2) == figures.render_figures(jobs, processes=1)

    def fails():
        raise RuntimeError("drawing failed")

    forked = []
    fork_png = figures._fork_png
    monkeypatch.setattr(figures, "_fork_png", lambda job: forked.append(fork_png(job)) or forked[-1])
    with pytest.raises(RuntimeError, match="drawing failed"):
        figures.render_figures([("a.png", fails, 50), ("b.png", lambda: _small_figure(2), 50)],
                              processes=2)
    assert forked and forked[0] is not None
    with pytest.raises(ChildProcessError):  # the child was stopped and reaped
        os.waitpid(forked[0][0], os.WNOHANG)


def test_a_child_that_hangs_is_stopped_and_its_figure_drawn_here(monkeypatch):
    """The CLI must never hang on its figure child: past FIGURE_CHILD_TIMEOUT the child
    is killed and reaped, and the figure is drawn in this process."""
    import os
    import time

    here = os.getpid()

    def hangs_in_child():
        if os.getpid() != here:
            time.sleep(60)
        return _small_figure(3)

    forked = []
    fork_png = figures._fork_png
    monkeypatch.setattr(figures, "_fork_png", lambda job: forked.append(fork_png(job)) or forked[-1])
    monkeypatch.setattr(figures, "FIGURE_CHILD_TIMEOUT", 0.5)
    jobs = [("a.png", lambda: _small_figure(1), 50), ("b.png", hangs_in_child, 50)]
    t0 = time.monotonic()
    got = figures.render_figures(jobs, processes=2)
    assert time.monotonic() - t0 < 10.0
    assert got == figures.render_figures(jobs, processes=1)
    with pytest.raises(ChildProcessError):  # stopped and reaped
        os.waitpid(forked[0][0], os.WNOHANG)


def test_a_child_whose_status_cannot_be_read_is_redrawn_here(monkeypatch):
    """E.g. SIGCHLD ignored: waitpid raises ChildProcessError; the figure is drawn in
    this process instead of the command failing."""
    def no_status(pid, read):
        figures._stop(pid, read)
        raise ChildProcessError("no child processes")

    monkeypatch.setattr(figures, "_collect", no_status)
    jobs = [("a.png", lambda: _small_figure(1), 50), ("b.png", lambda: _small_figure(2), 50)]
    assert figures.render_figures(jobs, processes=2) == figures.render_figures(jobs, processes=1)
