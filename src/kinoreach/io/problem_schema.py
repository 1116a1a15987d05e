"""The problem-file schema: one frozen dataclass per TOML section, each key with its
check, and the one converter from a parsed TOML table to a spec
(:mod:`kinoreach.io.problem_file` reads files with it and builds problems from specs)."""

from __future__ import annotations

import math
from collections.abc import Callable
from collections.abc import Set as AbstractSet
from dataclasses import MISSING, Field, asdict, dataclass, field, fields
from pathlib import Path as FsPath
from typing import Any, TypeVar

from .._util.validation import TOL_MAX
from ..errors import InvalidInputError
from ..model import catalog as robots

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


def _mass(ck: _Checker, value: Any, name: str) -> float | list[float]:
    """A mass > 0, or a range ``[m_lo, m_hi]`` with 0 <= m_lo < m_hi (kg)."""
    if not isinstance(value, list):
        return ck.number(value, name, positive=True)
    lo, hi = ck.vector(value, name, 2, nonnegative=True)
    if not lo < hi:
        raise ck.fail(name, f"expected [m_lo, m_hi] with m_lo < m_hi, got {value!r}")
    return [lo, hi]


@dataclass(frozen=True, kw_only=True)
class PayloadSpec:
    """``robot.payload``: a rigid payload fixed to a frame (kg, m, kg·m²); ``mass =
    [m_lo, m_hi]`` when only its range is known (``inertia`` then per kg, m²: every
    result holds for every mass in the range, :mod:`kinoreach.model.payload`)."""

    frame: str = _key(_str())
    mass: float | list[float] = _key(_mass)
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
    rtol: float = _key(_num(positive=True, hi=TOL_MAX), 1e-10)
    atol: float = _key(_num(positive=True, hi=TOL_MAX), 1e-10)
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
        from .results import file_sha256

        named = {"robot.urdf": self.robot.urdf, "path.waypoints_file": self.path.waypoints_file}
        return {k: file_sha256(self.base_dir / v) for k, v in named.items()
                if v is not None and (self.base_dir / v).is_file()}


_SECTION_CLASSES: dict[str, type] = {"robot": RobotSpec, "path": PathSpec, "limits": LimitsSpec,
                                     "target": TargetSpec, "solver": SolverSpec,
                                     "simulate": SimulateSpec, "trajectory": TrajectorySpec}
_REQUIRED_SECTIONS = {"robot", "path", "target"}


