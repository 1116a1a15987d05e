"""Reading a planner's waypoints: the rows of a CSV, JSON or ``.npy`` file or of an
array, checked and put in the robot's joint order for :class:`~.spline.JointSpline`.

A file is read only if it is a regular file of at most :data:`MAX_FILE_BYTES`
(a device such as ``/dev/zero`` never ends, and a FIFO without a writer blocks
forever), and it may hold at most :data:`MAX_WAYPOINTS` waypoints.
"""

from __future__ import annotations

import csv
import io
import json
import os
import stat
from collections import Counter
from itertools import chain
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..._util.validation import MAX_MAGNITUDE
from ...errors import InvalidInputError
from .base import Array

if TYPE_CHECKING:
    from ..robot import Robot

#: the field of every complaint about a waypoint file
FILE_FIELD = "path.waypoints_file"

#: most waypoints of a :class:`~.spline.JointSpline`. The work downstream grows with
#: the spline's pieces, since every knot is a kink the dynamics cache does not
#: interpolate across: on a UR5 a 10,000-waypoint spline costs its dynamics
#: cache 2.1 s and 1.2e5 RNEA evaluations and a solve about 5 s, while 100,000
#: waypoints take 1.5 GB and over 30 s before any set is computed. A planner's path
#: has tens to a few thousand waypoints; a densely sampled trajectory can be thinned
#: to every k-th row (the spline interpolates between the rows kept).
MAX_WAYPOINTS = 10_000

#: largest waypoint file read, in bytes: 10,000 rows of 50 joints at 25 characters
#: a number is 12.5 MB
MAX_FILE_BYTES = 16 << 20

#: the keys of a JSON waypoint object
_JSON_KEYS = ("joint_names", "waypoints")
#: the first bytes of a ``.npy`` file
_NPY_MAGIC = b"\x93NUMPY"
#: delimiters a CSV file may not use (they end a line, quote a cell, start a comment,
#: or are part of a number)
_BAD_DELIMITERS = set("\"#\r\n+-.0123456789eE")

Rows = list[tuple[int, list[str]]]
Source = str | os.PathLike[str] | io.TextIOBase


def check_count(m: int, field: str, what: str) -> None:
    """Refuse more than :data:`MAX_WAYPOINTS` waypoints (``what`` names where)."""
    if m > MAX_WAYPOINTS:
        raise InvalidInputError(
            f"{field}: {what} {m} waypoints, more than the bound of {MAX_WAYPOINTS} (each "
            "waypoint is a knot of the spline, and the path dynamics cost grows with the "
            "knots); keep every k-th waypoint", field=field)


def check_waypoints(wp: Array, robot: Robot | None, field: str) -> None:
    """Raise :class:`InvalidInputError` unless ``wp`` is ``(m >= 2, nv)`` and finite."""
    if wp.ndim != 2 or wp.shape[0] < 2:
        raise InvalidInputError(f"{field}: expected shape (m >= 2, nv), got {wp.shape}",
                                field=field)
    bad = np.argwhere(~np.isfinite(wp))
    if bad.size:
        k, j = bad[0]
        raise InvalidInputError(f"{field}: row {k}, column {j} is not finite ({wp[k, j]})",
                                field=field)
    check_magnitude(wp, field)
    if robot is not None and wp.shape[1] != robot.nv:
        raise InvalidInputError(
            f"{field}: {wp.shape[1]} columns but robot {robot.name!r} has {robot.nv} joints",
            field=field)


def check_magnitude(wp: Array, field: str) -> None:
    """Raise :class:`InvalidInputError` for a waypoint beyond :data:`MAX_MAGNITUDE`: far
    beyond any joint's range, and the spline's coefficients would overflow."""
    huge = np.argwhere(np.abs(wp) > MAX_MAGNITUDE)
    if huge.size:
        k, j = huge[0]
        raise InvalidInputError(f"{field}: row {k}, column {j} is {wp[k, j]:g}, beyond "
                                f"{MAX_MAGNITUDE:g}", field=field)


def array_waypoints(data: ArrayLike | str | os.PathLike[str], robot: Robot | None) -> Array:
    """The checked ``(m, nv)`` waypoints of an array or of a ``.npy`` file."""
    if isinstance(data, (str, os.PathLike)):
        data = _npy_array(read_bytes(data, os.fspath(data)), os.fspath(data))
    try:
        wp = np.asarray(data, dtype=float)
    except (TypeError, ValueError, OverflowError, SystemError) as exc:
        # SystemError: NumPy's own, for strings of code points past U+10FFFF
        raise InvalidInputError("path.waypoints: expected a 2-D array of numbers",
                                field="path.waypoints") from exc
    check_waypoints(wp, robot, "path.waypoints")
    return wp


def file_label(file: Source) -> str:
    """The name of ``file`` for messages (``"<stream>"`` for an unnamed stream)."""
    label = getattr(file, "name", None) if not isinstance(file, (str, os.PathLike)) else file
    return os.fspath(label) if isinstance(label, (str, os.PathLike)) else "<stream>"


def read_bytes(file: str | os.PathLike[str], label: str) -> bytes:
    """The bytes of the regular file ``file`` of at most :data:`MAX_FILE_BYTES`.

    The file is opened without blocking and checked on its descriptor, so a FIFO
    swapped in after a check cannot block the read."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(file, flags)
    except OSError as exc:
        raise InvalidInputError(f"{FILE_FIELD}: cannot read {label!r}: {exc.strerror or exc}",
                                field=FILE_FIELD) from exc
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InvalidInputError(
                f"{FILE_FIELD}: {label!r} is not a regular file (it is {_kind(mode)}); "
                "give a CSV, JSON or .npy file", field=FILE_FIELD)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InvalidInputError(f"{FILE_FIELD}: cannot read {label!r}: {exc.strerror or exc}",
                                field=FILE_FIELD) from exc
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise InvalidInputError(
            f"{FILE_FIELD}: {label!r} is larger than {MAX_FILE_BYTES} bytes (16 MiB), the "
            f"bound of a waypoint file (at most {MAX_WAYPOINTS} waypoints)", field=FILE_FIELD)
    return data


def _kind(mode: int) -> str:
    """What a file of ``mode`` is, for messages."""
    kinds = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISSOCK, "a socket"))
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def _npy_array(data: bytes, label: str) -> Array:
    """The array of the ``.npy`` bytes ``data`` (no pickles)."""
    try:
        return np.asarray(np.load(io.BytesIO(data), allow_pickle=False))
    except Exception as exc:  # a malformed header raises TokenError, SyntaxError, ...
        raise InvalidInputError(
            f"{FILE_FIELD}: cannot read {label!r} as a .npy array: {exc}",
            field=FILE_FIELD) from exc


def read_file(file: Source, robot: Robot | None,
              delimiter: str | None) -> tuple[Array, tuple[str, ...]]:
    """``(waypoints, joint names)`` of a waypoint file, the columns in the robot's order
    (see :meth:`JointSpline.from_csv <kinoreach.model.path.spline.JointSpline.from_csv>`):
    ``.npy`` bytes as an array, a text starting with ``[`` or ``{`` (or a ``.json``
    file) as JSON, any other text as CSV."""
    label = file_label(file)
    raw = read_bytes(file, label) if isinstance(file, (str, os.PathLike)) else _read_stream(
        file, label)
    if isinstance(raw, bytes) and raw.startswith(_NPY_MAGIC):
        wp = _npy_array(raw, label)
        check_waypoints(wp, None, FILE_FIELD)
        check_count(wp.shape[0], FILE_FIELD, f"{label!r} holds")
        return _order_columns(wp, None, robot, label)
    text = _decode(raw, label)
    if label.lower().endswith(".json") or text.lstrip()[:1] in ("[", "{"):
        header, wp = _json_waypoints(text, label)
    else:
        header, wp = _csv_waypoints(text, delimiter, label)
    check_magnitude(wp, FILE_FIELD)
    return _order_columns(wp, header, robot, label)


def _read_stream(file: io.TextIOBase, label: str) -> str:
    """At most :data:`MAX_FILE_BYTES` characters of an open text file."""
    try:
        text = file.read(MAX_FILE_BYTES + 1)
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{FILE_FIELD}: cannot read {label!r}: {exc}",
                                field=FILE_FIELD) from exc
    if not isinstance(text, str):
        raise InvalidInputError(f"{FILE_FIELD}: {label!r} is not a text file", field=FILE_FIELD)
    if len(text) > MAX_FILE_BYTES:
        raise InvalidInputError(
            f"{FILE_FIELD}: {label!r} holds more than {MAX_FILE_BYTES} characters, the bound "
            f"of a waypoint file (at most {MAX_WAYPOINTS} waypoints)", field=FILE_FIELD)
    return text


def _decode(raw: bytes | str, label: str) -> str:
    """``raw`` as text: UTF-8, with or without a byte order mark."""
    if isinstance(raw, str):
        return raw
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"{FILE_FIELD}: cannot read {label!r}: {exc}",
                                field=FILE_FIELD) from exc


# ------------------------------------------------------------------------ CSV
def _csv_waypoints(text: str, delimiter: str | None,
                   label: str) -> tuple[list[str] | None, Array]:
    """``(header or None, values)`` of a CSV text."""
    lines = _data_lines(text, label)
    check_count(len(lines) - 1, FILE_FIELD, f"{label!r} has at least")  # a header is one line
    delimiter = _sniff_delimiter(lines[0][1]) if delimiter is None else _check_delimiter(
        delimiter)
    first = _cells(lines[0][1], delimiter)
    header = first if any(not _is_number(c) for c in first) else None
    data = lines[1:] if header is not None else lines
    check_count(len(data), FILE_FIELD, f"{label!r} has")
    width = len(first)
    wp = _fast_values(data, delimiter, width)
    if wp is None:  # something to complain about: the exact reader names it
        wp = _parse_values(_split_rows(data, delimiter), width, label)
    return header, wp


def _fast_values(lines: list[tuple[int, str]], delimiter: str, width: int) -> Array | None:
    """The values of at least 2 data lines of ``width`` cells that each hold a finite
    number, else None. ``float`` strips the whitespace ``str.strip`` strips, and a
    cell with a quote or nothing in it is no number, so where this succeeds the
    cell-by-cell reader gives the same array."""
    parts = [ln.split(delimiter) for _, ln in lines]
    if len(parts) < 2 or any(len(p) != width for p in parts):
        return None
    try:
        wp = np.fromiter(map(float, chain.from_iterable(parts)), dtype=float,
                         count=len(parts) * width)
    except ValueError:
        return None
    return wp.reshape(len(parts), width) if np.isfinite(wp).all() else None


def _check_delimiter(delimiter: object) -> str:
    """``delimiter`` if it is one character that can separate numbers."""
    if not isinstance(delimiter, str) or len(delimiter) != 1 or delimiter in _BAD_DELIMITERS:
        raise InvalidInputError(
            f"delimiter: expected one character such as ',', ';', '\\t' or ' ', got "
            f"{delimiter!r:.40}", field="delimiter")
    return delimiter


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _data_lines(text: str, label: str) -> list[tuple[int, str]]:
    """``(line number, line)`` of the lines that are neither empty nor ``#`` comments."""
    lines = [(k + 1, ln) for k, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InvalidInputError(f"{FILE_FIELD}: {label!r} holds no waypoints", field=FILE_FIELD)
    return lines


def _sniff_delimiter(first: str) -> str:
    """The first of ``,``, ``;``, tab in the first line, else a space."""
    return next((d for d in (",", ";", "\t") if d in first), " ")


def _split_rows(lines: list[tuple[int, str]], delimiter: str) -> Rows:
    """Each line's non-empty cells, stripped."""
    return [(k, _cells(ln, delimiter)) for k, ln in lines]


def _cells(line: str, delimiter: str) -> list[str]:
    """The non-empty stripped cells of one line. Without a quote the line splits as the
    csv module splits it (stripping makes ``skipinitialspace`` moot), only faster."""
    parts = (next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))
             if '"' in line else line.split(delimiter))
    return [c.strip() for c in parts if c.strip()]


def _parse_values(rows: Rows, width: int, label: str) -> Array:
    """The ``(m >= 2, width)`` finite numbers of the data rows, cell by cell."""
    values = []
    for k, cells in rows:
        if len(cells) != width:
            raise InvalidInputError(
                f"{FILE_FIELD}: line {k} of {label!r} has {len(cells)} columns, expected {width}",
                field=FILE_FIELD)
        values.append([_cell(c, k, j, label) for j, c in enumerate(cells)])
    if len(values) < 2:
        raise InvalidInputError(
            f"{FILE_FIELD}: {label!r} has {len(values)} waypoint rows, a path needs at least 2",
            field=FILE_FIELD)
    return np.array(values, dtype=float)


def _cell(c: str, k: int, j: int, label: str) -> float:
    """The finite number in cell ``c`` (line ``k``, 0-based column ``j``)."""
    try:
        v = float(c)
    except ValueError:
        raise InvalidInputError(
            f"{FILE_FIELD}: line {k}, column {j + 1} of {label!r} is not a number: {c!r}",
            field=FILE_FIELD) from None
    if not np.isfinite(v):
        raise InvalidInputError(
            f"{FILE_FIELD}: line {k}, column {j + 1} of {label!r} is not finite: {c!r}",
            field=FILE_FIELD)
    return v


# ----------------------------------------------------------------------- JSON
def _json_waypoints(text: str, label: str) -> tuple[list[str] | None, Array]:
    """``(joint names or None, values)`` of a JSON text: a list of rows
    ``[[q_0, q_1, ...], ...]``, or ``{"joint_names": [...], "waypoints": [[...], ...]}``
    (``joint_names`` optional, used as a CSV header is)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInputError(f"{FILE_FIELD}: {label!r} is not valid JSON: {exc}",
                                field=FILE_FIELD) from exc
    except RecursionError as exc:
        raise InvalidInputError(f"{FILE_FIELD}: {label!r} nests arrays too deeply",
                                field=FILE_FIELD) from exc
    header, rows = _json_parts(doc, label)
    check_count(len(rows), FILE_FIELD, f"{label!r} has")
    width = len(header) if header is not None else _row_length(rows[0], 0, label) if rows else 0
    values = [_json_row(row, k, width, label) for k, row in enumerate(rows)]
    if len(values) < 2:
        raise InvalidInputError(
            f"{FILE_FIELD}: {label!r} has {len(values)} waypoints, a path needs at least 2",
            field=FILE_FIELD)
    return header, np.array(values, dtype=float)


def _json_parts(doc: Any, label: str) -> tuple[list[str] | None, list[Any]]:
    """``(joint_names or None, rows)`` of a parsed JSON waypoint document."""
    form = ('a list of rows [[q0, q1, ...], ...] or {"joint_names": [...], '
            '"waypoints": [[...], ...]}')
    if isinstance(doc, list):
        return None, doc
    if not isinstance(doc, dict) or "waypoints" not in doc or set(doc) - set(_JSON_KEYS):
        what = f"an object with the keys {sorted(doc)}" if isinstance(doc, dict) \
            else f"a JSON {type(doc).__name__}"
        raise InvalidInputError(f"{FILE_FIELD}: {label!r} holds {what}; expected {form}",
                                field=FILE_FIELD)
    names, rows = doc.get("joint_names"), doc["waypoints"]
    if names is not None and not (isinstance(names, list)
                                  and all(isinstance(n, str) for n in names)):
        raise InvalidInputError(f"{FILE_FIELD}: joint_names of {label!r} must be a list of "
                                f"strings, got {names!r:.60}", field=FILE_FIELD)
    if not isinstance(rows, list):
        raise InvalidInputError(f"{FILE_FIELD}: waypoints of {label!r} must be a list of rows, "
                                f"got {rows!r:.60}", field=FILE_FIELD)
    return names, rows


def _row_length(row: Any, k: int, label: str) -> int:
    if not isinstance(row, list):
        raise InvalidInputError(f"{FILE_FIELD}: waypoints[{k}] of {label!r} is not a list of "
                                f"numbers: {row!r:.60}", field=FILE_FIELD)
    return len(row)


def _json_row(row: Any, k: int, width: int, label: str) -> list[float]:
    """Row ``k`` of a JSON document as ``width`` finite floats."""
    if _row_length(row, k, label) != width:
        raise InvalidInputError(f"{FILE_FIELD}: waypoints[{k}] of {label!r} has {len(row)} "
                                f"values, expected {width}", field=FILE_FIELD)
    out = []
    for j, v in enumerate(row):
        x = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) \
            and abs(v) <= 1e308 else float("nan")
        if not np.isfinite(x):
            raise InvalidInputError(f"{FILE_FIELD}: waypoints[{k}][{j}] of {label!r} is not a "
                                    f"finite number: {v!r:.40}", field=FILE_FIELD)
        out.append(x)
    return out


def _order_columns(wp: Array, header: list[str] | None, robot: Robot | None,
                   label: str) -> tuple[Array, tuple[str, ...]]:
    """``(waypoints, names)`` with the columns in ``robot.joint_names`` order when the
    header names them (every joint once, no other name)."""
    names: tuple[str, ...] = tuple(header) if header is not None else ()
    if header is not None:
        dup = sorted(n for n, count in Counter(header).items() if count > 1)
        if dup:
            raise InvalidInputError(f"{FILE_FIELD}: {label!r} repeats the columns {dup}",
                                    field=FILE_FIELD)
        if robot is not None:
            order = list(robot.joint_names)
            missing = [n for n in order if n not in header]
            unknown = [n for n in header if n not in order]
            if missing or unknown:
                raise InvalidInputError(
                    f"{FILE_FIELD}: the header of {label!r} does not match the joints of robot "
                    f"{robot.name!r}: missing {missing}, unknown {unknown} "
                    f"(the robot's joints: {order})", field=FILE_FIELD)
            wp = wp[:, [header.index(n) for n in order]]
            names = tuple(order)
    elif robot is not None:
        names = tuple(robot.joint_names)
    if robot is not None and wp.shape[1] != robot.nv:
        raise InvalidInputError(
            f"{FILE_FIELD}: {label!r} has {wp.shape[1]} columns but robot {robot.name!r} has "
            f"{robot.nv} joints", field=FILE_FIELD)
    return wp, names
