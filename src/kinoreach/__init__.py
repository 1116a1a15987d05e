"""kinoreach: reach-avoid sets and safe velocity control of manipulators on a path.

Data flows one way: robot model → path → path dynamics → constraints → problem →
reach-avoid set → controller / simulation → outputs.

The public names (``kr.Problem``, ``kr.reach_avoid_set``, ``kr.batch``, ...) are
imported on first use (PEP 562 module ``__getattr__``): ``import kinoreach`` loads
only the version and the exceptions, so that the command line starts fast and never
pays for SciPy, Pinocchio, matplotlib or Dask it does not use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .errors import (
    AssumptionError,
    InfeasibleError,
    IntegrationError,
    InvalidInputError,
    KinoreachError,
    LimitWarning,
    UnknownRobotError,
)

if TYPE_CHECKING:  # the same names, eagerly, for type checkers
    from .app import batch
    from .flow.options import IntegrationOptions
    from .model import catalog as robots
    from .model import limits
    from .model.limits import (
        CallableTorqueLimit,
        ConstantTorqueLimit,
        EndEffectorSpeedLimit,
        JointAccelerationLimit,
        JointVelocityLimit,
        KineticEnergyLimit,
        TorqueSpeedCurve,
        VelocityCurve,
    )
    from .model.path import JointLine, JointSpline, MappedPath, Path, PlanarArc, path_from
    from .model.robot import Robot
    from .motion.closed_loop import ClosedLoopTrajectory, simulate
    from .motion.control import ActuationController, ConstantController
    from .motion.joint_trajectory import read_joint_trajectory
    from .motion.path_trajectory import PathTrajectory
    from .motion.profiles import fastest
    from .plan.chain import ChainSet, Roadmap, chain, simulate_chain
    from .plan.retime import retime, time_optimal
    from .reachavoid import BoundaryInterval, ReachAvoidSet, reach_avoid_set
    from .xset.problem import Problem
    from .xset.target import Target

#: public name -> the module defining it (imported when the name is first used)
_LAZY = {
    "ActuationController": "motion.control", "ConstantController": "motion.control",
    "IntegrationOptions": "flow.options",
    "CallableTorqueLimit": "model.limits", "ConstantTorqueLimit": "model.limits",
    "EndEffectorSpeedLimit": "model.limits", "JointAccelerationLimit": "model.limits",
    "JointVelocityLimit": "model.limits", "KineticEnergyLimit": "model.limits",
    "TorqueSpeedCurve": "model.limits", "VelocityCurve": "model.limits",
    "JointLine": "model.path", "JointSpline": "model.path", "MappedPath": "model.path",
    "Path": "model.path", "PlanarArc": "model.path", "path_from": "model.path",
    "Robot": "model.robot",
    "Problem": "xset.problem", "Target": "xset.target",
    "ClosedLoopTrajectory": "motion.closed_loop", "simulate": "motion.closed_loop",
    "PathTrajectory": "motion.path_trajectory", "fastest": "motion.profiles",
    "read_joint_trajectory": "motion.joint_trajectory",
    "BoundaryInterval": "reachavoid", "ReachAvoidSet": "reachavoid",
    "reach_avoid_set": "reachavoid",
    "ChainSet": "plan.chain", "Roadmap": "plan.chain", "chain": "plan.chain",
    "simulate_chain": "plan.chain",
    "time_optimal": "plan.retime", "retime": "plan.retime",
}

#: modules reachable as attributes before anyone imported them (``kr.robots``)
_MODULES = {
    "batch": "app.batch", "limits": "model.limits", "robots": "model.catalog",
    **{name: name for name in ("app", "engine", "flow", "io", "model", "motion", "plan",
                               "reachavoid", "tolerances", "xset")},
}


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _MODULES:
        value = importlib.import_module(f".{_MODULES[name]}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_MODULES))


__all__ = [
    "ActuationController", "AssumptionError", "BoundaryInterval", "CallableTorqueLimit",
    "ChainSet", "Roadmap", "chain", "simulate_chain",
    "ClosedLoopTrajectory", "ConstantController", "ConstantTorqueLimit",
    "EndEffectorSpeedLimit", "InfeasibleError", "IntegrationError", "IntegrationOptions",
    "InvalidInputError", "JointAccelerationLimit", "JointLine", "JointSpline",
    "JointVelocityLimit",
    "KineticEnergyLimit", "KinoreachError", "LimitWarning", "MappedPath", "Path", "PathTrajectory",
    "PlanarArc", "Problem", "ReachAvoidSet", "Robot", "Target", "TorqueSpeedCurve",
    "UnknownRobotError", "VelocityCurve", "__version__", "batch", "fastest", "limits",
    "path_from", "reach_avoid_set", "read_joint_trajectory", "retime", "robots", "simulate",
    "time_optimal",
]
