"""MoveIt's ``joint_limits.yaml``: the joint velocity and acceleration limits a MoveIt
configuration package gives its arm (``config/joint_limits.yaml``).

The file is a mapping ``joint_limits: {joint: {has_velocity_limits, max_velocity,
has_acceleration_limits, max_acceleration, ...}}``, with optional top-level
``default_velocity_scaling_factor`` and ``default_acceleration_scaling_factor`` (which
MoveIt applies to planning requests that give none). A limit counts where its
``has_*`` flag is true; keys kinoreach does not use (positions, jerk, effort) are
read past. Joints the file does not name, and limits it leaves off, are ``inf``.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError

#: largest joint_limits.yaml read (bytes): a real one is a few kB
MAX_FILE_BYTES = 1 << 20


@dataclass(frozen=True)
class JointLimits:
    """The limits of a ``joint_limits.yaml`` for the joints ``names``, in their order.

    ``velocity`` and ``acceleration`` are ``inf`` where the file gives no limit;
    ``acceleration`` is None when it gives none at all. ``unused`` names the file's
    joints that are not in ``names`` (a gripper's, on a robot loaded as the arm).
    """

    names: tuple[str, ...]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64] | None
    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    unused: tuple[str, ...] = field(default=())


def _fail(source: str, key: str, message: str) -> InvalidInputError:
    return InvalidInputError(f"{source}: {key}: {message}", field=key)


def _read_text(path: str | os.PathLike[str]) -> str:
    """The file's text: a regular file of at most MAX_FILE_BYTES (never a device or FIFO,
    whose reading would not end)."""
    source = os.fspath(path)
    try:
        st = os.stat(source)
    except OSError as exc:
        raise _fail(source, "file", f"cannot read: {exc.strerror or exc}") from exc
    if not stat.S_ISREG(st.st_mode):
        raise _fail(source, "file", "not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise _fail(source, "file", f"larger than {MAX_FILE_BYTES} bytes; not a joint_limits.yaml")
    with open(source, "rb") as fh:
        raw = fh.read(MAX_FILE_BYTES + 1)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _fail(source, "file", "not UTF-8 text") from exc


def _limit(entry: dict[str, Any], kind: str, source: str, key: str) -> float:
    """``max_<kind>`` where ``has_<kind>_limits`` is true, else inf."""
    flag = entry.get(f"has_{kind}_limits", False)
    if not isinstance(flag, bool):
        raise _fail(source, f"{key}.has_{kind}_limits", f"expected true or false, got {flag!r}")
    if not flag:
        return math.inf
    value = entry.get(f"max_{kind}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        raise _fail(source, f"{key}.max_{kind}",
                    f"expected a positive number (has_{kind}_limits is true), got {value!r}")
    return float(value)


def _scaling(doc: dict[str, Any], name: str, source: str) -> float:
    value = doc.get(name, 1.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
        raise _fail(source, name, f"expected a number in (0, 1], got {value!r}")
    return float(value)


def read_joint_limits(path: str | os.PathLike[str], names: Sequence[str]) -> JointLimits:
    """Read a MoveIt ``joint_limits.yaml`` for the joints ``names`` (a robot's
    ``joint_names``).

    Raises
    ------
    InvalidInputError
        The file is not a regular file of at most :data:`MAX_FILE_BYTES`, not YAML,
        or a value is wrong; the field is the dotted key (``joint_limits.<joint>.max_velocity``).
    """
    import yaml

    source = os.fspath(path)
    try:
        doc = yaml.safe_load(_read_text(path))
    except yaml.YAMLError as exc:
        raise _fail(source, "file", f"invalid YAML: {' '.join(str(exc).split())}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("joint_limits"), dict):
        raise _fail(source, "joint_limits", "expected a mapping 'joint_limits: {joint: {...}}'")
    table: dict[Any, Any] = doc["joint_limits"]
    vel = np.full(len(names), np.inf)
    acc = np.full(len(names), np.inf)
    for i, name in enumerate(names):
        entry = table.get(name)
        if entry is None:
            continue
        key = f"joint_limits.{name}"
        if not isinstance(entry, dict):
            raise _fail(source, key, f"expected a mapping, got {entry!r:.60}")
        vel[i] = _limit(entry, "velocity", source, key)
        acc[i] = _limit(entry, "acceleration", source, key)
    unused = tuple(str(n) for n in table if n not in names)
    return JointLimits(names=tuple(names), velocity=vel,
                       acceleration=acc if np.isfinite(acc).any() else None,
                       velocity_scaling=_scaling(doc, "default_velocity_scaling_factor", source),
                       acceleration_scaling=_scaling(doc, "default_acceleration_scaling_factor",
                                                     source),
                       unused=unused)
