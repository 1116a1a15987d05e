"""Loading robot models: URDF files through Pinocchio, with the model check, and the
limits a model carries (:meth:`kinoreach.Robot.from_urdf`, :meth:`~kinoreach.Robot.from_model`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path as FsPath

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.stderr import CapturedStderr
from .._util.validation import is_number
from ..errors import InvalidInputError
from .check import check_model, check_parser_text


def urdf_model(path: str | os.PathLike[str]) -> tuple[pin.Model, str]:
    """The checked Pinocchio model of a URDF file and its description for messages
    (see :meth:`kinoreach.Robot.from_urdf`)."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidInputError(f"urdf: expected a file name, got {path!r:.60}", field="urdf")
    path = FsPath(path)
    if not path.is_file():
        raise InvalidInputError(f"urdf: no such file {str(path)!r}", field="urdf")
    check_urdf_tree(path)
    captured = CapturedStderr()  # urdfdom prints its parse errors on fd 2
    with captured:
        try:
            # mimic=True: a <mimic> joint becomes a JointModelMimic the model check
            # refuses, instead of an independent joint with an actuator of its own
            model = pin.buildModelFromUrdf(str(path), mimic=True)
        except Exception as exc:  # pinocchio raises plain ValueError/RuntimeError
            failure: Exception | None = exc
        else:
            failure = None
    if failure is not None:
        detail = " ".join(captured.text.split())
        raise InvalidInputError(
            f"urdf: cannot parse {str(path)!r}: {failure}"
            + (f" (parser: {detail})" if detail else ""), field="urdf") from failure
    source = f"urdf {str(path)!r}"
    check_parser_text(captured.text, source)
    check_model(model, source=source, parser_text=captured.text)
    if captured.text:
        sys.stderr.write(captured.text)  # warnings of a successful load are not ours
    return model, source


def model_limits(model: pin.Model, torque_limits: tuple[ArrayLike, ArrayLike] | None,
             velocity_limits: ArrayLike | None, source: str
             ) -> tuple[tuple[ArrayLike, ArrayLike], ArrayLike]:
    """The torque and velocity limits of a robot built on ``model``: the given ones, or
    the model's own (see :meth:`kinoreach.Robot.from_model`)."""
    if torque_limits is None:
        effort = np.asarray(model.effortLimit, dtype=float)
        bad = ~np.isfinite(effort) | (effort <= 0)
        if np.any(bad):
            joints = [model.names[1 + int(i)] for i in np.flatnonzero(bad)]
            raise InvalidInputError(
                f"robot.torque_limits: {source} has no usable effort limit for joints "
                f"{joints} (effort = {effort[bad].tolist()}); "
                "pass torque_limits=(tau_min, tau_max)", field="robot.torque_limits"
            )
        torque_limits = (-effort, effort)
    if velocity_limits is None:
        velocity_limits = _model_velocity_limits(model, source)
    elif is_number(velocity_limits):  # one value for every joint (e.g. inf)
        velocity_limits = np.full(model.nv, float(velocity_limits))  # type: ignore[arg-type]
    return torque_limits, velocity_limits


def _model_velocity_limits(model: pin.Model, source: str) -> NDArray[np.float64]:
    """The model's joint speed limits (``inf`` where it has none); see
    :meth:`Robot.from_model` for the zero ones."""
    vel = np.asarray(model.velocityLimit, dtype=float).copy()
    # zero velocity and effort on every joint: a URDF without limits (exporters write
    # placeholders), whose torque limits the caller gives anyway
    placeholders = bool(np.all(vel == 0) and np.all(np.asarray(model.effortLimit) == 0))
    bad = np.isnan(vel) | (vel < 0) | ((vel == 0) & (not placeholders))
    if np.any(bad):
        joints = [model.names[1 + int(i)] for i in np.flatnonzero(bad)]
        raise InvalidInputError(
            f"robot.velocity_limits: {source} has no usable velocity limit for joints "
            f"{joints} (velocity = {vel[bad].tolist()}); give velocity limits (robot: "
            "velocity_limits=..., inf for none; problem file: limits.joint_velocity = "
            "[...] or \"none\")", field="robot.velocity_limits")
    vel[vel == 0] = np.inf
    return vel


#: largest URDF file read (bytes): robot descriptions are at most a few MB
MAX_URDF_BYTES = 64 << 20


def check_urdf_tree(path: FsPath) -> None:
    """Refuse a URDF whose joints do not make a tree of links before Pinocchio parses
    it: a joint from a link to itself, a link with two parent joints, or a loop crashes
    ``pinocchio.buildModelFromUrdf`` (urdfdom lets such trees through)."""
    import xml.etree.ElementTree as ET

    if path.stat().st_size > MAX_URDF_BYTES:
        raise InvalidInputError(f"urdf: {str(path)!r} is larger than {MAX_URDF_BYTES} bytes",
                                field="urdf")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, ValueError):
        return  # not XML: urdfdom refuses it with its own diagnosis
    parent_of: dict[str, str] = {}
    for joint in root.iter("joint"):
        name = joint.get("name", "?")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue  # urdfdom reports a joint without its links
        a, b = parent.get("link"), child.get("link")
        if a == b:
            raise InvalidInputError(f"urdf: {str(path)!r}: joint {name!r} connects link {a!r} "
                                    "to itself", field="urdf")
        if b in parent_of:
            raise InvalidInputError(f"urdf: {str(path)!r}: link {b!r} is the child of two "
                                    f"joints (its links are not a tree)", field="urdf")
        parent_of[str(b)] = str(a)
    for link in parent_of:  # following parents from any link must end at the root
        seen = {link}
        while link in parent_of:
            link = parent_of[link]
            if link in seen:
                raise InvalidInputError(f"urdf: {str(path)!r}: its joints make a loop through "
                                        f"link {link!r} (the links must be a tree)", field="urdf")
            seen.add(link)
