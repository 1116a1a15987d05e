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
import math
import tomllib
from collections.abc import Callable
from collections.abc import Set as AbstractSet
from dataclasses import MISSING, Field, asdict, dataclass, field, fields
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from ..errors import InvalidInputError
from ..model import catalog as robots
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

if TYPE_CHECKING:  # flow loads SciPy's integrators: only build() needs them
    from ..flow.options import IntegrationOptions

#: largest problem file read (bytes): a hand-written problem is a few kB; the bound
#: stops ``solve /dev/zero`` or a mistaken multi-GB file from filling the memory
MAX_FILE_BYTES = 1 << 20
#: largest magnitude of any number in a file (N·m, rad, m, kg, J, m/s, s, Hz, ...):
#: far above any real arm, far below overflow when the path dynamics square and
#: divide torques (torque limits of 1e12 already take 15x longer, 1e300 never ends)
MAX_MAGNITUDE = 1e9
#: smallest solver.eps: the ε offset of Algorithm 2 must exceed what the integrator
#: resolves in ṡ, about rtol·ṡ + atol = 1e-10·(1..10) + 1e-10 ≈ 1e-9 at the default
#: tolerances; below it the offset trajectory is the boundary itself within the
#: integration error (eps = 1e-12 stalls the UR5 sweep: "no progress")
EPS_MIN = 1e-9
#: solver.n_scan range: below 64 the scan grid misses kinks; the tables cost about
#: 2 kB per point for the UR5 (n_scan = 1e6 took 2 GB), so 1e5 (50x the default)
#: keeps a run near 200 MB
N_SCAN_MIN, N_SCAN_MAX = 64, 100_000
#: longest closed-loop simulation (s): the integrator takes at least t_max / 0.02
#: steps, so the bound keeps a run that never reaches the target in bounded time
T_MAX_MAX = 600.0
#: most output samples (rate · t_max) of the closed loop: each sample is a row of
#: trajectory.csv (about 0.5 kB for six joints), so 2e5 rows stay near 100 MB
MAX_SAMPLES = 200_000

_SECTIONS = ("robot", "path", "limits", "target", "solver", "simulate", "trajectory")


class ProblemFileError(InvalidInputError):
    """A problem file is unreadable or breaks the schema; names file and field."""

    def __init__(self, source: str, field_name: str, message: str) -> None:
        self.source = source
        super().__init__(f"{source}: {field_name}: {message}", field=field_name)


# ------------------------------------------------------------------ value checks
class _Checker:
    """Type and range checks that raise a :class:`ProblemFileError` for one file."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, name: str, message: str) -> ProblemFileError:
        return ProblemFileError(self.source, name, message)

    def table(self, value: Any, name: str, allowed: set[str], required: AbstractSet[str] = frozenset()
              ) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(name, f"expected a table, got {_kind(value)}")
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(f"{name}.{unknown[0]}" if name else unknown[0],
                            f"unknown key (allowed: {', '.join(sorted(allowed))})")
        missing = sorted(required - set(value))
        if missing:
            raise self.fail(f"{name}.{missing[0]}" if name else missing[0], "missing")
        return value

    def number(self, value: Any, name: str, *, positive: bool = False,
               nonnegative: bool = False, lo: float | None = None, hi: float | None = None
               ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, f"expected a number, got {_kind(value)}")
        try:
            x = float(value)
        except OverflowError:  # a TOML integer beyond the float range
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(name, f"must be finite, got {value!r}")
        if abs(x) > MAX_MAGNITUDE:
            raise self.fail(name, f"magnitude must be <= {MAX_MAGNITUDE:g}, got {value!r}")
        if positive and x <= 0:
            raise self.fail(name, f"must be > 0, got {value!r}")
        if nonnegative and x < 0:
            raise self.fail(name, f"must be >= 0, got {value!r}")
        if lo is not None and x < lo or hi is not None and x > hi:
            bound = (f">= {lo}" if hi is None else f"<= {hi:g}" if lo is None
                     else f"in [{lo}, {hi}]")
            raise self.fail(name, f"must be {bound}, got {value!r}")
        return x

    def vector(self, value: Any, name: str, size: int | None = None, **kw: Any) -> list[float]:
        if not isinstance(value, list):
            raise self.fail(name, f"expected an array of numbers, got {_kind(value)}")
        if size is not None and len(value) != size:
            raise self.fail(name, f"expected {size} values, got {len(value)}")
        if not value:
            raise self.fail(name, "must not be empty")
        return [self.number(v, f"{name}[{k}]", **kw) for k, v in enumerate(value)]

    def matrix(self, value: Any, name: str, cols: int | None = None, min_rows: int = 1,
               **kw: Any) -> list[list[float]]:
        if not isinstance(value, list) or len(value) < min_rows:
            raise self.fail(name, f"expected an array of at least {min_rows} rows")
        rows = [self.vector(r, f"{name}[{k}]", cols, **kw) for k, r in enumerate(value)]
        width = len(rows[0])
        for k, r in enumerate(rows):
            if len(r) != width:
                raise self.fail(f"{name}[{k}]", f"expected {width} values, got {len(r)}")
        return rows

    def string(self, value: Any, name: str, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(value, str):
            raise self.fail(name, f"expected a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            raise self.fail(name, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    def boolean(self, value: Any, name: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(name, f"expected true or false, got {_kind(value)}")
        return value

    def integer(self, value: Any, name: str, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(name, f"expected an integer, got {_kind(value)}")
        if not lo <= value <= hi:
            raise self.fail(name, f"must be in [{lo}, {hi}], got {value}")
        return value


def _kind(value: Any) -> str:
    names = {dict: "a table", list: "an array", str: "a string", bool: "a boolean",
             int: "an integer", float: "a number"}
    return names.get(type(value), type(value).__name__)


# ------------------------------------------------------------- the schema, once
Check = Callable[[_Checker, Any, str], Any]


def _key(check: Check, default: Any = MISSING, *, kinds: tuple[str, ...] | None = None,
         fill: Any = None) -> Any:
    """A schema key: a dataclass field with its check.

    ``default`` MISSING makes the key required (for the ``kinds`` it belongs to, if
    given); ``fill`` is the value a key of the current kind takes when absent.
    """
    meta = {"check": check, "kinds": kinds, "fill": fill}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def _num(**kw: Any) -> Check:
    return lambda ck, v, name: ck.number(v, name, **kw)


def _vec(size: int | None = None, **kw: Any) -> Check:
    return lambda ck, v, name: ck.vector(v, name, size, **kw)


def _mat(cols: int | None = None, min_rows: int = 1, **kw: Any) -> Check:
    return lambda ck, v, name: ck.matrix(v, name, cols, min_rows=min_rows, **kw)


def _str(choices: tuple[str, ...] | None = None) -> Check:
    return lambda ck, v, name: ck.string(v, name, choices)


def _int(lo: int, hi: int) -> Check:
    return lambda ck, v, name: ck.integer(v, name, lo, hi)


def _bool() -> Check:
    return lambda ck, v, name: ck.boolean(v, name)


def _table(cls: type) -> Check:
    return lambda ck, v, name: _convert(ck, cls, v, name)


def _joint_velocity(ck: _Checker, value: Any, name: str) -> list[float] | str:
    if value in ("robot", "none"):
        return str(value)
    return ck.vector(value, name, positive=True)


def _gravity(ck: _Checker, value: Any, name: str) -> bool | list[float]:
    """``true`` / ``false`` (the model's gravity or none) or a vector [gx, gy, gz] (m/s²)."""
    if isinstance(value, bool):
        return value
    return ck.vector(value, name, 3)


def _lock(ck: _Checker, value: Any, name: str) -> dict[str, float]:
    """``robot.lock``: a table {joint_name = value, ...} of joints held fixed."""
    table = ck.table(value, name, set(value) if isinstance(value, dict) else set())
    if not table:
        raise ck.fail(name, "expected at least one joint = value")
    return {str(k): ck.number(v, f"{name}.{k}") for k, v in table.items()}


@dataclass(frozen=True, kw_only=True)
class TorqueLimitsSpec:
    """``robot.torque_limits``: constant joint torque bounds (N·m)."""

    min: list[float] = _key(_vec())
    max: list[float] = _key(_vec())


@dataclass(frozen=True, kw_only=True)
class TorqueSpeedSpec:
    """``robot.torque_speed``: a linear torque–speed curve per joint."""

    stall: list[float] = _key(_vec(positive=True))
    no_load_speed: list[float] = _key(_vec(positive=True))


@dataclass(frozen=True, kw_only=True)
class PayloadSpec:
    """``robot.payload``: a rigid payload fixed to a frame (kg, m, kg·m²)."""

    frame: str = _key(_str())
    mass: float = _key(_num(positive=True))
    com: list[float] | None = _key(_vec(3), None)  # absent: at the frame's origin
    inertia: list[list[float]] | None = _key(_mat(3, 3), None)

    def validate(self, ck: _Checker) -> None:
        if self.inertia is not None and len(self.inertia) != 3:
            raise ck.fail("robot.payload.inertia", f"expected 3 rows, got {len(self.inertia)}")


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """``[robot]``: a built-in / example-robot-data name or a URDF, and its limits."""

    name: str | None = _key(_str(), None)
    urdf: str | None = _key(_str(), None)
    gravity: bool | list[float] = _key(_gravity, True)
    lock: dict[str, float] | None = _key(_lock, None)
    payload: PayloadSpec | None = _key(_table(PayloadSpec), None)
    torque_limits: TorqueLimitsSpec | None = _key(_table(TorqueLimitsSpec), None)
    torque_speed: TorqueSpeedSpec | None = _key(_table(TorqueSpeedSpec), None)
    lengths: list[float] | None = _key(_vec(2, positive=True), None)
    masses: list[float] | None = _key(_vec(2, positive=True), None)

    def validate(self, ck: _Checker) -> None:
        if (self.name is None) == (self.urdf is None):
            raise ck.fail("robot.name", "give exactly one of robot.name or robot.urdf")
        if self.name is not None and self.name not in robots.available():
            raise ck.fail("robot.name", f"unknown robot {self.name!r}; known (kinoreach "
                                        f"robots): {', '.join(robots.available())}")
        for key in ("lengths", "masses"):
            if getattr(self, key) is not None and self.name != "planar2r":
                raise ck.fail(f"robot.{key}", "only for robot.name = 'planar2r'")


_PATH_KINDS = ("line", "spline", "arc")


@dataclass(frozen=True, kw_only=True)
class PathSpec:
    """``[path]``: a joint line, a joint spline or a planar 2R arc."""

    kind: str = _key(_str(_PATH_KINDS))
    start: list[float] | None = _key(_vec(), kinds=("line",))
    end: list[float] | None = _key(_vec(), kinds=("line",))
    waypoints: list[list[float]] | None = _key(_mat(min_rows=2), None, kinds=("spline",))
    waypoints_file: str | None = _key(_str(), None, kinds=("spline",))
    knots: str | None = _key(_str(("uniform", "chord", "centripetal")), None, kinds=("spline",))
    s: list[float] | None = _key(_vec(lo=0.0, hi=1.0), None, kinds=("spline",))
    center: list[float] | None = _key(_vec(2), kinds=("arc",))
    radius: float | None = _key(_num(positive=True), kinds=("arc",))
    theta_start: float | None = _key(_num(), kinds=("arc",))
    theta_end: float | None = _key(_num(), kinds=("arc",))
    elbow: int | None = _key(_int(-1, 1), None, kinds=("arc",), fill=1)

    def validate(self, ck: _Checker) -> None:
        if self.kind == "spline" and (self.waypoints is None) == (self.waypoints_file is None):
            raise ck.fail("path.waypoints", "give exactly one of path.waypoints or "
                                            "path.waypoints_file")
        if self.knots is not None and self.s is not None:
            raise ck.fail("path.knots", "give the knots once: path.knots or path.s")
        if self.s is not None and self.waypoints is not None and len(self.s) != len(self.waypoints):
            raise ck.fail("path.s", f"expected {len(self.waypoints)} values (one per waypoint), "
                                    f"got {len(self.s)}")
        if self.elbow == 0:
            raise ck.fail("path.elbow", "must be +1 or -1")


@dataclass(frozen=True, kw_only=True)
class EeSpeedSpec:
    """``limits.ee_speed``: linear speed of a frame (m/s)."""

    frame: str = _key(_str())
    max: float = _key(_num(positive=True))


@dataclass(frozen=True, kw_only=True)
class LimitsSpec:
    """``[limits]``: optional extra state limits."""

    joint_velocity: list[float] | str | None = _key(_joint_velocity, None)
    joint_acceleration: list[float] | None = _key(_vec(positive=True), None)  # |q̈_i| ≤ a_i
    kinetic_energy: float | None = _key(_num(positive=True), None)
    ee_speed: EeSpeedSpec | None = _key(_table(EeSpeedSpec), None)
    velocity_curve: list[list[float]] | None = _key(_mat(2, 2, nonnegative=True), None)
    lower_curve: list[list[float]] | None = _key(_mat(2, 2, nonnegative=True), None)


@dataclass(frozen=True, kw_only=True)
class TargetSpec:
    """``[target]``: X_T = {s} × [sd_min, sd_max] (eq. (16))."""

    s: float = _key(_num(lo=0.0, hi=1.0))
    sd_min: float = _key(_num(nonnegative=True))
    sd_max: float = _key(_num(nonnegative=True))

    def validate(self, ck: _Checker) -> None:
        if self.s <= 0.0:
            raise ck.fail("target.s", "must be > 0 (the target is where the path ends up)")
        if self.sd_min > self.sd_max:
            raise ck.fail("target.sd_min", f"{self.sd_min} is greater than target.sd_max "
                                           f"{self.sd_max}")


@dataclass(frozen=True, kw_only=True)
class SolverSpec:
    """``[solver]``: the ε of Algorithm 2, integrator tolerances, scan density."""

    eps: float = _key(_num(positive=True), 0.01)
    rtol: float = _key(_num(positive=True), 1e-10)
    atol: float = _key(_num(positive=True), 1e-10)
    n_scan: int = _key(_int(N_SCAN_MIN, N_SCAN_MAX), 2000)

    def validate(self, ck: _Checker) -> None:
        if self.eps < EPS_MIN:
            raise ck.fail("solver.eps", f"must be >= {EPS_MIN:g} (the integrator cannot resolve "
                                        f"a smaller offset from the boundary), got {self.eps!r}")


@dataclass(frozen=True, kw_only=True)
class SimulateSpec:
    """``[simulate]``: the closed-loop run from ``x0`` (none without ``x0``)."""

    x0: list[float] | None = _key(_vec(2), None)
    rate: float = _key(_num(positive=True), 1000.0)
    t_max: float = _key(_num(positive=True, hi=T_MAX_MAX), 60.0)

    def validate(self, ck: _Checker) -> None:
        if self.x0 is not None and self.x0[1] < 0:
            raise ck.fail("simulate.x0", f"sd0 = {self.x0[1]} must be >= 0")
        samples = self.rate * self.t_max
        if samples > MAX_SAMPLES:
            raise ck.fail("simulate.rate", f"rate * t_max = {self.rate:g} * {self.t_max:g} = "
                                           f"{samples:.3g} output samples exceeds the bound "
                                           f"{MAX_SAMPLES}; lower simulate.rate or simulate.t_max")


#: the kinds of ``[trajectory]``: the Theorem 1 closed loop, the fastest trajectory
#: through the set, one of a given duration
TRAJECTORY_KINDS = ("theorem1", "fastest", "duration")


@dataclass(frozen=True, kw_only=True)
class TrajectorySpec:
    """``[trajectory]``: the trajectory a run writes (trajectory.csv, the ROS
    JointTrajectory files, the time histories); absent: ``kind`` is None."""

    kind: str | None = _key(_str(TRAJECTORY_KINDS), None)
    duration: float | None = _key(_num(positive=True, hi=T_MAX_MAX), None)
    x0: list[float] | None = _key(_vec(2), None)
    dt: float | None = _key(_num(positive=True), None)

    def validate(self, ck: _Checker) -> None:
        if self.kind is None and any(v is not None for v in (self.duration, self.x0, self.dt)):
            raise ck.fail("trajectory.kind", "missing (the [trajectory] section needs a kind: "
                                             + ", ".join(map(repr, TRAJECTORY_KINDS)) + ")")
        if self.kind == "duration" and self.duration is None:
            raise ck.fail("trajectory.duration", "missing (required for kind = 'duration')")
        if self.duration is not None and self.kind != "duration":
            raise ck.fail("trajectory.duration", f"only for kind = 'duration', got kind = "
                                                 f"{self.kind!r}")
        if self.x0 is not None and self.x0[1] < 0:
            raise ck.fail("trajectory.x0", f"sd0 = {self.x0[1]} must be >= 0")


_S = TypeVar("_S")


def _convert(ck: _Checker, cls: type[_S], value: Any, name: str) -> _S:
    """The one converter: a TOML table to the dataclass ``cls``, every key checked.

    The allowed keys are the fields of ``cls`` (for :class:`PathSpec`, those of the
    table's ``kind``); a field without default is required.
    """
    all_fields: tuple[Field[Any], ...] = fields(cls)  # type: ignore[arg-type]
    kind = None
    if any(f.metadata["kinds"] for f in all_fields):
        ck.table(value, name, {f.name for f in all_fields}, {"kind"})
        kind = ck.string(value["kind"], f"{name}.kind", _PATH_KINDS)
    own = [f for f in all_fields if f.metadata["kinds"] is None or kind in f.metadata["kinds"]]
    required = {f.name for f in own if f.default is MISSING and f.default_factory is MISSING}
    table = ck.table(value, name, {f.name for f in own}, required)
    kw: dict[str, Any] = {}
    for f in own:
        if f.name in table:
            kw[f.name] = f.metadata["check"](ck, table[f.name], f"{name}.{f.name}")
        elif f.metadata["fill"] is not None:
            kw[f.name] = f.metadata["fill"]
    for f in all_fields:  # keys of other kinds: absent
        if f not in own:
            kw[f.name] = None
    spec = cls(**kw)
    if hasattr(spec, "validate"):
        spec.validate(ck)
    return spec


def _echo(value: Any) -> Any:
    """A spec as plain JSON-ready data, absent (None) keys left out."""
    if isinstance(value, dict):
        return {k: _echo(v) for k, v in value.items() if v is not None}
    return value


@dataclass(frozen=True, kw_only=True)
class ProblemSpec:
    """A validated problem file: plain data, echoed into result.json."""

    source: str
    base_dir: FsPath
    robot: RobotSpec
    path: PathSpec
    limits: LimitsSpec
    target: TargetSpec
    solver: SolverSpec
    simulate: SimulateSpec
    trajectory: TrajectorySpec

    def echo(self) -> dict[str, Any]:
        """The file's content as understood (JSON-ready, defaults filled in)."""
        return {name: _echo(asdict(getattr(self, name))) for name in _SECTIONS}

    def file_hashes(self) -> dict[str, str]:
        """SHA-256 of the files the problem names (``robot.urdf``,
        ``path.waypoints_file``), keyed by field: result.json records them."""
        from .export import file_sha256

        named = {"robot.urdf": self.robot.urdf, "path.waypoints_file": self.path.waypoints_file}
        return {k: file_sha256(self.base_dir / v) for k, v in named.items()
                if v is not None and (self.base_dir / v).is_file()}


_SECTION_CLASSES: dict[str, type] = {"robot": RobotSpec, "path": PathSpec, "limits": LimitsSpec,
                                     "target": TargetSpec, "solver": SolverSpec,
                                     "simulate": SimulateSpec, "trajectory": TrajectorySpec}
_REQUIRED_SECTIONS = {"robot", "path", "target"}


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
        data = tomllib.loads(text.decode("utf-8"))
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
            pl.frame, pl.mass, com=pl.com or (0.0, 0.0, 0.0), inertia=pl.inertia))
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
        joint_acceleration_limits=lim.joint_acceleration, extra_limits=extra))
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
        return robots.load(r.name, gravity=r.gravity, torque_limits=limits,
                           velocity_limits=velocity)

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
            raise ck.fail(name, f"has {len(values)} {what} but {who} has {nv} joints")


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
