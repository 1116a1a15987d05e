"""The ROS 2 ``trajectory_msgs/JointTrajectory`` of a trajectory: its document, the one
writer of its JSON and YAML text, and the reader.

A document is ``joint_names`` and ``points``, each point with ``positions``,
``velocities``, ``accelerations``, ``effort`` (one value per joint) and
``time_from_start: {sec, nanosec}`` (:func:`joint_trajectory_document`). Its texts are
``json.dumps(doc, indent=1)`` (:func:`to_json_text`) and PyYAML's
``yaml.safe_dump(doc, sort_keys=False)`` (:func:`to_yaml_text`), byte for byte, written
here without PyYAML's emitter: on a 7-joint, 2000-point document (1.5 MB of YAML)
libyaml's ``CSafeDumper`` takes 1.7 s and PyYAML's pure-Python dumper 3.0 s, this
writer 0.16 s, and the template of :func:`path_joint_trajectory_texts` (both texts
from the sampled arrays) 0.12 s; PyYAML is imported only for strings that are not
plain words, and tests compare every text with PyYAML's.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path as FsPath
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .._util.files import atomic_write, json_text
from ..errors import InvalidInputError

__all__ = ["joint_trajectory_document", "joint_trajectory_texts", "path_joint_trajectory_texts",
           "point_rows", "read_joint_trajectory", "to_json_text", "to_yaml_text"]

Array = NDArray[np.float64]
#: a point's time_from_start as ROS writes it: whole seconds and nanoseconds
Time = tuple[int, int]


class Sampled(Protocol):
    """What the writers need of a trajectory (:class:`~kinoreach.PathTrajectory`)."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    def _joint_trajectory_rows(self, dt: float) -> tuple[Array, list[Time]]:
        """The points sampled every ``dt`` seconds: :func:`point_rows` of the samples."""
        ...


def point_rows(samples: dict[str, Array]) -> tuple[Array, list[Time]]:
    """The points of samples ``t`` (n,), ``q``, ``qd``, ``qdd``, ``tau`` (n, nv) as arrays:
    one row per point of positions, velocities, accelerations and effort (4 nv values),
    and each point's ``time_from_start`` as (sec, nanosec), rounded to the nanosecond."""
    times = []
    for t in samples["t"].tolist():
        ns = round(t * 1e9)
        times.append((ns // 1_000_000_000, ns % 1_000_000_000))
    return np.hstack([samples["q"], samples["qd"], samples["qdd"], samples["tau"]]), times


def joint_trajectory_document(traj: Sampled, dt: float = 0.01) -> dict[str, Any]:
    """The JointTrajectory of ``traj`` sampled every ``dt`` seconds and at its end, as a
    dict: ``joint_names`` and ``points``, each with ``positions``, ``velocities``,
    ``accelerations``, ``effort`` and ``time_from_start: {sec, nanosec}``."""
    rows, times = traj._joint_trajectory_rows(dt)
    m = rows.shape[1] // 4
    return {"joint_names": list(traj.joint_names), "points": [
        {"positions": r[:m], "velocities": r[m:2 * m], "accelerations": r[2 * m:3 * m],
         "effort": r[3 * m:], "time_from_start": {"sec": sec, "nanosec": nanosec}}
        for r, (sec, nanosec) in zip(rows.tolist(), times)]}


def to_json_text(doc: Any) -> str:
    """``json.dumps(doc, indent=1)``, the same text
    (:func:`~kinoreach._util.files.json_text`)."""
    return json_text(doc)


def read_joint_trajectory(path: str | FsPath) -> dict[str, Any]:
    """Read a JointTrajectory file written by :meth:`~kinoreach.PathTrajectory.write_json`
    or :meth:`~kinoreach.PathTrajectory.write_yaml` (by its suffix: ``.yaml``/``.yml`` or
    JSON).

    Returns ``joint_names`` (tuple), ``t`` (n,) in seconds and ``positions``,
    ``velocities``, ``accelerations``, ``effort`` (n, nv).

    Raises
    ------
    InvalidInputError
        ``path`` is not a file name, cannot be read, or is not a JointTrajectory
        document (the message names the file).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidInputError(f"path: expected a file name, got {path!r:.60}", field="path")
    path = FsPath(path)
    try:
        text = path.read_text()
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name, not UTF-8
        raise InvalidInputError(f"path: cannot read {str(path)!r}: {exc}", field="path") from exc
    doc = _parse(path, text)
    try:
        names = tuple(str(n) for n in doc["joint_names"])
        pts = doc["points"]
        out: dict[str, Any] = {"joint_names": names, "t": np.array(
            [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts],
            dtype=float)}
        for key in ("positions", "velocities", "accelerations", "effort"):
            out[key] = np.array([p[key] for p in pts], dtype=float).reshape(len(pts), len(names))
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        # OverflowError: an integer past the float range
        raise InvalidInputError(f"path: {str(path)!r} is not a JointTrajectory document "
                                f"({type(exc).__name__}: {exc})", field="path") from exc
    for key in ("t", "positions", "velocities", "accelerations", "effort"):
        bad = ~np.isfinite(out[key])
        if bad.any():  # JSON's NaN / Infinity literals: a trajectory no robot can follow
            k = int(np.argwhere(bad)[0][0])
            raise InvalidInputError(f"path: {str(path)!r}: point {k} has a non-finite {key} "
                                    f"value", field="path")
    return out


def _parse(path: FsPath, text: str) -> Any:
    """The document in ``text``: YAML for a ``.yaml`` / ``.yml`` file, else JSON."""
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise InvalidInputError(f"path: {str(path)!r} is not YAML: {exc}", field="path") from exc
    try:
        return json.loads(text)
    except ValueError as exc:
        raise InvalidInputError(f"path: {str(path)!r} is not JSON: {exc}", field="path") from exc


#: the keys of a JointTrajectory point as joint_trajectory_document writes them
_POINT_KEYS = ["positions", "velocities", "accelerations", "effort", "time_from_start"]


def joint_trajectory_texts(doc: dict[str, Any]) -> tuple[str, str]:
    """The JSON (``json.dumps(doc, indent=1)``) and YAML (``yaml.safe_dump(doc,
    sort_keys=False)``) text of a JointTrajectory document.

    A document as :func:`joint_trajectory_document` makes it
    (joint names, points of four equally long lists of finite floats and a
    ``time_from_start`` of two ints) is written from one template per file filled
    with one repr per number, shared by both; any other document by
    :func:`to_json_text` and :func:`to_yaml_text`.
    """
    texts = _joint_trajectory_texts(doc)
    return texts if texts is not None else (to_json_text(doc), to_yaml_text(doc))


def path_joint_trajectory_texts(trajectory: Sampled, dt: float) -> tuple[str, str]:
    """``joint_trajectory_texts(joint_trajectory_document(trajectory, dt))``, the same
    text, filled in from the sampled arrays without making the document's dicts."""
    rows, times = trajectory._joint_trajectory_rows(dt)
    m = rows.shape[1] // 4
    if m and times and bool(np.isfinite(rows).all()):
        texts = _joint_trajectory_template(list(trajectory.joint_names), m,
                                           rows.ravel().tolist(),
                                           [v for sec_nanosec in times for v in sec_nanosec])
        if texts is not None:
            return texts
    return joint_trajectory_texts(joint_trajectory_document(trajectory, dt))


def _joint_trajectory_texts(doc: Any) -> tuple[str, str] | None:
    if type(doc) is not dict or list(doc) != ["joint_names", "points"]:
        return None
    points = doc["points"]
    if type(points) is not list or not points or type(points[0]) is not dict:
        return None
    m = len(points[0].get("positions", ()))
    floats: list[float] = []
    ints: list[int] = []
    for p in points:
        if type(p) is not dict or list(p) != _POINT_KEYS:
            return None
        for key in _POINT_KEYS[:4]:
            v = p[key]
            if type(v) is not list or len(v) != m:
                return None
            floats += v
        tfs = p["time_from_start"]
        if type(tfs) is not dict or list(tfs) != ["sec", "nanosec"] or \
                type(tfs["sec"]) is not int or type(tfs["nanosec"]) is not int:
            return None
        ints += (tfs["sec"], tfs["nanosec"])
    if m == 0 or set(map(type, floats)) != {float} or not all(map(math.isfinite, floats)):
        return None
    return _joint_trajectory_template(doc["joint_names"], m, floats, ints)


def _joint_trajectory_template(names: Any, m: int, floats: list[float], ints: list[int]
                               ) -> tuple[str, str] | None:
    """The two texts of the points: each 4 ``m`` finite floats of ``floats`` (positions,
    velocities, accelerations, effort) and 2 ints of ``ints`` (sec, nanosec), in order;
    None for joint names PyYAML writes in its own way."""
    head_lines: list[str] = []
    if not _yaml_block({"joint_names": names}, 0, head_lines, {}):
        return None  # names PyYAML writes in its own way (also not a list of strings)
    reprs = list(map(float.__repr__, floats))
    n, k = len(ints) // 2, 4 * m

    def merged(texts: list[str]) -> tuple[Any, ...]:
        out: list[Any] = []
        for i in range(n):  # a point's 4 m numbers, then its sec and nanosec
            out += texts[i * k:(i + 1) * k]
            out += ints[2 * i:2 * i + 2]
        return tuple(out)

    values = merged(reprs)
    # PyYAML writes a float's repr with ".0" before a bare exponent ("1.0e-05")
    yaml_reprs = [r.replace("e", ".0e", 1) if "e" in r and "." not in r else r for r in reprs]
    yaml_values = values if yaml_reprs == reprs else merged(yaml_reprs)
    json_point = "  {\n" + ",\n".join(
        f'   "{key}": [\n' + ",\n".join(["    %s"] * m) + "\n   ]"
        for key in _POINT_KEYS[:4]) + \
        ',\n   "time_from_start": {\n    "sec": %d,\n    "nanosec": %d\n   }\n  }'
    yaml_point = "- " + "\n  ".join(
        f"{key}:\n" + "\n".join(["  - %s"] * m) for key in _POINT_KEYS[:4]) + \
        "\n  time_from_start:\n    sec: %d\n    nanosec: %d"
    head = json_text({"joint_names": names})[:-2]  # without "\n}"
    json_doc = head + ',\n "points": [\n' + ",\n".join([json_point] * n) % values + "\n ]\n}"
    body = "\n".join([yaml_point] * n) % yaml_values
    yaml_doc = "\n".join(head_lines) + "\npoints:\n" + body + "\n"
    return json_doc, yaml_doc


def to_yaml_text(doc: dict[str, Any]) -> str:
    """``yaml.safe_dump(doc, sort_keys=False)``: the block-style text written here
    directly for documents of plain keys, short plain strings, numbers, booleans,
    None, lists and mappings (a JointTrajectory: ten times faster than libyaml's
    ``CSafeDumper``, module docstring), else by PyYAML (libyaml's emitter when it has
    it). Tests compare the two.
    PyYAML is imported only for a string that is not a plain word and for the
    documents it writes itself."""
    lines: list[str] = []
    if _yaml_block(doc, 0, lines, {}):
        return "\n".join(lines) + "\n"
    import yaml

    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return yaml.dump(doc, Dumper=dumper, sort_keys=False)


#: a float's repr with an exponent and no point ("1e-05"), one per line: PyYAML
#: writes "1.0e-05"
_BARE_EXPONENT = re.compile(r"^(-?\d)e", re.MULTILINE)


#: a word PyYAML writes plain (unquoted) unless it is one of :data:`_YAML_WORDS`
_PLAIN_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: the words PyYAML's resolver reads as booleans or null (YAML 1.1): quoted
_YAML_WORDS = frozenset(
    w for base in ("yes", "no", "true", "false", "on", "off", "null")
    for w in (base, base.capitalize(), base.upper()))


def _yaml_scalar(x: Any, strings: dict[str, str | None]) -> str | None:
    """PyYAML's text of a scalar (SafeRepresenter rules), None if not one handled here."""
    if x is None:
        return "null"
    if x is True or x is False:
        return "true" if x else "false"
    if type(x) is int:
        return str(x)
    if type(x) is float:
        if x != x:
            return ".nan"
        if x in (math.inf, -math.inf):
            return ".inf" if x > 0 else "-.inf"
        text = repr(x).lower()
        return text.replace("e", ".0e", 1) if "." not in text and "e" in text else text
    if type(x) is str:
        if x not in strings:  # plain (no quotes, no folding) when PyYAML writes it so
            if 0 < len(x) <= 60 and _PLAIN_WORD.match(x) and x not in _YAML_WORDS:
                strings[x] = x  # a joint name or a key: no need to ask PyYAML
            else:
                ok = 0 < len(x) <= 60 and " " not in x and "\n" not in x
                out = _yaml_safe_dump(x) if ok else ""
                strings[x] = x if out in (x + "\n", x + "\n...\n") else None
        return strings[x]
    return None


def _yaml_safe_dump(x: str) -> str:
    import yaml

    return yaml.safe_dump(x)


def _yaml_block(node: Any, indent: int, lines: list[str], strings: dict[str, str | None],
                first: str | None = None) -> bool:
    """Append the block-style lines of a mapping or list ``node`` at ``indent``
    (``first``: the prefix of its first line, "- " of an enclosing list item); False
    for a node written here in no way PyYAML would (``lines`` is then to be dropped)."""
    lead = " " * indent if first is None else first
    if isinstance(node, dict):
        return bool(node) and _yaml_mapping(node, indent, lead, lines, strings)
    if isinstance(node, list):
        return _yaml_list(node, indent, lead, lines, strings)
    return False


def _yaml_mapping(node: dict[Any, Any], indent: int, lead: str, lines: list[str],
                  strings: dict[str, str | None]) -> bool:
    pad = " " * indent
    for key, value in node.items():
        k = _yaml_scalar(key, strings) if type(key) is str else None
        if k is None:
            return False
        if isinstance(value, (dict, list)):
            if not value:
                lines.append(f"{lead}{k}: {'{}' if isinstance(value, dict) else '[]'}")
            else:  # a nested mapping is indented, a list in a mapping is not
                lines.append(f"{lead}{k}:")
                inner = indent + 2 if isinstance(value, dict) else indent
                if not _yaml_block(value, inner, lines, strings):
                    return False
        else:
            v = _yaml_scalar(value, strings)
            if v is None:
                return False
            lines.append(f"{lead}{k}: {v}")
        lead = pad
    return True


def _yaml_list(node: list[Any], indent: int, lead: str, lines: list[str],
               strings: dict[str, str | None]) -> bool:
    pad = " " * indent
    if node and set(map(type, node)) == {float}:  # a JointTrajectory's vectors
        text = "\n".join(map(float.__repr__, node))
        if "n" not in text:  # no nan, no inf: _yaml_scalar's text, all at once
            text = _BARE_EXPONENT.sub(r"\1.0e", text) if "e" in text else text
            lines.append(lead + "- " + text.replace("\n", "\n" + pad + "- "))
            return True
    for item in node:
        if isinstance(item, dict) and item:
            if not _yaml_block(item, indent + 2, lines, strings, first=lead + "- "):
                return False
        elif isinstance(item, (dict, list)):
            return False  # lists of lists and empty containers: PyYAML's own layout
        else:
            v = _yaml_scalar(item, strings)
            if v is None:
                return False
            lines.append(f"{lead}- {v}")
        lead = pad
    return True


class Exportable:
    """The ROS 2 JointTrajectory export of a motion that can be sampled in time: what
    :class:`~kinoreach.PathTrajectory` and a chain's trajectory share. The class using
    it gives ``sample(dt)`` (``t``, ``q``, ``qd``, ``qdd``, ``tau``) and ``joint_names``."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, in the order of the samples' columns (the class's own)."""
        raise NotImplementedError

    def sample(self, dt: float) -> dict[str, Array]:
        """Uniform samples every ``dt`` seconds and at the end (the class's own)."""
        raise NotImplementedError

    def to_joint_trajectory(self, dt: float = 0.01) -> dict[str, Any]:
        """A ROS 2 ``trajectory_msgs/JointTrajectory`` as a dict, sampled every ``dt``
        seconds and at the end
        (:func:`~kinoreach.motion.joint_trajectory.joint_trajectory_document`)."""
        return joint_trajectory_document(self, dt)

    def _joint_trajectory_rows(self, dt: float = 0.01) -> tuple[Array, list[tuple[int, int]]]:
        """The points of :meth:`to_joint_trajectory` as arrays
        (:func:`~kinoreach.motion.joint_trajectory.point_rows` of :meth:`sample`)."""
        return point_rows(self.sample(dt))

    def write_json(self, path: str | FsPath, dt: float = 0.01) -> FsPath:
        """Write :meth:`to_joint_trajectory` as JSON (atomically)."""
        path = FsPath(path)
        atomic_write(path, to_json_text(self.to_joint_trajectory(dt)))
        return path

    def write_yaml(self, path: str | FsPath, dt: float = 0.01) -> FsPath:
        """Write :meth:`to_joint_trajectory` as YAML (atomically), the text of PyYAML's
        ``safe_dump(doc, sort_keys=False)``
        (:func:`~kinoreach.motion.joint_trajectory.to_yaml_text`)."""
        path = FsPath(path)
        atomic_write(path, to_yaml_text(self.to_joint_trajectory(dt)))
        return path
