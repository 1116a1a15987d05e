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
from kinoreach._files import json_text
from kinoreach.io import export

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
    assert export.json_safe({"a": a, "b": np.arange(3), "c": np.array([True, False]),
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
