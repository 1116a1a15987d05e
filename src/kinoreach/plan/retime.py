"""Retime a path in one call: R_ε(X_T), then its fastest trajectory; or waypoints,
as a toppra or TOTG user retimes them (:func:`retime`).

:func:`time_optimal` sits above :mod:`kinoreach.reachavoid` (it builds the set), while
the trajectories themselves (:mod:`kinoreach.motion.profiles`) sit below it, so that the
set's methods :meth:`~kinoreach.ReachAvoidSet.fastest` and
:meth:`~kinoreach.ReachAvoidSet.trajectory` can use them.
"""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import ArrayLike

from ..errors import LimitWarning
from ..flow.options import IntegrationOptions
from ..model.moveit import JointLimits
from ..model.path import JointSpline, Path
from ..model.path.stops import rest_pieces
from ..model.robot import Robot
from ..motion.path_trajectory import PathTrajectory
from ..motion.profiles import fastest
from ..reachavoid import reach_avoid_set
from ..xset.problem import Problem, known_accelerations
from ..xset.target import Target
from .chain import ChainTrajectory, chain

__all__ = ["REST_TO_REST", "retime", "time_optimal"]

#: the default target of :func:`time_optimal`: stop exactly at the end of the path
REST_TO_REST = Target(1.0, 0.0, 0.0)


def time_optimal(problem: Problem, x0: ArrayLike = (0.0, 0.0),
                 target: Target = REST_TO_REST, eps: float = 1e-4, *,
                 options: IntegrationOptions | None = None) -> PathTrajectory:
    """Retime a path in one call: R_ε(X_T) with :func:`~kinoreach.reach_avoid_set`,
    then :func:`~kinoreach.motion.profiles.fastest` from ``x0`` (rest to rest by default).

    ``eps`` is the ε of Algorithm 2: the fastest trajectory dips by up to ε below
    V^u at each switch point of Z_u, so a small ε gives a duration close to the
    time-optimal one of the path.
    """
    ras = reach_avoid_set(problem, target, eps=eps, options=options)
    return _said(fastest(ras, x0, options=options))


def _said(traj: PathTrajectory) -> PathTrajectory:
    """``traj``, with a :class:`LimitWarning` where it exceeds the robot's own limits
    that its problem does not enforce (:meth:`PathTrajectory.exceeded_robot_limits`)."""
    import warnings

    over = traj.exceeded_robot_limits()
    if over:
        worst = max(over.items(), key=lambda kv: kv[1][0] / kv[1][1])
        warnings.warn(
            f"the trajectory exceeds {len(over)} of the robot's joint velocity limits that "
            f"the problem does not enforce (worst {worst[0]}: {worst[1][0]:.4g} against "
            f"{worst[1][1]:.4g}, +{100 * (worst[1][0] / worst[1][1] - 1):.0f} %); pass "
            "joint_velocity_limits='robot' (the default) to hold them", LimitWarning,
            stacklevel=3)
    return traj


def retime(waypoints: ArrayLike | str | os.PathLike[str] | Path,
           robot: Robot | str | None = None,
           *, limits: str | os.PathLike[str] | JointLimits | None = None,
           knots: str = "chord", velocity_scaling: float = 1.0,
           acceleration_scaling: float = 1.0, duration: float | None = None,
           eps: float = 1e-4, options: IntegrationOptions | None = None
           ) -> PathTrajectory | ChainTrajectory:
    """Retime waypoints rest to rest in one call, as a toppra or TOTG user does.

    A C² spline through ``waypoints`` (an ``(n, nv)`` array, or a CSV / ``.npy`` file,
    :meth:`~kinoreach.JointSpline.from_csv`), or a path given, then the fastest
    trajectory from rest to rest (or, with ``duration``, one that takes that long)
    inside R_ε.

    A path that comes to rest (‖q'‖ below :data:`ALPHA0_RTOL` of its largest, found by
    :func:`~kinoreach.model.path.stops.find_stops`) is retimed as the curve it is: where
    its direction is continuous (a clamped spline's ends, a via-point where it stops
    and goes on) by its arc length
    (:class:`~kinoreach.model.path.arclength.ArcLengthPath`), and where it turns back
    (or turns a corner) split into pieces that each come to rest there, retimed rest to
    rest as a chain (:func:`~kinoreach.plan.chain.chain`): the result is then one
    :class:`~kinoreach.plan.chain.ChainTrajectory` of the whole motion, whose
    ``chainset`` holds each piece's set. With ``duration`` on a split path, each
    piece gets a share of it in proportion to its fastest duration. A path that stops
    and stays (q' = 0 on an interval) is refused with Assumption 1's error.

    Parameters
    ----------
    waypoints
        The joint waypoints, or a :class:`~kinoreach.model.path.Path` (e.g. a
        :class:`~kinoreach.JointSpline` with ``bc_type="clamped"``).
    robot
        A :class:`~kinoreach.Robot` or a catalogue name (``kr.robots.load``); its
        torque limits and its own velocity and acceleration limits apply. None: a
        kinematic robot (:func:`kinoreach.robots.kinematic`) from ``limits`` alone.
    limits
        A MoveIt ``joint_limits.yaml`` (or what :func:`~kinoreach.model.moveit.read_joint_limits`
        read): its velocity and acceleration limits replace the robot's where it gives them.
    knots
        ``"chord"`` (default), ``"uniform"`` or ``"centripetal"``.
    velocity_scaling, acceleration_scaling
        Factors in (0, 1] on the velocity and acceleration limits (MoveIt's).
    duration
        Seconds the trajectory takes; it must lie in the range the set allows.
    eps
        The ε of Algorithm 2 (the duration is within about ε of the optimum's).
    """
    from .._util.validation import as_scalar
    from ..errors import InvalidInputError
    from ..model.catalog import kinematic, load
    from ..model.moveit import read_joint_limits

    v_scale = as_scalar(velocity_scaling, "velocity_scaling", positive=True, hi=1.0)
    a_scale = as_scalar(acceleration_scaling, "acceleration_scaling", positive=True, hi=1.0)
    if isinstance(robot, str):
        robot = load(robot)
    if robot is not None and not isinstance(robot, Robot):
        raise InvalidInputError(f"robot: expected a kinoreach.Robot, a robot's name or None, "
                                f"got {type(robot).__name__} {robot!r:.60}", field="robot")
    if limits is not None and not isinstance(limits, (str, os.PathLike, JointLimits)):
        raise InvalidInputError(f"limits: expected a joint_limits.yaml file or JointLimits, "
                                f"got {type(limits).__name__} {limits!r:.60}", field="limits")
    lim = limits
    if robot is None:
        if lim is None:
            raise InvalidInputError("robot: give a robot, or limits (a MoveIt joint_limits.yaml) "
                                    "for a kinematic one", field="robot")
        if not isinstance(lim, JointLimits):
            names = _csv_joint_names(waypoints) or _yaml_joint_names(lim)
            lim = read_joint_limits(lim, names)
        robot = kinematic(len(lim.names), velocity=lim.velocity, acceleration=lim.acceleration,
                          names=lim.names)
    elif lim is not None and not isinstance(lim, JointLimits):
        lim = read_joint_limits(lim, robot.joint_names)
    path: Path
    if isinstance(waypoints, Path):
        path = waypoints
    elif isinstance(waypoints, (str, os.PathLike)):
        path = JointSpline.from_csv(waypoints, robot=robot, knots=knots)
    else:
        path = JointSpline(waypoints, knots=knots)
    vel = robot.velocity_limits if lim is None else np.minimum(robot.velocity_limits, lim.velocity)
    acc = robot.acceleration_limits
    if lim is not None and lim.acceleration is not None:
        acc = lim.acceleration if acc is None else np.minimum(acc, lim.acceleration)
    acc_rows = None if acc is None else known_accelerations(acc * a_scale)
    pieces, _ = rest_pieces(path, ALPHA0_RTOL)
    # Assumption 1 relative to the motion's own size: a joint moving 1e-7 rad is a path
    problems = [Problem(robot, p, alpha0=ALPHA0_RTOL * _speed_scale(p),
                        joint_velocity_limits=vel * v_scale, joint_acceleration_limits=acc_rows)
                for p in pieces]
    if len(problems) == 1:
        if duration is None:
            return time_optimal(problems[0], eps=eps, options=options)
        ras = reach_avoid_set(problems[0], REST_TO_REST, eps=eps, options=options)
        return ras.trajectory([0.0, 0.0], duration=duration)
    return _retime_chain(problems, duration, eps, options)


def _retime_chain(problems: list[Problem], duration: float | None, eps: float,
                  options: IntegrationOptions | None) -> ChainTrajectory:
    """The pieces of a path split where it turns, rest to rest each: the fastest, or
    with ``duration`` each piece's share of it in proportion to its fastest duration
    (the pieces meet at rest, so each is retimed on its own)."""
    from .._util.validation import as_scalar

    chainset = chain(problems, REST_TO_REST, eps, options=options)
    fastest_chain = chainset.fastest([0.0, 0.0], options=options)
    if duration is None:
        return fastest_chain
    duration = as_scalar(duration, "duration", positive=True)
    share = fastest_chain.durations / fastest_chain.duration
    if not duration >= fastest_chain.duration:
        from ..errors import InfeasibleError

        raise InfeasibleError(
            f"duration: {duration:.9g} s is below the fastest {fastest_chain.duration:.9g} s "
            f"of the path's {len(problems)} pieces (it turns back {len(problems) - 1} "
            "time(s), at rest each time)")
    segments = tuple(ras.trajectory([0.0, 0.0], duration=float(duration * f))
                     for ras, f in zip(chainset.sets, share))
    return ChainTrajectory(segments, chainset)


#: Assumption 1's α0 in :func:`retime`, relative to the path's largest ‖q'‖
ALPHA0_RTOL = 1e-6


def _speed_scale(path: Path) -> float:
    """The largest ‖q'(s)‖ on a grid of the path (its joint-space speed per unit s)."""
    _, dq, _ = path.evaluate(np.linspace(0.0, 1.0, 257))
    return float(np.linalg.norm(dq, axis=1).max())




def _csv_joint_names(waypoints: object) -> list[str] | None:
    """The header of a waypoint CSV (joint names), or None."""
    if not isinstance(waypoints, (str, os.PathLike)) or str(waypoints).endswith(".npy"):
        return None
    try:
        with open(waypoints, encoding="utf-8-sig") as fh:
            first = fh.readline(1 << 16)
    except OSError:
        return None  # JointSpline.from_csv reports it
    cells = [c.strip() for c in first.split(",")]
    if not cells or any(not c for c in cells):
        return None
    try:
        [float(c) for c in cells]
    except ValueError:
        return cells
    return None


def _yaml_joint_names(path: str | os.PathLike[str]) -> list[str]:
    """The joints a joint_limits.yaml names, in its order."""
    import yaml

    from ..model.moveit import _read_text

    doc = yaml.safe_load(_read_text(path))
    table = doc.get("joint_limits") if isinstance(doc, dict) else None
    return [str(n) for n in table] if isinstance(table, dict) else []
