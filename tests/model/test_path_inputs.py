"""Hostile and careless path inputs (issue #25): waypoint files that never end, block or
are too big, JSON waypoints, repeated waypoints, and arcs through the 2R arm's
singular circles. Refusals are one table, case -> error class, field, message part,
with one line of why each."""

from __future__ import annotations

import io
import json
import os
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinoreach as kr
from kinoreach.model.path import _waypoints
from kinoreach.model.path.arc import REACH_MARGIN

ROBOT = kr.robots.load("planar2r")
WP = np.array([[0.0, 0.1], [0.4, 0.5], [0.9, 0.2], [1.3, 0.8]])


def _write(tmp_path, text, name="wp.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def _sparse(tmp_path, size):
    f = tmp_path / "big.csv"
    with open(f, "wb") as fh:
        fh.truncate(size)
    return f


def _rows(m):
    t = np.linspace(0.0, 1.0, m)
    return "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), np.sin(t).tolist())) + "\n"


def _arc(lengths, center, radius, th0, th1):
    return lambda d: (lambda: kr.PlanarArc(lengths, center, radius, th0, th1))


def _csv(text, name="wp.csv", **kw):
    return lambda d: (lambda: kr.JointSpline.from_csv(_write(d, text, name), **kw))


FILE = "path.waypoints_file"
#: (id, tmp_path -> the call, error, field, part of the message, why)
REFUSED = [
    ("dev-zero", lambda d: lambda: kr.JointSpline.from_csv("/dev/zero"), kr.InvalidInputError,
     FILE, "is not a regular file (it is a character device)",
     "a device never ends: reading it all ran out of memory"),
    ("dev-urandom", lambda d: lambda: kr.JointSpline.from_csv("/dev/urandom"),
     kr.InvalidInputError, FILE, "it is a character device", "nor does this one"),
    ("npy-dev-zero", lambda d: lambda: kr.JointSpline.from_array("/dev/zero"),
     kr.InvalidInputError, FILE, "it is a character device", "from_array reads files too"),
    ("directory", lambda d: lambda: kr.JointSpline.from_csv(d), kr.InvalidInputError, FILE,
     "it is a directory", "a folder is named, not read"),
    ("over-16-MiB", lambda d: lambda: kr.JointSpline.from_csv(_sparse(d, (16 << 20) + 1)),
     kr.InvalidInputError, FILE, "larger than 16777216 bytes",
     "the reader stops at its bound instead of reading what it is given"),
    ("10001-rows", _csv(_rows(10_001)), kr.InvalidInputError, FILE,
     "has 10001 waypoints, more than the bound of 10000",
     "every knot costs the dynamics cache: 100k rows took minutes before any set"),
    ("100k-rows", _csv(_rows(100_000)), kr.InvalidInputError, FILE,
     "has at least 99999 waypoints, more than the bound of 10000",
     "refused from the line count, before a cell is parsed"),
    ("10001-array", lambda d: lambda: kr.JointSpline(np.c_[np.arange(10_001.0), np.zeros(10_001)]),
     kr.InvalidInputError, "path.waypoints", "has 10001 waypoints",
     "the same bound for arrays as for files"),
    ("json-other-key", _csv('{"points": [[0, 1], [1, 2]]}', "wp.json"), kr.InvalidInputError,
     FILE, "holds an object with the keys ['points']; expected a list of rows",
     "was read as CSV and said 'has 0 waypoint rows'"),
    ("json-scalar", _csv("3", "wp.json"), kr.InvalidInputError, FILE, "holds a JSON int",
     "a .json file is JSON, whatever it holds"),
    ("json-broken", _csv("[[0, 1], [1,", "wp.json"), kr.InvalidInputError, FILE,
     "is not valid JSON", "the parser's complaint is passed on"),
    ("json-nan", _csv("[[0, NaN], [1, 2]]", "wp.json"), kr.InvalidInputError, FILE,
     "waypoints[0][1] of", "Python's json accepts NaN; a waypoint may not"),
    ("json-bool", _csv("[[0, true], [1, 2]]", "wp.json"), kr.InvalidInputError, FILE,
     "not a finite number: True", "a bool is not a joint value"),
    ("json-huge-int", _csv("[[0, 1" + "0" * 400 + "], [1, 2]]", "wp.json"),
     kr.InvalidInputError, FILE, "waypoints[0][1]", "an int beyond float overflows"),
    ("json-ragged", _csv("[[0, 1], [1]]", "wp.json"), kr.InvalidInputError, FILE,
     "waypoints[1] of", "rows of different lengths"),
    ("json-one-row", _csv("[[0, 1]]", "wp.json"), kr.InvalidInputError, FILE,
     "has 1 waypoints, a path needs at least 2", "as for CSV"),
    ("json-names-not-strings", _csv('{"joint_names": [1, 2], "waypoints": [[0, 1], [1, 2]]}',
                                    "wp.json"), kr.InvalidInputError, FILE,
     "joint_names of", "names are strings"),
    ("json-names-not-the-robot's", _csv('{"joint_names": ["a", "joint2"], "waypoints": '
                                        '[[0, 1], [1, 2]]}', "wp.json", robot=ROBOT),
     kr.InvalidInputError, FILE, "missing ['joint1'], unknown ['a']",
     "joint_names are checked as a CSV header is"),
    ("json-by-content", lambda d: lambda: kr.JointSpline.from_csv(io.StringIO("{\"w\": 1}")),
     kr.InvalidInputError, FILE, "holds an object with the keys ['w']",
     "a stream starting with { is JSON"),
    ("delimiter-two-chars", _csv("1ab2\n3ab4\n", delimiter="ab"), kr.InvalidInputError,
     "delimiter", "expected one character", "the csv module raised a bare TypeError"),
    ("delimiter-digit", _csv("1,2\n3,4\n", delimiter="1"), kr.InvalidInputError, "delimiter",
     "got '1'", "a digit splits the numbers"),
    ("all-repeats-chord", lambda d: lambda: kr.JointSpline([[1.0, 2.0]] * 3, knots="chord"),
     kr.InvalidInputError, "path.knots", "all 3 waypoints are the same point",
     "fewer than 2 distinct waypoints: no chord length to place knots by"),
    ("all-repeats-uniform", lambda d: lambda: kr.Problem(ROBOT, kr.JointSpline([[1.0, 2.0]] * 3),
                                                         joint_velocity_limits=None),
     kr.AssumptionError, "path", "Assumption 1 fails",
     "a path that does not move, refused as JointLine(q, q) is"),
    ("repeat-at-given-knots", lambda d: lambda: kr.Problem(
        ROBOT, kr.JointSpline([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 0.5]],
                              s=[0.0, 0.4, 0.6, 1.0]), alpha0=0.5, joint_velocity_limits=None),
     kr.AssumptionError, "path", "Assumption 1 fails",
     "with knots given a repeat is a stop the caller asked for: kept, then refused"),
    ("arc-through-the-shoulder", _arc((1.0, 1.0), (0.5, 0.0), 0.5, 0.3, 3.5),
     kr.InvalidInputError, "path", "passes through the shoulder",
     "check said valid and solve ran past 120 s (the nearest sample 3.7e-5 from it)"),
    ("circle-through-the-shoulder", _arc((1.0, 1.0), (0.3, 0.4), 0.5, -3.0, -1.0),
     kr.InvalidInputError, "path", "at s = 0.392849", "the circle meets the shoulder at "
     "theta = atan2(-0.8, -0.6) = -2.2143"),
    ("arc-out-between-samples", _arc((1.0, 1.0), (1.5, 0.0), 0.5 + 1e-7, -3.005, 3.1),
     kr.InvalidInputError, "path", "reaches the outer circle r = l1 + l2 = 2",
     "was 'internal error: LinAlgError: Singular matrix', exit 1"),
    ("arc-inner-circle", _arc((1.0, 0.5), (0.9, 0.0), 0.55, 0.0, 3.14), kr.InvalidInputError,
     "path", "reaches the inner circle r = |l1 - l2| = 0.5", "folded: q2 = pi"),
    ("arc-starts-outside", _arc((1.0, 1.0), (1.5, 0.0), 1.0, 0.0, 1.0), kr.InvalidInputError,
     "path", "starts outside the reachable annulus [0, 2] of the arm, at s = 0",
     "the tip at s = 0 is 2.5 from the shoulder"),
    ("arc-elbow", lambda d: lambda: kr.PlanarArc((1.0, 0.8), (0.9, 0.3), 0.5, -1.2, 1.8, 0),
     kr.InvalidInputError, "path.elbow", "must be +1 or -1", "the field was not set"),
]


@pytest.mark.parametrize("case", REFUSED, ids=[c[0] for c in REFUSED])
def test_refused(case, tmp_path):
    _, build, error, field, part, _why = case
    call = build(tmp_path)
    start = time.perf_counter()
    with pytest.raises(error) as info:
        call()
    assert time.perf_counter() - start < 10.0
    assert info.value.field == field, (info.value.field, str(info.value))
    assert str(info.value).startswith(field + ":"), str(info.value)
    assert part in str(info.value), str(info.value)


def test_fifo_without_writer_is_refused_without_blocking(tmp_path):
    """A FIFO nobody writes to must not block the reader."""
    fifo = tmp_path / "wp.csv"
    os.mkfifo(fifo)
    caught: list[BaseException] = []

    def read() -> None:
        try:
            kr.JointSpline.from_csv(fifo)
        except BaseException as exc:  # handed to the test thread
            caught.append(exc)

    worker = threading.Thread(target=read, daemon=True)
    worker.start()
    worker.join(timeout=10.0)
    assert not worker.is_alive(), "reading a FIFO without a writer blocked"
    assert len(caught) == 1 and isinstance(caught[0], kr.InvalidInputError)
    assert caught[0].field == "path.waypoints_file" and "it is a FIFO" in str(caught[0])


def test_problem_file_with_a_device_as_waypoints_exits_2(tmp_path):
    """The CLI path: a problem file naming /dev/zero ends in exit 2 naming the field."""
    from kinoreach.app.cli import main

    f = _write(tmp_path, '[robot]\nname = "planar2r"\n[path]\nkind = "spline"\n'
               'waypoints_file = "/dev/zero"\n[target]\ns = 1.0\nsd_min = 0.0\nsd_max = 1.0\n',
               "p.toml")
    assert main(["check", str(f)]) == 2


@pytest.mark.parametrize("arc, part", [
    # `check` said valid and `solve` ran past 120 s
    ("center = [0.5, 0.0]\nradius = 0.5\ntheta_start = 0.3\ntheta_end = 3.5\n",
     "passes through the shoulder, the arm's base singularity"),
    # "internal error: LinAlgError: Singular matrix", exit 1
    ("center = [1.5, 0.0]\nradius = 0.5000001\ntheta_start = -3.005\ntheta_end = 3.1\n",
     "at s = 0.4916713"),
], ids=["through-the-shoulder", "out-between-samples"])
def test_problem_file_arc_off_the_reach_exits_2(tmp_path, capsys, arc, part):
    from kinoreach.app.cli import main

    f = _write(tmp_path, '[robot]\nname = "planar2r"\nlengths = [1.0, 1.0]\n[path]\n'
               f'kind = "arc"\n{arc}[target]\ns = 1.0\nsd_min = 0.0\nsd_max = 1.0\n', "p.toml")
    for command in ("check", "solve"):
        assert main([command, str(f), "--out", str(tmp_path / "o")] if command == "solve"
                    else [command, str(f)]) == 2
        err = capsys.readouterr().err
        assert "path: the arc leaves the reachable annulus" in err and part in err, err


# ----------------------------------------------------------------------- readers
def test_json_rows_and_json_object_read_as_the_csv(tmp_path):
    csv_path = kr.JointSpline.from_csv(_write(tmp_path, "joint2,joint1\n"
                                              + "\n".join(f"{b!r},{a!r}" for a, b in WP.tolist())),
                                       robot=ROBOT)
    rows = kr.JointSpline.from_csv(_write(tmp_path, json.dumps(WP.tolist()), "a.json"),
                                   robot=ROBOT)
    obj = kr.JointSpline.from_csv(
        _write(tmp_path, json.dumps({"joint_names": ["joint2", "joint1"],
                                     "waypoints": WP[:, ::-1].tolist()}), "b.json"), robot=ROBOT)
    for p in (csv_path, rows, obj):
        np.testing.assert_array_equal(p.waypoints, WP)
        assert p.joint_names == ("joint1", "joint2")


def test_npy_read_by_from_csv_as_by_from_array(tmp_path):
    f = tmp_path / "wp.npy"
    np.save(f, WP)
    a, b = kr.JointSpline.from_csv(f, robot=ROBOT), kr.JointSpline.from_array(f, robot=ROBOT)
    np.testing.assert_array_equal(a.waypoints, WP)
    np.testing.assert_array_equal(b.waypoints, WP)


def test_10000_rows_read_fast_and_100k_refused_fast(tmp_path):
    """Reading is linear and fast; a file over the bound is refused from its line count."""
    f = _write(tmp_path, _rows(10_000))
    start = time.perf_counter()
    p = kr.JointSpline.from_csv(f)
    assert time.perf_counter() - start < 2.0
    assert p.waypoints.shape == (10_000, 2)
    f = _write(tmp_path, _rows(100_000), "big.csv")
    start = time.perf_counter()
    with pytest.raises(kr.InvalidInputError, match="more than the bound of 10000"):
        kr.JointSpline.from_csv(f)
    assert time.perf_counter() - start < 2.0


_CELL = st.floats(-1e6, 1e6, allow_nan=False).map(repr)
_PAD = st.sampled_from(["", " ", "  ", "\t"])


@settings(max_examples=60, deadline=None)
@given(cells=st.lists(st.lists(_CELL, min_size=3, max_size=3), min_size=2, max_size=6),
       pads=st.lists(_PAD, min_size=2, max_size=2), delimiter=st.sampled_from([",", ";", "\t"]),
       quote=st.booleans())
def test_fast_reader_reads_as_the_cell_by_cell_reader(cells, pads, delimiter, quote):
    """The fast path (split, float) gives what the csv-module path gives, cell for cell."""
    lines = []
    for row in cells:
        parts = [f"{pads[0]}{c}{pads[1]}" for c in row]
        if quote:
            parts[0] = f'"{row[0]}"'
        lines.append(delimiter.join(parts))
    text = "\n".join(lines)
    got, _ = _waypoints.read_file(io.StringIO(text), None, delimiter)
    exact = np.array([[float(c) for c in row] for row in cells])
    np.testing.assert_array_equal(got, exact)
    data = _waypoints._data_lines(text, "t")
    slow = _waypoints._parse_values(_waypoints._split_rows(data, delimiter), 3, "t")
    np.testing.assert_array_equal(slow, exact)
    if not quote and delimiter not in pads:  # the fast path took these
        np.testing.assert_array_equal(_waypoints._fast_values(data, delimiter, 3), exact)


# ----------------------------------------------------------- repeated waypoints
@pytest.mark.parametrize("knots", ["uniform", "chord", "centripetal"])
@pytest.mark.parametrize("repeat", [0, 1, 3])
def test_a_repeated_waypoint_is_dropped(knots, repeat):
    """A repeat made the spline loop back (TOTG drops them too); the result is the
    spline without it, and says which was dropped."""
    given_wp = np.insert(WP, repeat + 1, WP[repeat], axis=0)
    a, b = kr.JointSpline(given_wp, knots=knots), kr.JointSpline(WP, knots=knots)
    s = np.linspace(-0.01, 1.01, 503)
    for x, y in zip(a.evaluate(s), b.evaluate(s)):
        np.testing.assert_array_equal(x, y)
    assert a.dropped_waypoints == (repeat + 1 if repeat < 3 else 3,)
    assert "dropped the waypoints" in a.notes[0]
    assert b.dropped_waypoints == () and b.notes == ()
    np.testing.assert_allclose(a.q([1.0])[0], given_wp[-1], rtol=0, atol=1e-12)


def test_a_run_of_repeats_at_the_end_keeps_the_last_waypoint():
    """The path ends where the waypoints end, even if the last ones differ by round-off."""
    end = WP[-1] + np.array([1e-14, -1e-14])
    wp = np.vstack([WP, WP[-1], end])
    p = kr.JointSpline(wp)
    assert p.dropped_waypoints == (3, 4)
    np.testing.assert_array_equal(p.q([1.0])[0], end)


def test_repeats_dropped_from_a_file_name_their_data_rows(tmp_path):
    text = "joint1,joint2\n# a comment\n0,0.1\n0.4,0.5\n0.4,0.5\n0.9,0.2\n"
    p = kr.JointSpline.from_csv(_write(tmp_path, text), robot=ROBOT)
    assert p.dropped_waypoints == (2,) and p.waypoints.shape == (3, 2)


def test_near_repeats_a_planner_meant_are_kept():
    """The stress corpus has waypoints 2.4e-7 apart on purpose; they are not repeats."""
    wp = np.vstack([WP[:2], WP[1] + 2.4e-7, WP[2:]])
    assert kr.JointSpline(wp, knots="chord").dropped_waypoints == ()


# ------------------------------------------------------------------------- arcs
def _tip_distance(lengths, center, radius, th):
    return np.hypot(center[0] + radius * np.cos(th), center[1] + radius * np.sin(th))


@settings(max_examples=200, deadline=None)
@given(l2=st.floats(0.3, 1.0), cx=st.floats(-1.5, 1.5), cy=st.floats(-1.5, 1.5),
       radius=st.floats(0.05, 1.5), th0=st.floats(-7.0, 7.0), span=st.floats(-9.0, 9.0))
def test_arc_accepted_iff_dense_samples_stay_inside(l2, cx, cy, radius, th0, span):
    """Accepted: a dense sampling stays inside the margin. Refused at s*: the tip is on
    a margin circle at s* and inside before it (to the sampling's resolution)."""
    lengths, center = (1.0, l2), (cx, cy)
    lo, hi = abs(1.0 - l2), 1.0 + l2
    margin = REACH_MARGIN * hi
    s = np.linspace(0.0, 1.0, 200_001)
    r = _tip_distance(lengths, center, radius, th0 + span * s)
    try:
        kr.PlanarArc(lengths, center, radius, th0, th0 + span)
    except kr.InvalidInputError as exc:
        text = str(exc)
        assert exc.field == "path"
        s_star = 0.0 if "at s = 0 " in text else float(text.split("at s = ")[1].split(" ")[0])
        r_star = _tip_distance(lengths, center, radius, th0 + span * s_star)
        assert min(abs(r_star - lo - margin), abs(r_star - hi + margin)) < 1e-5 or s_star == 0
        before = r[s < s_star - 1e-5]
        assert np.all((before > lo + margin - 1e-9) & (before < hi - margin + 1e-9))
        return
    assert np.all((r > lo + margin - 1e-12) & (r < hi - margin + 1e-12))
