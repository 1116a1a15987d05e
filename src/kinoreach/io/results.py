"""The content of result.json: the set, the run's inputs and timings, and what
decides the result (package versions, the model's and the input files' SHA-256)."""

from __future__ import annotations

import hashlib
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..motion.closed_loop import ClosedLoopTrajectory
    from ..reachavoid import ReachAvoidSet


def json_safe(obj: Any) -> Any:
    """JSON-safe copy: arrays to lists, non-finite floats (inf, NaN) to None (null)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "biu" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()  # what the element-wise copy below gives, at once
        return json_safe(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if np.isfinite(x) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


#: version of the layout of result.json: 2 added schema_version, versions,
#: model_sha256 and the trajectory entry
RESULT_SCHEMA_VERSION = 2

#: the distributions whose versions decide a result
VERSIONED_PACKAGES = ("kinoreach", "pin", "numpy", "scipy", "example-robot-data",
                      "example-robot-data-loaders")


def package_versions() -> dict[str, str | None]:
    """Installed versions of :data:`VERSIONED_PACKAGES` (None where not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def model_sha256(model: Any) -> str:
    """SHA-256 of the Pinocchio model actually used (its text serialisation): the
    URDF with every lock, payload and limit change applied, so two results with the
    same hash come from the same dynamics."""
    return hashlib.sha256(model.saveToString().encode()).hexdigest()


def file_sha256(path: str | FsPath) -> str:
    """SHA-256 of a file's bytes (the URDF or waypoint file a problem names)."""
    return hashlib.sha256(FsPath(path).read_bytes()).hexdigest()


def result_document(ras: ReachAvoidSet, trajectory: ClosedLoopTrajectory | None,
                    inputs: dict[str, Any], timings: dict[str, float],
                    info: dict[str, Any] | None = None,
                    polylines: dict[str, Any] | None = None) -> dict[str, Any]:
    """The content of result.json; ``info`` (the chosen trajectory's kind, x0,
    duration, ...) becomes its ``trajectory`` entry; ``polylines``: the set's
    :meth:`~kinoreach.ReachAvoidSet.polylines` when the caller has them."""
    from .._version import __version__

    poly = ras.polylines() if polylines is None else polylines
    doc: dict[str, Any] = {
        "schema_version": RESULT_SCHEMA_VERSION,
        "kinoreach_version": __version__,
        "versions": package_versions(),
        "model_sha256": model_sha256(ras.problem.robot.model),
        "inputs": inputs,
        "problem": ras.problem.describe(),
        "reach_avoid_set": {**ras.summary(),
                            "upper": {"s": poly["s"], "sd": poly["upper"]},
                            "lower": {"s": poly["s"], "sd": poly["lower"]}},
        "timings_s": timings,
    }
    if trajectory is not None:
        doc["closed_loop"] = {"x0": [trajectory.s[0], trajectory.sd[0]],
                              "status": trajectory.status, "reached": trajectory.reached,
                              "time_to_target_s": trajectory.t_final,
                              "max_torque_violation": trajectory.max_torque_violation()}
    if info is not None:
        doc["trajectory"] = info
    return json_safe(doc)
