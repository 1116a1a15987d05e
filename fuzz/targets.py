"""The fuzz targets as plain functions: bytes in, the library call, the result checked.

Kept free of atheris so that ``tests/test_fuzz_regressions.py`` replays a saved
reproducer through exactly the code the fuzzer ran. Each ``run_<target>(data)``
either returns (the input was accepted and the result is free of NaN), raises a
:class:`kinoreach.errors.KinoreachError` (the documented refusal), or raises
anything else: the finding. A result holding NaN raises :class:`NaNResult`.

The inputs are written to a file in a fresh temporary directory, because the
readers under test take file names; that directory also holds the small valid
URDF (``arm.urdf``) and waypoint CSV (``wp.csv``) a problem file may name.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

#: the valid 2-link arm every URDF input starts from (also fuzz/corpus/urdf/arm.urdf)
ARM_URDF = """<robot name="arm">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.4 0 0" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="30" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="12" velocity="3"/></joint>
</robot>
"""

#: the waypoints a problem file may name as path.waypoints_file = "wp.csv" (planar2r)
WP_CSV = "joint1,joint2\n0.0,0.1\n0.3,0.5\n0.6,0.7\n0.9,1.2\n"

#: robot names a structured problem input keeps; any other is replaced by the first
#: (every input then loads one of two cheap robots, and the other tables get the time)
FIXED_ROBOTS = ("planar2r", "ur5")

#: path parameters the results are probed at
PROBE_S = np.linspace(0.0, 1.0, 7)


class NaNResult(Exception):
    """An accepted input whose result holds NaN: a silent wrong answer."""

    def __init__(self, what: str, values: list[float]) -> None:
        super().__init__(f"{what} holds NaN: {values}")
        self.what = what


def check_no_nan(what: str, value: Any) -> None:
    """Raise :class:`NaNResult` if the array ``value`` holds a NaN (inf is allowed:
    an unbounded limit is a value of the library)."""
    arr = np.asarray(value, dtype=float)
    if np.isnan(arr).any():
        raise NaNResult(what, arr.ravel()[:8].tolist())


_WORKDIR: list[tempfile.TemporaryDirectory[str]] = []


@contextmanager
def workdir() -> Iterator[Path]:
    """The directory inputs are written to, with the files a problem file may name;
    made once per process (a directory per input would cost more than the reader),
    the named files rewritten per input in case an input's call changed them."""
    if not _WORKDIR:  # in memory where there is one: a disk file per input is the bottleneck
        # libFuzzer leaves by _exit, so no finalizer removes this directory: run_all.sh
        # names one in $KINOREACH_FUZZ_WORKDIR and removes it itself
        shm = "/dev/shm" if os.access("/dev/shm", os.W_OK) else None
        base = os.environ.get("KINOREACH_FUZZ_WORKDIR") or shm
        _WORKDIR.append(tempfile.TemporaryDirectory(prefix="kinoreach-fuzz-", dir=base))
    path = Path(_WORKDIR[0].name)
    (path / "arm.urdf").write_text(ARM_URDF)
    (path / "wp.csv").write_text(WP_CSV)
    yield path


# ---------------------------------------------------------------- problem files
def _probe_problem(built: Any) -> None:
    """The built problem, evaluated without solving: path dynamics and C_u², C_l²
    at a few s. Any NaN there is a silent wrong answer of the reader or builder."""
    problem = built.problem
    for k, part in enumerate(problem.path_dynamics(PROBE_S)):
        check_no_nan(f"problem.path_dynamics(s)[{k}]", part)
    for side in ("upper", "lower"):
        check_no_nan(f"problem.boundary_sq({side!r}, s)", problem.boundary_sq(side, PROBE_S))
    check_no_nan("target", [built.target.s, built.target.sd_min, built.target.sd_max])


def fix_robot(data: Any) -> Any:
    """Keep a parsed problem on a cheap robot: ``robot.name`` one of
    :data:`FIXED_ROBOTS` (else the first), ``robot.urdf`` only ``"arm.urdf"``,
    ``path.waypoints_file`` only ``"wp.csv"`` (the files of :func:`workdir`)."""
    if not isinstance(data, dict):
        return data
    robot = data.get("robot")
    if isinstance(robot, dict):
        if "name" in robot and robot["name"] not in FIXED_ROBOTS:
            robot["name"] = FIXED_ROBOTS[0]
        if "urdf" in robot and robot["urdf"] != "arm.urdf":
            robot["urdf"] = "arm.urdf"
    path = data.get("path")
    if isinstance(path, dict) and "waypoints_file" in path and path["waypoints_file"] != "wp.csv":
        path["waypoints_file"] = "wp.csv"
    return data


def run_problem(data: bytes) -> None:
    """Structured problem files: TOML text, parsed, the robot fixed (:func:`fix_robot`),
    then validated (:func:`parse_problem`) and built (:func:`build`), not solved.
    Text that is not TOML is the raw target's business: it returns here."""
    import tomllib

    from kinoreach.io.problem_file import build, parse_problem

    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return  # load_problem_file maps these (the raw target covers it)
    with workdir() as d:
        spec = parse_problem(fix_robot(doc), source="fuzz.toml", base_dir=d)
        _probe_problem(build(spec))


def run_problem_bytes(data: bytes) -> None:
    """Raw problem files: the bytes as a file, through :func:`load_problem_file` and
    :func:`build` (any robot name, any file name the bytes spell)."""
    from kinoreach.io.problem_file import build, load_problem_file

    with workdir() as d:
        f = d / "problem.toml"
        f.write_bytes(data)
        _probe_problem(build(load_problem_file(f)))


# ---------------------------------------------------------------- waypoint files
def _probe_spline(spline: Any) -> None:
    check_no_nan("spline.knots", spline.knots)
    for name, part in zip(("q", "dq", "ddq"), spline.evaluate(PROBE_S)):
        check_no_nan(f"spline.{name}(s)", part)


def spline_calls(data: bytes) -> list[tuple[str, Callable[[Any], Any]]]:
    """The readings of one waypoint input: ``.npy`` bytes (by their magic) through
    :meth:`JointSpline.from_array`, anything else as CSV through
    :meth:`JointSpline.from_csv`; without a robot under each knot rule, and for the
    planar 2R arm (uniform knots, the columns checked against its joints)."""
    from kinoreach.model.path import KNOT_RULES, JointSpline

    reader = JointSpline.from_array if data.startswith(b"\x93NUMPY") else JointSpline.from_csv
    calls: list[tuple[str, Callable[[Any], Any]]] = [
        (f"{reader.__name__}(knots={k!r})", lambda f, k=k: reader(f, knots=k)) for k in KNOT_RULES]
    calls.append((f"{reader.__name__}(robot=planar2r)", lambda f: reader(f, robot=_planar2r())))
    return calls


_ROBOT_CACHE: dict[str, Any] = {}


def _planar2r() -> Any:
    if "planar2r" not in _ROBOT_CACHE:  # a frozen Robot: sharing it changes nothing
        from kinoreach.model.catalog import planar2r

        _ROBOT_CACHE["planar2r"] = planar2r()
    return _ROBOT_CACHE["planar2r"]


def run_waypoints(data: bytes) -> None:
    """Waypoint files (CSV or .npy) through the JointSpline readers: every reading of
    :func:`spline_calls` runs; the first :class:`KinoreachError` among them is raised
    at the end (so a replay sees the refusal), any other exception at once."""
    from kinoreach.errors import KinoreachError

    suffix = ".npy" if data.startswith(b"\x93NUMPY") else ".csv"
    refusals: list[KinoreachError] = []
    with workdir() as d:
        f = d / f"waypoints{suffix}"
        f.write_bytes(data)
        for _, call in spline_calls(data):
            try:
                spline = call(f)
            except KinoreachError as exc:
                refusals.append(exc)
                continue
            _probe_spline(spline)
    if refusals:
        raise refusals[0]


# ---------------------------------------------------------------- URDF
def run_urdf(data: bytes) -> None:
    """A URDF through :meth:`Robot.from_urdf`; an accepted model is wrapped in a
    :class:`Problem` on a short joint line and its limits, gravity torques, mass
    matrix and C_u², C_l² are probed for NaN."""
    import pinocchio as pin

    from kinoreach.model.path import JointLine
    from kinoreach.model.robot import Robot
    from kinoreach.xset.problem import Problem

    with workdir() as d:
        f = d / "input.urdf"
        f.write_bytes(data)
        robot = Robot.from_urdf(f)
    check_no_nan("robot.torque_limits", robot.torque_limits)
    check_no_nan("robot.velocity_limits", robot.velocity_limits)
    model = robot.model
    q = robot.configuration(np.full(robot.nv, 0.3))
    mdata = model.createData()
    check_no_nan("gravity torques (rnea)", pin.rnea(model, mdata, q, np.zeros(model.nv),
                                                    np.zeros(model.nv)))
    check_no_nan("mass matrix (crba)", pin.crba(model, mdata, q))
    problem = Problem(robot, JointLine(np.zeros(robot.nv), np.full(robot.nv, 0.5)),
                      check_position_limits=False)
    for side in ("upper", "lower"):
        check_no_nan(f"problem.boundary_sq({side!r}, s)", problem.boundary_sq(side, PROBE_S))


# ---------------------------------------------------------------- JointTrajectory
def trajectory_suffix(data: bytes) -> str:
    """JSON for text starting with ``{`` or ``[``, else YAML (the reader picks the
    parser by the suffix)."""
    return ".json" if data.lstrip()[:1] in (b"{", b"[") else ".yaml"


def run_trajectory(data: bytes) -> None:
    """A JointTrajectory document through :func:`read_joint_trajectory`."""
    from kinoreach.motion.joint_trajectory import read_joint_trajectory

    with workdir() as d:
        f = d / f"trajectory{trajectory_suffix(data)}"
        f.write_bytes(data)
        out = read_joint_trajectory(f)
    for key in ("t", "positions", "velocities", "accelerations", "effort"):
        check_no_nan(f"read_joint_trajectory()[{key!r}]", out[key])


#: target name -> its run function (the names of fuzz/fuzz_<target>.py and corpus/)
TARGETS: dict[str, Callable[[bytes], None]] = {
    "problem": run_problem,
    "problem_bytes": run_problem_bytes,
    "waypoints": run_waypoints,
    "urdf": run_urdf,
    "trajectory": run_trajectory,
}


def run(target: str, data: bytes) -> None:
    """Run one input on one target (what the regression tests replay)."""
    TARGETS[target](data)


def here() -> Path:
    """The fuzz/ directory."""
    return Path(os.path.dirname(os.path.abspath(__file__)))
