"""Problem files: a TOML schema a user can write by hand, validated field by field.

Nothing in a file is evaluated as Python: every value is a TOML number, string,
boolean, array or table, checked against the schema below, and every error names
the file and the dotted field (``path.start``) that is wrong.

The schema is written once, as the frozen dataclasses of this module: one class per
TOML section (:class:`RobotSpec`, :class:`PathSpec`, :class:`LimitsSpec`,
:class:`TargetSpec`, :class:`SolverSpec`, :class:`SimulateSpec`,
:class:`TrajectorySpec`), whose fields are
the allowed keys and whose field metadata holds each key's check. One converter
(:func:`parse_problem`) turns a parsed TOML document into a :class:`ProblemSpec`,
validating every field once; :func:`build` turns a spec into library objects and
maps the library's :attr:`InvalidInputError.field` back to the file field.

Schema (``?`` = optional)::

    [robot]      name = "ur5" | urdf = "arm.urdf" (relative to the file)
                 gravity? = true
                 torque_limits? = { min = [...], max = [...] }
                 torque_speed? = { stall = [...], no_load_speed = [...] }
                 lengths?, masses?   (planar2r only)
    [path]       kind = "line" | "spline" | "arc"
                 line:   start = [...], end = [...]
                 spline: waypoints = [[...], ...], s? = [...]
                 arc:    center = [x, y], radius, theta_start, theta_end, elbow? = 1
    [limits]?    joint_velocity? = [...] | "robot", kinetic_energy? = E,
                 ee_speed? = { frame = "tool0", max = v },
                 velocity_curve? = [[s, sd], ...], lower_curve? = [[s, sd], ...]
    [target]     s, sd_min, sd_max
    [solver]?    eps? = 0.01, rtol? = 1e-10, atol? = 1e-10, n_scan? = 2000
    [simulate]?  x0? = [s, sd], rate? = 1000 (Hz), t_max? = 60 (s)
    [trajectory]? kind = "theorem1" | "fastest" | "duration"
                 duration = T (s; kind "duration" only, required there)
                 x0? = [s, sd] (default: simulate.x0, else rest at s = 0)
                 dt? = 1 / simulate.rate (s, the sampling of the exports)

Without ``[trajectory]``, a file with ``simulate.x0`` means kind ``"theorem1"``:
the closed loop of Theorem 1 from simulate.x0 (the behaviour of files written
before the section existed). Kinds ``"fastest"`` and ``"duration"`` run no closed
loop; they take their defaults from ``[simulate]``.

Input bounds (refused with the field named): a file of at most
:data:`MAX_FILE_BYTES`; every number of magnitude at most :data:`MAX_MAGNITUDE`;
``solver.eps >=`` :data:`EPS_MIN`; ``solver.n_scan`` in [:data:`N_SCAN_MIN`,
:data:`N_SCAN_MAX`]; ``simulate.t_max <=`` :data:`T_MAX_MAX`; at most
:data:`MAX_SAMPLES` output samples (``rate * t_max``; for ``[trajectory]``,
``duration / dt``, checked once the duration is known); ``trajectory.duration <=``
:data:`T_MAX_MAX`.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from ..errors import InvalidInputError
from ..model import catalog as robots
from ..model.derived import joint_count_hint
from ..model.limits import (
    EndEffectorSpeedLimit,
    KineticEnergyLimit,
    StateLimit,
    TorqueSpeedCurve,
    VelocityCurve,
)
from ..model.path import JointLine, JointSpline, Path, PlanarArc
from ..model.robot import Robot
from ..xset.problem import Problem
from ..xset.target import Target
from .problem_schema import (
    _REQUIRED_SECTIONS,
    _SECTION_CLASSES,
    _SECTIONS,
    EPS_MIN,
    MAX_FILE_BYTES,
    MAX_MAGNITUDE,
    MAX_SAMPLES,
    N_SCAN_MAX,
    N_SCAN_MIN,
    T_MAX_MAX,
    EeSpeedSpec,
    LimitsSpec,
    PathSpec,
    PayloadSpec,
    ProblemFileError,
    ProblemSpec,
    RobotSpec,
    SimulateSpec,
    SolverSpec,
    TargetSpec,
    TorqueLimitsSpec,
    TorqueSpeedSpec,
    TrajectorySpec,
    _Checker,
    _convert,
)

if TYPE_CHECKING:  # flow loads SciPy's integrators: only build() needs them
    from ..flow.options import IntegrationOptions

__all__ = [
    "EPS_MIN", "MAX_FILE_BYTES", "MAX_MAGNITUDE", "MAX_SAMPLES", "N_SCAN_MAX", "N_SCAN_MIN",
    "T_MAX_MAX", "BuiltProblem", "EeSpeedSpec", "LimitsSpec", "PathSpec", "PayloadSpec",
    "ProblemFileError", "ProblemSpec", "RobotSpec", "SimulateSpec", "SolverSpec", "TargetSpec",
    "TorqueLimitsSpec", "TorqueSpeedSpec", "TrajectoryPlan", "TrajectorySpec", "build",
    "load_problem_file", "parse_problem", "trajectory_plan",
]


def load_problem_file(path: str | FsPath) -> ProblemSpec:
    """Read and validate a problem file (see the module docstring for the schema)."""
    path = FsPath(path)
    source = str(path)
    try:
        with open(path, "rb") as fh:
            text = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ProblemFileError(source, "file", f"cannot read: {exc.strerror or exc}") from exc
    if len(text) > MAX_FILE_BYTES:
        raise ProblemFileError(source, "file", f"larger than {MAX_FILE_BYTES} bytes (1 MiB); "
                                               "not a problem file")
    try:
        # "utf-8-sig": a byte-order mark, which some Windows editors write, is not TOML
        data = tomllib.loads(text.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise ProblemFileError(source, "file", "not UTF-8 text") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(source, "file", f"invalid TOML: {exc}") from exc
    except RecursionError as exc:
        raise ProblemFileError(source, "file", "arrays or tables nested too deeply for the "
                                               "TOML parser") from exc
    return parse_problem(data, source=source, base_dir=path.parent)


def parse_problem(data: dict[str, Any], source: str = "<problem>",
                  base_dir: FsPath | None = None) -> ProblemSpec:
    """Validate an already-parsed TOML document (the one converter to a spec)."""
    ck = _Checker(source)
    ck.table(data, "", set(_SECTIONS), _REQUIRED_SECTIONS)
    sections: dict[str, Any] = {name: _convert(ck, cls, data.get(name, {}), name)
                for name, cls in _SECTION_CLASSES.items()}
    spec = ProblemSpec(source=source, base_dir=base_dir or FsPath("."), **sections)
    s_target = spec.target.s
    for name, x0 in (("simulate.x0", spec.simulate.x0), ("trajectory.x0", spec.trajectory.x0)):
        if x0 is not None and not 0 <= x0[0] < s_target:  # the cross-section checks
            raise ck.fail(name, f"s0 = {x0[0]} must be in [0, target.s = {s_target})")
    return spec


# ------------------------------------------------------------------- spec → objects
@dataclass(frozen=True, kw_only=True)
class BuiltProblem:
    """What :func:`build` makes of a spec."""

    problem: Problem
    target: Target
    eps: float
    #: ``solver.rtol``, ``solver.atol``
    tolerances: tuple[float, float]
    n_scan: int
    x0: list[float] | None
    rate: float
    t_max: float
    trajectory: TrajectoryPlan | None

    @property
    def options(self) -> IntegrationOptions:
        """The solver tolerances as :class:`~kinoreach.flow.options.IntegrationOptions` (made on
        use: the flow module loads SciPy's integrators, which ``check`` never needs)."""
        from ..flow.options import IntegrationOptions

        return IntegrationOptions(rtol=self.tolerances[0], atol=self.tolerances[1])


@dataclass(frozen=True, kw_only=True)
class TrajectoryPlan:
    """The trajectory a run computes, with the defaults of the module docstring
    resolved: ``kind`` and ``duration`` from ``[trajectory]`` (``"theorem1"`` when only
    ``simulate.x0`` is given), ``x0`` and ``dt`` with the file field each came from
    (``x0_field``: ``"trajectory.x0"`` or ``"simulate.x0"``; ``x0_default`` when no
    file gave one and x0 is rest at s = 0), so errors name the field to change."""

    kind: str
    x0: list[float]
    x0_field: str
    x0_default: bool
    dt: float
    dt_field: str
    duration: float | None = None


def trajectory_plan(spec: ProblemSpec) -> TrajectoryPlan | None:
    """What ``[trajectory]`` and ``[simulate]`` ask for; None for no trajectory."""
    tr, sm = spec.trajectory, spec.simulate
    kind = tr.kind if tr.kind is not None else "theorem1" if sm.x0 is not None else None
    if kind is None:
        return None
    if tr.x0 is not None:
        x0, x0_field = tr.x0, "trajectory.x0"
    elif sm.x0 is not None:
        x0, x0_field = sm.x0, "simulate.x0"
    else:
        x0, x0_field = [0.0, 0.0], "trajectory.x0"
    dt, dt_field = (tr.dt, "trajectory.dt") if tr.dt is not None else (1.0 / sm.rate,
                                                                        "simulate.rate")
    return TrajectoryPlan(kind=kind, x0=list(x0), x0_field=x0_field,
                          x0_default=tr.x0 is None and sm.x0 is None, dt=dt, dt_field=dt_field,
                          duration=tr.duration)


_T = TypeVar("_T")


def _library(ck: _Checker, where: str, fn: Callable[[], _T],
             rename: tuple[str, str] | None = None, note: Callable[[], str] = str) -> _T:
    """Run library code; its :class:`InvalidInputError` is re-raised naming the file
    field: ``exc.field`` when it is a dotted file field, else prefixed with the section
    of ``where``; ``where`` itself when the library gave no field. ``rename`` maps a
    field prefix (the library names both curves ``limits.velocity_curve``)."""
    try:
        return fn()
    except ProblemFileError:
        raise
    except InvalidInputError as exc:
        message, name = str(exc), where
        if exc.field is not None:
            if message.startswith(f"{exc.field}: "):
                message = message[len(exc.field) + 2:]
            head = exc.field.split(".")[0].split("[")[0]
            name = exc.field if head in _SECTIONS else f"{where.split('.')[0]}.{exc.field}"
        if rename is not None and (name == rename[0] or name.startswith(rename[0] + ".")):
            name = rename[1] + name[len(rename[0]):]
        extra = note()
        raise ck.fail(name, f"{message} ({extra})" if extra else message) from exc


def _one_line(text: str) -> str:
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


def build(spec: ProblemSpec) -> BuiltProblem:
    """Turn a validated spec into a :class:`~kinoreach.Problem` and a target."""
    ck = _Checker(spec.source)
    r = spec.robot
    robot, limits_given = _build_robot(ck, spec)
    if r.lock is not None:
        lock = r.lock
        robot = _library(ck, "robot.lock", lambda: robot.lock(lock))
    if r.payload is not None:
        pl = r.payload
        robot = _library(ck, "robot.payload", lambda: robot.with_payload(
            pl.frame, (pl.mass[0], pl.mass[1]) if isinstance(pl.mass, list) else pl.mass,
            com=pl.com or (0.0, 0.0, 0.0), inertia=pl.inertia))
    _check_joint_counts(ck, spec, robot, limits_given)
    if r.torque_limits is not None and not limits_given:  # the joints left after robot.lock
        tl = r.torque_limits
        robot = _library(ck, "robot.torque_limits", lambda: dataclasses.replace(
            robot, torque_limits=(np.asarray(tl.min), np.asarray(tl.max))))
    ts = r.torque_speed
    torque = None if ts is None else _library(
        ck, "robot.torque_speed", lambda: TorqueSpeedCurve(ts.stall, ts.no_load_speed))
    path = _build_path(ck, spec.path, robot, spec.base_dir)
    lim = spec.limits
    extra: list[StateLimit] = []
    if lim.kinetic_energy is not None:
        extra.append(KineticEnergyLimit(lim.kinetic_energy))
    if lim.ee_speed is not None:
        ee = lim.ee_speed
        extra.append(EndEffectorSpeedLimit(ee.frame, ee.max))
    if lim.velocity_curve is not None:
        vc = lim.velocity_curve
        extra.append(_library(ck, "limits.velocity_curve", lambda: VelocityCurve(vc)))
    if lim.lower_curve is not None:
        lc = lim.lower_curve
        extra.append(_library(ck, "limits.lower_curve", lambda: VelocityCurve(lc, side="lower"),
                              rename=("limits.velocity_curve", "limits.lower_curve")))
    jv = _joint_velocity_limits(lim.joint_velocity, robot)
    problem = _library(ck, "path", lambda: Problem(
        robot, path, torque_limits=torque, joint_velocity_limits=jv,
        joint_acceleration_limits="robot" if lim.joint_acceleration is None
        else lim.joint_acceleration, extra_limits=extra))
    tg = spec.target
    target = _library(ck, "target", lambda: Target(tg.s, tg.sd_min, tg.sd_max))
    sv, sm = spec.solver, spec.simulate
    return BuiltProblem(problem=problem, target=target, eps=sv.eps,
                        tolerances=(sv.rtol, sv.atol),
                        n_scan=sv.n_scan, x0=sm.x0, rate=sm.rate, t_max=sm.t_max,
                        trajectory=trajectory_plan(spec))


def _joint_velocity_limits(value: list[float] | str | None, robot: Robot
                           ) -> list[float] | str | None:
    """``limits.joint_velocity``: absent means the robot's own (URDF) limits where it
    has finite ones, ``"none"`` none, else the given values."""
    if value == "none":
        return None
    if value is None:
        return "robot" if bool(np.isfinite(robot.velocity_limits).any()) else None
    return value


def _build_robot(ck: _Checker, spec: ProblemSpec) -> tuple[Robot, bool]:
    """The robot as loaded, before ``robot.lock`` and ``robot.payload``, and whether it
    took ``robot.torque_limits`` already.

    ``robot.torque_limits`` lists all of the robot's joints or, with ``robot.lock``,
    the joints left after it (as every other per-joint array of the file does); those
    are applied after the lock. A robot whose URDF has no effort limits needs them at
    load, so for it they must list all joints."""
    r = spec.robot
    tl = None if r.torque_limits is None else (r.torque_limits.min, r.torque_limits.max)

    def load(limits: tuple[list[float], list[float]] | None) -> Robot:
        try:
            return load_with(limits, None)
        except InvalidInputError as exc:
            # a URDF velocity="0": the file's limits.joint_velocity replaces the
            # robot's limits (list) or says there are none ("none")
            if exc.field != "robot.velocity_limits" or spec.limits.joint_velocity is None:
                raise
            return load_with(limits, np.inf)

    def load_with(limits: tuple[list[float], list[float]] | None,
                  velocity: float | None) -> Robot:
        if r.urdf is not None:
            urdf = spec.base_dir / r.urdf
            return Robot.from_urdf(urdf, torque_limits=limits, velocity_limits=velocity,
                                   gravity=r.gravity)
        assert r.name is not None
        if r.name == "planar2r":
            kw: dict[str, Any] = {"gravity": r.gravity}
            if r.lengths is not None:
                kw["lengths"] = r.lengths
            if r.masses is not None:
                kw["masses"] = r.masses
            return robots.planar2r(**kw)
        # a file that locks joints itself manages them: the full model (an arm with a
        # gripper otherwise loads as the arm, its gripper locked)
        return robots.load(r.name, gravity=r.gravity, torque_limits=limits,
                           velocity_limits=velocity, full=r.lock is not None)

    where = "robot.urdf" if r.urdf is not None else "robot" if r.name == "planar2r" \
        else "robot.name"
    # the file gives velocity limits in limits.joint_velocity, not in [robot]
    vel = ("robot.velocity_limits", "limits.joint_velocity")
    if tl is None or r.name == "planar2r":
        return _library(ck, where, lambda: load(None), rename=vel), False
    if r.lock is not None:
        try:
            own = load(None)
        except InvalidInputError:  # no effort limits in the URDF: they are needed now
            own = None
        if own is not None and len(tl[0]) != own.nv:
            return own, False  # limits for the joints left after the lock
    return _library(ck, where, lambda: load(tl), rename=vel), True


def _check_joint_counts(ck: _Checker, spec: ProblemSpec, robot: Robot, loaded_limits: bool
                        ) -> None:
    """Every per-joint array of the file against the robot's joint count (once); the
    torque limits only if they are applied to this robot (``loaded_limits``: the robot
    took them at load, before robot.lock, and checked them against all its joints)."""
    nv, who = robot.nv, robot.name
    r, p, lim = spec.robot, spec.path, spec.limits
    tl = None if loaded_limits else r.torque_limits
    arrays: list[tuple[str, Any, str]] = [
        ("robot.torque_limits.min", tl and tl.min, "values"),
        ("robot.torque_limits.max", tl and tl.max, "values"),
        ("robot.torque_speed.stall", r.torque_speed and r.torque_speed.stall, "values"),
        ("robot.torque_speed.no_load_speed", r.torque_speed and r.torque_speed.no_load_speed,
         "values"),
        ("path.start", p.start, "values"),
        ("path.end", p.end, "values"),
        ("path.waypoints", p.waypoints and p.waypoints[0], "values per row"),
        ("limits.joint_velocity", lim.joint_velocity if isinstance(lim.joint_velocity, list)
         else None, "values"),
        ("limits.joint_acceleration", lim.joint_acceleration, "values")]
    for name, values, what in arrays:
        if values is not None and len(values) != nv:
            raise ck.fail(name, f"has {len(values)} {what} but {who} has {nv} joints"
                                + joint_count_hint(robot, len(values)))


def _build_path(ck: _Checker, p: PathSpec, robot: Robot, spec_dir: FsPath) -> Path:
    # the schema made each kind's keys present (PathSpec: kinds=...); None is absent
    if p.kind == "line":
        start, end = p.start, p.end
        assert start is not None and end is not None
        return _library(ck, "path", lambda: JointLine(start, end))
    if p.kind == "spline":
        knots = p.knots or "uniform"
        if p.waypoints_file is not None:
            wfile = spec_dir / p.waypoints_file
            return _library(ck, "path.waypoints_file",
                            lambda: JointSpline.from_csv(wfile, robot=robot, knots=knots))
        wp, s = p.waypoints, p.s
        assert wp is not None
        if s is not None:
            return _library(ck, "path", lambda: JointSpline(wp, s=s))
        return _library(ck, "path", lambda: JointSpline(wp, knots=knots))
    if robot.nv != 2 or robot.name != "planar2r":
        raise ck.fail("path.kind", "'arc' is for the planar 2R arm (robot.name = 'planar2r')")
    center, radius, t0, t1, elbow = p.center, p.radius, p.theta_start, p.theta_end, p.elbow
    assert center is not None and radius is not None and elbow is not None
    assert t0 is not None and t1 is not None
    lengths = [robot.model.jointPlacements[2].translation[0],
               robot.model.frames[robot.model.getFrameId("tip")].placement.translation[0]]
    return _library(ck, "path", lambda: PlanarArc(lengths, center, radius, t0, t1, elbow))
