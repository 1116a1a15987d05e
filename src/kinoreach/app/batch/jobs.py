"""The jobs of a batch: reading problem files, folders and JSONL tables, the sweep
(``vary``) and the stable job ids."""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import hashlib
import itertools
import json
import os
import re
import tomllib
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

from ...errors import InvalidInputError

_FIELD_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class Job:
    """One problem of a batch.

    ``table`` is the TOML-equivalent problem table (``None`` when the input could not
    be read; ``error`` then says why), ``source`` where it came from (``file``,
    ``file:line`` or ``<table k>``) and ``base_dir`` the folder a relative
    ``robot.urdf`` is read from.
    """

    id: str
    table: dict[str, Any] | None
    source: str
    base_dir: str | None = None
    error: dict[str, Any] | None = None


def job_id(table: Mapping[str, Any], base_dir: str | os.PathLike[str] | None = None) -> str:
    """The stable id of a job: 16 hex digits of the SHA-256 of its table as canonical
    JSON (sorted keys), plus the resolved ``base_dir`` when the table reads a
    relative ``robot.urdf`` (the same table in another folder is another robot)."""
    doc: dict[str, Any] = {"table": table}
    if _relative_urdf(table):
        doc["base_dir"] = str(FsPath(base_dir or ".").resolve())
    return _digest(doc)


def _digest(doc: Any) -> str:
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      default=repr)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def _relative_urdf(table: Mapping[str, Any]) -> bool:
    robot = table.get("robot") if isinstance(table, Mapping) else None
    return (isinstance(robot, Mapping) and isinstance(robot.get("urdf"), str)
            and not FsPath(robot["urdf"]).is_absolute())


def parse_vary(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["target.sd_max=1,2,3", ...]`` (the CLI's ``--vary``) as ``{field: values}``.

    Each value is read as a TOML value (``1`` an integer, ``1e-3`` a float, ``true``,
    ``[1.0, 0.8]``, ``"ur5"``); anything that is not TOML is taken as a string.
    Commas inside brackets or quotes do not split.

    Raises
    ------
    InvalidInputError
        An item is not ``FIELD=V1,V2,...``, has no value or repeats a field.
    """
    out: dict[str, list[Any]] = {}
    for item in items:
        name, sep, rest = item.partition("=")
        name = name.strip()
        if not sep or not _FIELD_NAME.match(name):
            raise InvalidInputError(f"vary: {item!r} is not FIELD=V1,V2,... with a dotted "
                                    "field such as target.sd_max", field="vary")
        if name in out:
            raise InvalidInputError(f"vary: {name!r} is given twice", field="vary")
        texts = [t.strip() for t in _split_values(rest)]
        if not texts or any(not t for t in texts):
            raise InvalidInputError(f"vary: {item!r} has an empty value", field="vary")
        out[name] = [_toml_value(t) for t in texts]
    return out


def _split_values(text: str) -> list[str]:
    """Split at the commas outside brackets and quotes."""
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def _toml_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _set_field(table: dict[str, Any], name: str, value: Any) -> None:
    """Set the dotted field ``name`` of ``table`` (making missing tables)."""
    parts = name.split(".")
    cur = table
    for k, part in enumerate(parts[:-1]):
        nxt = cur.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise InvalidInputError(f"vary: {name}: {'.'.join(parts[:k + 1])} is "
                                    f"{type(nxt).__name__} {nxt!r}, not a table", field="vary")
        cur = nxt
    cur[parts[-1]] = copy.deepcopy(value)


def expand_jobs(jobs: Any, vary: Mapping[str, Sequence[Any]] | None = None) -> list[Job]:
    """The jobs of a batch, in order and without duplicates.

    Parameters
    ----------
    jobs
        A problem file (``.toml``), a folder (its ``*.toml`` and ``*.jsonl`` files,
        sorted by name), a ``.jsonl`` file (one problem table per line), a table
        (a dict), or a list of these.
    vary
        ``{dotted field: values}``: every job is repeated for each combination of
        values (the last field varies fastest).

    Raises
    ------
    InvalidInputError
        A path does not exist, a folder holds no problem, or ``vary`` is malformed
        or names a field the problem file does not have.
        (A file or line that cannot be read is a job with status ``bad_input``.)
    """
    vary = dict(vary or {})
    for name, values in vary.items():
        if not isinstance(name, str) or not _FIELD_NAME.match(name):
            raise InvalidInputError(f"vary: {name!r} is not a dotted field name", field="vary")
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise InvalidInputError(f"vary: {name}: expected a non-empty list of values, "
                                    f"got {values!r}", field="vary")
    check_vary_fields(list(vary))
    combos = list(itertools.product(*vary.values())) if vary else [()]
    out: dict[str, Job] = {}
    for base in _base_jobs(jobs):
        variants = [base] if base.table is None else [_vary(base, dict(zip(vary, c)))
                                                      for c in combos]
        for job in variants:
            out.setdefault(job.id, job)
    return list(out.values())


@functools.cache
def problem_fields() -> tuple[frozenset[str], frozenset[str], frozenset[str]]:
    """The dotted fields of a problem file (``target.sd_max``, ``robot.payload``,
    ``robot.payload.mass``, ...), those of them that are tables of fields
    (``robot.payload``) and those whose keys are free (``robot.lock``: joint names),
    read from the schema's dataclasses in :mod:`kinoreach.io.problem_file`."""
    from ...io.problem_file import ProblemSpec

    names: set[str] = set()
    tables: set[str] = set()
    free: set[str] = set()

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            name = prefix + f.name
            for kind in _union_members(hints[f.name]):
                if dataclasses.is_dataclass(kind):
                    names.add(name)
                    tables.add(name)
                    walk(typing.cast(type, kind), name + ".")
                elif typing.get_origin(kind) is dict:
                    free.add(name)
            if prefix or name in names:  # ProblemSpec's own source / base_dir are no fields
                names.add(name)

    walk(ProblemSpec, "")
    return frozenset(names), frozenset(tables), frozenset(free)


def _union_members(hint: Any) -> tuple[Any, ...]:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return typing.get_args(hint)
    return (hint,)


def check_vary_fields(names: Sequence[str]) -> None:
    """Refuse a swept field the problem file does not have, naming the nearest one
    (a misspelt field would otherwise make every job a ``bad_input``).

    Raises
    ------
    InvalidInputError
        (Field ``vary``) the first unknown name, with the closest valid field.
    """
    if not names:  # nothing to check: the problem schema stays unloaded
        return
    known, tables, free = problem_fields()
    for name in names:
        if name in known or any(name.startswith(t + ".") for t in free):
            continue
        parts = name.split(".")
        for k in range(1, len(parts)):
            head = ".".join(parts[:k])
            if head in known and head not in tables:
                raise InvalidInputError(f"vary: {name!r}: {head} is a value, not a table",
                                        field="vary")
        near = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
        hint = (f"; did you mean {near[0]!r}?" if near else
                f"; fields start with a section: "
                f"{', '.join(sorted(n for n in known if '.' not in n))}")
        raise InvalidInputError(f"vary: {name!r} is not a field of the problem file{hint}",
                                field="vary")


def _vary(base: Job, values: Mapping[str, Any]) -> Job:
    assert base.table is not None
    table = copy.deepcopy(base.table)
    for name, value in values.items():
        _set_field(table, name, value)
    return Job(job_id(table, base.base_dir), table, base.source, base.base_dir)


def _base_jobs(jobs: Any) -> Iterator[Job]:
    items = [jobs] if isinstance(jobs, (str, os.PathLike, Mapping)) else list(jobs)
    for k, item in enumerate(items):
        if isinstance(item, Mapping):
            table = copy.deepcopy(dict(item))
            cwd = os.getcwd()  # a relative robot.urdf is read from here, on any worker
            yield Job(job_id(table, cwd), table, f"<table {k}>", cwd)
            continue
        if not isinstance(item, (str, os.PathLike)):
            raise InvalidInputError(f"jobs[{k}]: expected a path or a problem table, got "
                                    f"{type(item).__name__}", field="jobs")
        path = FsPath(item)
        if path.is_dir():
            files = sorted([*path.glob("*.toml"), *path.glob("*.jsonl")])
            if not files:
                raise InvalidInputError(f"jobs: folder {str(path)!r} has no .toml or .jsonl "
                                        "files", field="jobs")
            for f in files:
                yield from _file_jobs(f)
        elif path.exists():
            yield from _file_jobs(path)
        else:
            raise InvalidInputError(f"jobs: no such file or folder {str(path)!r}", field="jobs")


def _file_jobs(path: FsPath) -> Iterator[Job]:
    source, base_dir = str(path), str(path.parent.resolve())
    if path.suffix == ".jsonl":
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            yield _unreadable(source, base_dir, "file", f"{source}: file: cannot read: {exc}")
            return
        for n, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            where = f"{source}:{n}"
            try:
                table = json.loads(line)
            except ValueError as exc:
                yield _unreadable(where, base_dir, "file", f"{where}: file: invalid JSON: {exc}")
                continue
            if not isinstance(table, dict):
                yield _unreadable(where, base_dir, "file", f"{where}: file: expected a JSON "
                                  f"object (a problem table), got {type(table).__name__}")
                continue
            yield Job(job_id(table, base_dir), table, where, base_dir)
        return
    try:
        table = tomllib.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        # the library's own message for an unreadable problem file (the client of a
        # batch imports the problem stack only for this: the jobs parse in the workers)
        from ...io.problem_file import load_problem_file

        try:
            load_problem_file(path)
            message = f"{source}: file: cannot read"
        except InvalidInputError as exc:
            message = str(exc)
        yield _unreadable(source, base_dir, "file", message)
        return
    yield Job(job_id(table, base_dir), table, source, base_dir)


def _unreadable(source: str, base_dir: str, field_name: str, message: str) -> Job:
    error = {"type": "ProblemFileError", "field": field_name, "message": message}
    return Job(_digest({"unreadable": source, "message": message}), None, source, base_dir,
               error)
