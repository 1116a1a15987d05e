"""Reading a planner's waypoints: the rows of a CSV file, of an array or of a ``.npy``
file, checked and put in the robot's joint order for :class:`~.spline.JointSpline`."""

from __future__ import annotations

import csv
import io
import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ...errors import InvalidInputError
from .base import Array

if TYPE_CHECKING:
    from ..robot import Robot

#: the field of every complaint about a waypoint file
FILE_FIELD = "path.waypoints_file"

Rows = list[tuple[int, list[str]]]


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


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
    if robot is not None and wp.shape[1] != robot.nv:
        raise InvalidInputError(
            f"{field}: {wp.shape[1]} columns but robot {robot.name!r} has {robot.nv} joints",
            field=field)


def array_waypoints(data: ArrayLike | str | os.PathLike[str], robot: Robot | None) -> Array:
    """The checked ``(m, nv)`` waypoints of an array or of a ``.npy`` file."""
    if isinstance(data, (str, os.PathLike)):
        name = os.fspath(data)
        try:
            data = np.load(name, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InvalidInputError(
                f"{FILE_FIELD}: cannot read {name!r} as a .npy array: {exc}",
                field=FILE_FIELD) from exc
    try:
        wp = np.asarray(data, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("path.waypoints: expected a 2-D array of numbers",
                                field="path.waypoints") from exc
    check_waypoints(wp, robot, "path.waypoints")
    return wp


def file_label(file: str | os.PathLike[str] | io.TextIOBase) -> str:
    """The name of ``file`` for messages (``"<stream>"`` for an unnamed stream)."""
    label = getattr(file, "name", None) if not isinstance(file, (str, os.PathLike)) else file
    return os.fspath(label) if label is not None else "<stream>"


def read_csv(file: str | os.PathLike[str] | io.TextIOBase, robot: Robot | None,
             delimiter: str | None) -> tuple[Array, tuple[str, ...]]:
    """``(waypoints, joint names)`` of a CSV file, the columns in the robot's order
    (see :meth:`JointSpline.from_csv <kinoreach.model.path.spline.JointSpline.from_csv>`)."""
    label = file_label(file)
    lines = _data_lines(_read_text(file, label), label)
    if delimiter is None:
        delimiter = _sniff_delimiter(lines[0][1])
    header, rows = _split_header(_split_rows(lines, delimiter))
    width = len(header) if header is not None else len(rows[0][1]) if rows else 0
    wp = _parse_values(rows, width, label)
    return _order_columns(wp, header, robot, label)


def _read_text(file: str | os.PathLike[str] | io.TextIOBase, label: str) -> str:
    """The whole text of ``file`` (a path, read as UTF-8 with or without a BOM)."""
    try:
        if isinstance(file, (str, os.PathLike)):
            with open(file, newline="", encoding="utf-8-sig") as fh:
                text = fh.read()
        else:
            text = file.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{FILE_FIELD}: cannot read {label!r}: {exc}",
                                field=FILE_FIELD) from exc
    if not isinstance(text, str):
        raise InvalidInputError(f"{FILE_FIELD}: {label!r} is not a text file", field=FILE_FIELD)
    return text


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
    return [(k, [c.strip() for c in next(csv.reader([ln], delimiter=delimiter,
                                                    skipinitialspace=True)) if c.strip()])
            for k, ln in lines]


def _split_header(rows: Rows) -> tuple[list[str] | None, Rows]:
    """``(header, data rows)``: the first row is a header if a cell is not a number."""
    if any(not _is_number(c) for c in rows[0][1]):
        return rows[0][1], rows[1:]
    return None, rows


def _parse_values(rows: Rows, width: int, label: str) -> Array:
    """The ``(m >= 2, width)`` finite numbers of the data rows."""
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


def _order_columns(wp: Array, header: list[str] | None, robot: Robot | None,
                   label: str) -> tuple[Array, tuple[str, ...]]:
    """``(waypoints, names)`` with the columns in ``robot.joint_names`` order when the
    header names them (every joint once, no other name)."""
    names: tuple[str, ...] = tuple(header) if header is not None else ()
    if header is not None:
        dup = sorted({n for n in header if header.count(n) > 1})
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
