"""``kinoreach retime WAYPOINTS.csv``: waypoints retimed rest to rest in one command
(:func:`kinoreach.retime`), written as ROS 2 ``trajectory_msgs/JointTrajectory``
files (YAML, JSON) and/or a CSV, with a summary of how close the trajectory comes
to each limit.

The robot is ``--robot NAME`` (``kinoreach robots``) or ``--urdf FILE``; with
neither, ``--limits joint_limits.yaml`` (MoveIt's) makes a kinematic robot whose
joints are named by the CSV's header. Its URDF velocity limits, its acceleration
limits where known and its torque limits hold; ``--limits`` replaces the velocity
and acceleration limits where it gives them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path as FsPath
from typing import Any

from ..errors import InvalidInputError
from ._out import EMPTY_OUT_HELP
from ._phases import Phases

#: what --format accepts, and the file each writes
FORMATS = {"yaml": "joint_trajectory.yaml", "json": "joint_trajectory.json",
           "csv": "trajectory.csv"}


def add_retime_parser(sub: Any, parents: list[argparse.ArgumentParser]) -> None:
    """The ``retime`` subcommand's options."""
    p = sub.add_parser("retime", parents=parents, help="retime a waypoint CSV rest to rest",
                       description="Retime joint waypoints (a CSV, one row per waypoint, a "
                       "header of joint names) rest to rest and write the trajectory.")
    p.add_argument("waypoints", help="WAYPOINTS.csv (or .npy)")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--robot", metavar="NAME", help="a robot name (kinoreach robots)")
    who.add_argument("--urdf", metavar="FILE", help="a URDF file")
    p.add_argument("--limits", metavar="YAML", help="MoveIt joint_limits.yaml: its velocity "
                   "and acceleration limits apply (alone: a kinematic robot)")
    p.add_argument("--knots", default="chord", choices=("chord", "uniform", "centripetal"),
                   help="spline knots (default: %(default)s)")
    p.add_argument("--velocity-scaling", type=float, default=1.0, metavar="F",
                   help="factor in (0, 1] on the velocity limits (default: %(default)g)")
    p.add_argument("--acceleration-scaling", type=float, default=1.0, metavar="F",
                   help="factor in (0, 1] on the acceleration limits (default: %(default)g)")
    p.add_argument("--duration", type=float, default=None, metavar="T",
                   help="seconds the trajectory takes (default: the fastest)")
    p.add_argument("--eps", type=float, default=1e-4, metavar="E",
                   help="ε of Algorithm 2 (default: %(default)g)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S",
                   help="seconds between exported points (default: %(default)g)")
    p.add_argument("--out", required=True, help=f"output folder ({EMPTY_OUT_HELP})")
    p.add_argument("--format", default="yaml,json", metavar="LIST",
                   help="files to write, of yaml, json, csv (default: %(default)s)")


#: library fields renamed to the command line's names
_RENAMED = {"path.waypoints_file": "waypoints", "path.waypoints": "waypoints",
            "waypoints_file": "waypoints"}


def _renamed(exc: InvalidInputError) -> InvalidInputError:
    """``exc`` naming the command line's argument where the library names its own."""
    new = _RENAMED.get(exc.field or "")
    if new is None:
        return exc
    message = str(exc)
    if message.startswith(f"{exc.field}: "):
        message = message[len(str(exc.field)) + 2:]
    return InvalidInputError(f"{new}: {message}", field=new)


def _formats(text: str) -> list[str]:
    names = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in names if f not in FORMATS]
    if not names or bad:
        raise InvalidInputError(f"format: expected a comma-separated list of "
                                f"{', '.join(FORMATS)}, got {text!r}", field="format")
    return list(dict.fromkeys(names))


def _robot(args: argparse.Namespace) -> Any:
    """The robot of --robot / --urdf, or None (a kinematic robot from --limits)."""
    if args.robot is not None:
        from ..model.catalog import load

        return load(args.robot)
    if args.urdf is not None:
        from ..model.robot import Robot

        urdf = FsPath(args.urdf)
        if not urdf.is_file():
            raise InvalidInputError(f"urdf: {str(urdf)!r} is not a file", field="urdf")
        return Robot.from_urdf(urdf)
    if args.limits is None:
        raise InvalidInputError("robot: give --robot NAME or --urdf FILE, or --limits "
                                "joint_limits.yaml for a kinematic robot", field="robot")
    return None


def retime_command(args: argparse.Namespace) -> int:
    """``kinoreach retime``: returns the exit code (0; errors are raised)."""
    from ..io.outputs import check_output_folder

    formats = _formats(args.format)
    out = FsPath(args.out)
    check_output_folder(out)  # before any work
    phases = Phases(args.quiet, args.verbose)
    phases.step("loading the robot")
    robot = _robot(args)
    phases.step("the problem, dynamics cache, set and trajectory")
    from ..plan.retime import retime

    try:
        trajectory = retime(args.waypoints, robot, limits=args.limits, knots=args.knots,
                            velocity_scaling=args.velocity_scaling,
                            acceleration_scaling=args.acceleration_scaling,
                            duration=args.duration, eps=args.eps)
    except InvalidInputError as exc:
        raise _renamed(exc) from exc
    phases.step("checking the exported samples")
    from .._util.validation import as_scalar

    dt = as_scalar(args.dt, "dt", positive=True)
    from ..io.problem_file import MAX_SAMPLES

    if trajectory.duration / dt > MAX_SAMPLES:
        raise InvalidInputError(f"dt: {trajectory.duration:.6g} s every {dt:g} s is more than "
                                f"{MAX_SAMPLES} samples; use a larger step", field="dt")
    summary = retime_summary(trajectory, dt)
    phases.step(f"writing the exports to {out}")
    summary["files"] = [str(p) for p in _write(out, trajectory, dt, formats)]
    phases.done()
    from ..io.results import json_safe

    if args.json:
        print(json.dumps(json_safe(summary), indent=1, allow_nan=False))
    elif not args.quiet:
        _print(summary)
    return 0


def _write(out: FsPath, trajectory: Any, dt: float, formats: list[str]) -> list[FsPath]:
    """The files of ``formats`` into ``out``, renamed into place together."""
    from ..io.export import trajectory_csv
    from ..io.outputs import OutputDir
    from ..motion.joint_trajectory import path_joint_trajectory_texts

    folder = OutputDir(out)
    names = [FORMATS[f] for f in formats]
    folder.check(names)
    folder.claim(names)
    try:
        texts: dict[str, str] = {}
        if "yaml" in formats or "json" in formats:
            texts["json"], texts["yaml"] = path_joint_trajectory_texts(trajectory, dt)
        if "csv" in formats:
            texts["csv"] = trajectory_csv(trajectory, dt)
        paths = [folder.stage(FORMATS[f], texts[f]) for f in formats]
        folder.commit(list(FORMATS.values()))
    finally:
        folder.discard()
    return paths


def _ratio(x: Any, lo: Any, hi: Any) -> Any:
    """Per joint, the largest x / bound over the samples (the bound on x's side):
    1 means the limit is reached; NaN (null in JSON) where the joint has no bound."""
    import numpy as np

    lo, hi = np.broadcast_to(lo, x.shape), np.broadcast_to(hi, x.shape)
    has_hi, has_lo = np.isfinite(hi) & (hi > 0), np.isfinite(lo) & (lo < 0)
    up = np.where(has_hi, np.maximum(x, 0.0) / np.where(has_hi, hi, 1.0), 0.0)
    down = np.where(has_lo, np.minimum(x, 0.0) / np.where(has_lo, lo, -1.0), 0.0)
    bounded = (has_hi | has_lo).any(axis=0)
    return np.where(bounded, np.maximum(up, down).max(axis=0), np.nan)


def retime_summary(trajectory: Any, dt: float) -> dict[str, Any]:
    """Robot, joints, duration and, per joint on the samples every ``dt``: peak |q̇|
    and its ratio to the enforced limit, the same for q̈ and (for a robot with
    dynamics) the torque, and the peak jerk (rad/s³)."""
    import numpy as np

    from ..io.joint_limits import joint_limit_table, peak_jerk

    problem = trajectory.problem
    robot = problem.robot
    names = list(robot.joint_names)
    smp = trajectory.sample(dt)
    lim = joint_limit_table(problem)

    def per_joint(values: Any) -> dict[str, float]:
        return {n: float(v) for n, v in zip(names, values)}

    out: dict[str, Any] = {
        "robot": robot.name, "joints": names, "duration_s": trajectory.duration,
        "samples": int(smp["t"].size), "dt_s": dt,
        "velocity": {"peak": per_joint(np.abs(smp["qd"]).max(axis=0)),
                     "limit": per_joint(lim.velocity),
                     "peak_over_limit": per_joint(_ratio(smp["qd"], -lim.velocity,
                                                         lim.velocity))},
        "acceleration": {"peak": per_joint(np.abs(smp["qdd"]).max(axis=0)),
                         "limit": per_joint(lim.acceleration[1]),
                         "peak_over_limit": per_joint(_ratio(smp["qdd"], *lim.acceleration))},
        "peak_jerk": per_joint(peak_jerk(smp["t"], smp["qdd"])),
    }
    if any(inertia.mass > 0 for inertia in robot.model.inertias):
        lo, hi = problem.torque.bounds(smp["q"], smp["qd"])
        out["torque"] = {"peak": per_joint(np.abs(smp["tau"]).max(axis=0)),
                         "limit": per_joint(np.max(np.maximum(np.abs(lo), np.abs(hi)), axis=0)),
                         "peak_over_limit": per_joint(_ratio(smp["tau"], lo, hi))}
    return out


def _cell(ratio: float | None) -> str:
    """A ratio to its limit, or "no limit"."""
    return f"{'no limit':>13}" if ratio is None or ratio != ratio else f"{ratio:>13.4f}"


def _print(sm: dict[str, Any]) -> None:
    print(f"kinoreach retime: {sm['robot']} ({len(sm['joints'])} joints), "
          f"{sm['duration_s']:.6g} s, {sm['samples']} samples every {sm['dt_s']:g} s")
    rows = [("velocity", "|q̇|/limit"), ("acceleration", "|q̈|/limit"), ("torque", "|τ|/limit")]
    width = max(len(j) for j in sm["joints"])
    head = "".join(f"{label:>13}" for key, label in rows if key in sm)
    print(f"  {'joint':<{width}}{head}{'jerk (rad/s³)':>15}")
    for j in sm["joints"]:
        cells = "".join(_cell(sm[key]["peak_over_limit"][j]) for key, _ in rows if key in sm)
        print(f"  {j:<{width}}{cells}{sm['peak_jerk'][j]:>15.4g}")
    for f in sm["files"]:
        print(f"  wrote {f}")
