"""A trajectory as text: trajectory.csv and the ROS 2 JointTrajectory files
(joint_trajectory.json / .yaml), written from templates (a JointTrajectory of
thousands of points is mostly numbers)."""

from __future__ import annotations

import csv
import io
import math
import re
from typing import TYPE_CHECKING, Any

import numpy as np

from .._util.files import json_text
from ..errors import InvalidInputError
from .results import file_sha256  # noqa: F401  (problem_file reads it from here)

if TYPE_CHECKING:
    from ..motion.closed_loop import ClosedLoopTrajectory
    from ..motion.trajectory import PathTrajectory


def trajectory_csv(trajectory: ClosedLoopTrajectory | PathTrajectory,
                   dt: float | None = None) -> str:
    """t, s, ṡ, s̈, λ and per joint q, q̇, q̈, τ: the columns a ROS JointTrajectory
    point needs (positions, velocities, accelerations, effort, time_from_start).

    A closed-loop run gives its own samples (λ of its controller); a
    :class:`~kinoreach.PathTrajectory` is sampled every ``dt`` seconds and at its end
    (λ its actuation level, :meth:`~kinoreach.PathTrajectory.sample`).
    """
    from ..motion.trajectory import PathTrajectory

    if isinstance(trajectory, PathTrajectory):
        if dt is None:
            raise InvalidInputError("dt: a PathTrajectory is written sampled every dt "
                                    "seconds; got dt = None", field="dt")
        smp = trajectory.sample(dt)
        columns = [smp[k] for k in ("t", "s", "sd", "sdd", "lam", "q", "qd", "qdd", "tau")]
    else:
        columns = [trajectory.t, trajectory.s, trajectory.sd, trajectory.sdd, trajectory.lam,
                   trajectory.q, trajectory.dq, trajectory.ddq, trajectory.tau]
    nv = columns[-1].shape[1]
    names = trajectory.joint_names or tuple(f"joint{j}" for j in range(nv))
    header = ["t", "s", "sd", "sdd", "lambda"]
    for prefix in ("q", "dq", "ddq", "tau"):
        header += [f"{prefix}_{n}" for n in names]
    data = np.column_stack(columns)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(header)  # names may need quoting
    # numbers never do: every row in one %-format (the text f"{v:.12g}" gives)
    row = ",".join(["%.12g"] * data.shape[1]) + "\n"
    buf.write((row * data.shape[0]) % tuple(data.ravel().tolist()))
    return buf.getvalue()


#: the keys of a JointTrajectory point as PathTrajectory.to_joint_trajectory writes them
_POINT_KEYS = ["positions", "velocities", "accelerations", "effort", "time_from_start"]


def joint_trajectory_texts(doc: dict[str, Any]) -> tuple[str, str]:
    """The JSON (``json.dumps(doc, indent=1)``) and YAML (``yaml.safe_dump(doc,
    sort_keys=False)``) text of a JointTrajectory document.

    A document as :meth:`~kinoreach.PathTrajectory.to_joint_trajectory` makes it
    (joint names, points of four equally long lists of finite floats and a
    ``time_from_start`` of two ints) is written from one template per file filled
    with one repr per number, shared by both; any other document by
    :func:`~kinoreach._util.files.json_text` and :func:`_yaml`.
    """
    texts = _joint_trajectory_texts(doc)
    return texts if texts is not None else (json_text(doc), _yaml(doc))


def path_joint_trajectory_texts(trajectory: PathTrajectory, dt: float) -> tuple[str, str]:
    """``joint_trajectory_texts(trajectory.to_joint_trajectory(dt))``, the same text,
    filled in from the sampled arrays without making the document's dicts."""
    rows, times = trajectory._joint_trajectory_rows(dt)
    m = rows.shape[1] // 4
    if m and times and bool(np.isfinite(rows).all()):
        texts = _joint_trajectory_template(list(trajectory.joint_names), m,
                                           rows.ravel().tolist(),
                                           [v for sec_nanosec in times for v in sec_nanosec])
        if texts is not None:
            return texts
    return joint_trajectory_texts(trajectory.to_joint_trajectory(dt))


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


def _yaml(doc: dict[str, Any]) -> str:
    """``yaml.safe_dump(doc, sort_keys=False)``: the block-style text written here
    directly for documents of plain keys, short plain strings, numbers, booleans,
    None, lists and mappings (a JointTrajectory: 50x faster than libyaml's emitter),
    else by PyYAML (libyaml's emitter when it has it). Tests compare the two.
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
    for a node PyYAML lays out in its own way (the lines are then not used)."""
    lead = " " * indent if first is None else first
    if isinstance(node, dict):
        return bool(node) and _yaml_mapping(node, indent, lines, strings, lead)
    if isinstance(node, list):
        return _yaml_list(node, indent, lines, strings, lead)
    return False


def _yaml_mapping(node: dict[Any, Any], indent: int, lines: list[str],
                  strings: dict[str, str | None], lead: str) -> bool:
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


def _yaml_list(node: list[Any], indent: int, lines: list[str],
               strings: dict[str, str | None], lead: str) -> bool:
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
