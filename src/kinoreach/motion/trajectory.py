"""Trajectories from a reach-avoid set, by the names the set and the later layers use:
:class:`~kinoreach.PathTrajectory` (:mod:`~kinoreach.motion.path_trajectory`), the
JointTrajectory reader (:mod:`~kinoreach.motion.joint_trajectory`) and the fastest and
fixed-duration trajectories (:mod:`~kinoreach.motion.profiles`)."""

from __future__ import annotations

from .joint_trajectory import read_joint_trajectory
from .path_trajectory import PathTrajectory
from .profiles import duration_range, fastest, trajectory, verify

__all__ = ["PathTrajectory", "duration_range", "fastest", "read_joint_trajectory",
           "trajectory", "verify"]
