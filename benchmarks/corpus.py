"""A corpus of planner-like paths for benchmarking kinoreach (issue #13).

Each :class:`Case` names a robot, a path (a joint line, a cubic spline through
committed waypoints, or the planar 2R arc), its limits and a target interval.
Waypoints live in ``benchmarks/corpus/<name>.csv`` (a header with the robot's joint
names, one waypoint a row, radians), so the corpus is fixed even if the generator
changes; ``python benchmarks/corpus.py --write`` regenerates them (fixed seeds) and
``--check`` verifies that the committed files are what the generator gives.

The random walks imitate sampling-planner output (RRT-Connect after shortcutting and
interpolation): a polyline from a random start through one or two random via points
to a random goal, with waypoints at very uneven spacing along it (Dirichlet gaps,
some nearly coincident) and a little jitter, all inside the joint position limits.
Splining such waypoints with uniform knots gives a path that nearly stops where the
waypoints crowd, which is what makes C_u(s) steep and produces many I_out stretches.

The Panda case has joint velocity limits (the URDF's) and joint acceleration limits
(Franka's datasheet values, :data:`PANDA_ACCELERATION`) on top of the torque limits.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Literal

import numpy as np
from numpy.typing import NDArray

import kinoreach as kr

Array = NDArray[np.float64]

CORPUS_DIR = FsPath(__file__).resolve().parent / "corpus"
PLANAR2R_TOML = FsPath(kr.__file__).resolve().parent / "data" / "planar2r.toml"
#: the UR10 planner path quoted in issues (copied into the corpus)
UR10_SOURCE = FsPath("/work/shared/paths/ur10_50_waypoints.csv")
#: digits written for each waypoint coordinate (like the UR10 file)
DECIMALS = 6
#: the walks stay in the middle part of each joint's range (fraction of the range)
RANGE_FRACTION = 0.7
#: joints with ranges wider than this (continuous-ish joints, ±2π) are cut to ±π
WIDE_JOINT = np.pi

UR5_Q0 = (np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3)

#: |q̈| limits of the Panda (Franka datasheet, rad/s²; the fingers, which the corpus
#: path holds still, get 1 m/s²)
PANDA_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0, 1.0, 1.0)


@dataclass(frozen=True)
class Case:
    """One benchmark case.

    ``path`` is ``"line"`` (first to last waypoint of the file), ``"spline"`` (a
    :class:`~kinoreach.JointSpline` through the file's waypoints with ``knots``
    ``"uniform"`` or ``"chord"``: s_k proportional to the cumulative ‖Δq‖) or
    ``"arc"`` (the planar 2R demo arc of ``kinoreach/data/planar2r.toml``).
    ``target`` is (s, sd_min, sd_max). ``quick`` marks the cases of ``--quick``.
    """

    name: str
    robot: str
    path: Literal["line", "spline", "arc"]
    target: tuple[float, float, float]
    file: str | None = None
    knots: Literal["uniform", "chord"] = "uniform"
    joint_velocity_limits: bool = False
    joint_acceleration_limits: tuple[float, ...] | None = None
    kinetic_energy: float | None = None
    quick: bool = False
    note: str = ""


def _arc_spec() -> dict:
    with open(PLANAR2R_TOML, "rb") as fh:
        return tomllib.load(fh)


def cases() -> list[Case]:
    """The corpus, in table order."""
    arc = _arc_spec()
    tg = arc["target"]
    return [
        Case("ur5_line", "ur5", "line", (0.9, 2.0, 4.0), file="ur5_line.csv", quick=True,
             note="the paper's Section VI line"),
        Case("ur10_uniform", "ur10", "spline", (1.0, 0.0, 0.01), file="ur10_50_waypoints.csv",
             knots="uniform", quick=True, note="50 planner waypoints, uniform knots"),
        Case("ur10_chord", "ur10", "spline", (1.0, 0.0, 0.01), file="ur10_50_waypoints.csv",
             knots="chord", note="the same waypoints, chord-length knots"),
        Case("xarm7_8", "xarm7", "spline", (1.0, 0.0, 0.01), file="xarm7_8.csv",
             note="random walk, 9 waypoints, uniform knots"),
        Case("xarm7_32", "xarm7", "spline", (1.0, 0.0, 0.01), file="xarm7_32.csv",
             quick=True, note="random walk, 33 waypoints, uniform knots"),
        Case("panda_20", "panda", "spline", (1.0, 0.0, 0.01), file="panda_20.csv",
             knots="chord", joint_velocity_limits=True,
             joint_acceleration_limits=PANDA_ACCELERATION,
             note="random walk, 20 waypoints, chord knots, joint velocity and "
                  "acceleration limits"),
        Case("planar2r_arc", "planar2r", "arc", (float(tg["s"]), float(tg["sd_min"]),
                                                 float(tg["sd_max"])),
             kinetic_energy=float(arc["limits"]["kinetic_energy"]), quick=True,
             note="the demo arc of data/planar2r.toml, kinetic-energy cap"),
    ]


def case_by_name(name: str) -> Case:
    for c in cases():
        if c.name == name:
            return c
    raise KeyError(f"case: unknown {name!r}; known: {', '.join(c.name for c in cases())}")


# ---------------------------------------------------------------- files
def write_csv(path: FsPath, names: tuple[str, ...], wp: Array) -> None:
    """Waypoints as CSV with a joint-name header, ``DECIMALS`` digits."""
    lines = [",".join(names)]
    lines += [",".join(f"{v:.{DECIMALS}f}" for v in row) for row in wp]
    path.write_text("\n".join(lines) + "\n")


def read_csv(path: FsPath) -> tuple[tuple[str, ...], Array]:
    """(joint names, waypoints (m, nv)) of a corpus CSV file."""
    with open(path) as fh:
        names = tuple(fh.readline().strip().split(","))
    wp = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if wp.shape[1] != len(names):
        raise ValueError(f"{path}: {len(names)} names in the header but {wp.shape[1]} columns")
    return names, wp


def chord_knots(wp: Array) -> Array:
    """s_k ∝ cumulative ‖q_k − q_{k−1}‖, from 0 to 1 (repeated waypoints would give
    equal knots: they are rejected)."""
    d = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    if np.any(d <= 0):
        raise ValueError("chord knots: two consecutive waypoints coincide")
    s = np.concatenate([[0.0], np.cumsum(d)])
    s /= s[-1]
    s[-1] = 1.0
    return s


# ---------------------------------------------------------------- building problems
@dataclass(frozen=True)
class Built:
    """A case ready to run: ``problem()`` makes a fresh :class:`~kinoreach.Problem`
    (the robot and path are built once), ``target`` the target interval."""

    case: Case
    robot: kr.Robot
    path: kr.Path
    target: kr.Target
    problem_kwargs: dict

    def problem(self) -> kr.Problem:
        return kr.Problem(self.robot, self.path, **self.problem_kwargs)


def build(case: Case) -> Built:
    """Robot, path, limits and target of a case (waypoints read from the corpus)."""
    kwargs: dict = {}
    if case.path == "arc":
        spec = _arc_spec()
        r, p = spec["robot"], spec["path"]
        robot = kr.robots.planar2r(r["lengths"], r["masses"],
                                   torque_limits=(r["torque_limits"]["min"],
                                                  r["torque_limits"]["max"]))
        path: kr.Path = kr.PlanarArc(r["lengths"], p["center"], p["radius"], p["theta_start"],
                                     p["theta_end"], p["elbow"])
    else:
        robot = kr.robots.load(case.robot, full=True)  # the waypoint files hold every joint
        assert case.file is not None
        names, wp = read_csv(CORPUS_DIR / case.file)
        if names != tuple(robot.joint_names):
            raise ValueError(f"{case.file}: header {names} is not {case.robot}'s joints "
                             f"{robot.joint_names}")
        if case.path == "line":
            path = kr.JointLine(wp[0], wp[-1])
        else:
            knots = None if case.knots == "uniform" else chord_knots(wp)
            path = kr.JointSpline(wp, s=knots)
    # a case says whether the robot's velocity limits apply (torque-only cases: none)
    kwargs["joint_velocity_limits"] = "robot" if case.joint_velocity_limits else None
    if case.joint_acceleration_limits is not None:
        kwargs["joint_acceleration_limits"] = np.asarray(case.joint_acceleration_limits)
    if case.kinetic_energy is not None:
        kwargs["extra_limits"] = (kr.KineticEnergyLimit(case.kinetic_energy),)
    return Built(case, robot, path, kr.Target(*case.target), kwargs)


# ---------------------------------------------------------------- generation
def walk_box(robot: kr.Robot, fixed: dict[int, float]) -> tuple[Array, Array]:
    """The box the walks stay in: the middle ``RANGE_FRACTION`` of each joint's
    position range (wide joints cut to ±``WIDE_JOINT`` first); fixed joints collapse."""
    lo, hi = (np.asarray(a, dtype=float).copy() for a in robot.position_limits)
    lo, hi = np.maximum(lo, -WIDE_JOINT), np.minimum(hi, WIDE_JOINT)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * RANGE_FRACTION
    lo, hi = mid - half, mid + half
    for j, v in fixed.items():
        lo[j] = hi[j] = v
    return lo, hi


def planner_walk(rng: np.random.Generator, lo: Array, hi: Array, n_waypoints: int,
                 n_via: int, jitter: float = 0.01, min_travel: float = 1.5) -> Array:
    """Planner-like waypoints in the box [lo, hi]: start → ``n_via`` random via points
    → goal as a polyline, ``n_waypoints`` points on it at Dirichlet(0.6)-distributed
    gaps (very uneven: some nearly coincide), interior points jittered by ``jitter``
    rad (normal) and clipped to the box."""
    free = hi > lo
    while True:
        corners = lo + (hi - lo) * rng.random((n_via + 2, lo.size))
        if np.linalg.norm(corners[-1] - corners[0]) >= min_travel:
            break
    seg = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    gaps = rng.dirichlet(np.full(n_waypoints - 1, 0.6))
    at = np.concatenate([[0.0], np.cumsum(gaps)]) * cum[-1]
    at[-1] = cum[-1]
    wp = np.stack([np.interp(at, cum, corners[:, j]) for j in range(lo.size)], axis=1)
    wp[1:-1] += jitter * rng.standard_normal((n_waypoints - 2, lo.size)) * free
    return np.clip(wp, lo, hi)


def _valid(robot: kr.Robot, wp: Array, knots: str, problem_kwargs: dict) -> bool:
    """The spline through ``wp`` stays in the position limits and meets Assumption 1."""
    try:
        s = None if knots == "uniform" else chord_knots(wp)
        kr.Problem(robot, kr.JointSpline(wp, s=s), **problem_kwargs)
    except (kr.KinoreachError, ValueError):
        return False
    return True


#: (case name, seed, waypoints, via points); the Panda's finger joints are held at 0.02
WALKS = (("xarm7_8", 8, 9, 1), ("xarm7_32", 32, 33, 2), ("panda_20", 20, 20, 2))
FINGER = 0.02


def generate_walk(case: Case, seed: int, n_waypoints: int, n_via: int) -> tuple[tuple[str, ...], Array]:
    """Waypoints of a random-walk case (deterministic for a seed): the first walk
    whose rounded waypoints give a valid spline."""
    robot = kr.robots.load(case.robot, full=True)
    fixed = {j: FINGER for j, n in enumerate(robot.joint_names) if "finger" in n}
    lo, hi = walk_box(robot, fixed)
    rng = np.random.default_rng(seed)
    kwargs = build_kwargs(case)
    for _ in range(100):
        wp = np.round(planner_walk(rng, lo, hi, n_waypoints, n_via), DECIMALS)
        if _valid(robot, wp, case.knots, kwargs):
            return tuple(robot.joint_names), wp
    raise RuntimeError(f"{case.name}: no valid walk in 100 tries")


def build_kwargs(case: Case) -> dict:
    return {"joint_velocity_limits": "robot"} if case.joint_velocity_limits else {}


def generated_files() -> dict[str, tuple[tuple[str, ...], Array]]:
    """Every corpus file the generator makes: name → (header, waypoints)."""
    out: dict[str, tuple[tuple[str, ...], Array]] = {}
    ur5 = kr.robots.ur5()
    out["ur5_line.csv"] = (tuple(ur5.joint_names), np.round(np.array([UR5_Q0, np.zeros(6)]),
                                                            DECIMALS))
    names, wp = read_csv(UR10_SOURCE) if UR10_SOURCE.exists() else read_csv(
        CORPUS_DIR / "ur10_50_waypoints.csv")
    out["ur10_50_waypoints.csv"] = (names, wp)
    for name, seed, m, via in WALKS:
        out[f"{name}.csv"] = generate_walk(case_by_name(name), seed, m, via)
    return out


def write_all() -> None:
    CORPUS_DIR.mkdir(exist_ok=True)
    for fname, (names, wp) in generated_files().items():
        write_csv(CORPUS_DIR / fname, names, wp)
        print(f"wrote {CORPUS_DIR / fname}: {wp.shape[0]} waypoints x {wp.shape[1]} joints")


def check_all() -> bool:
    ok = True
    for fname, (names, wp) in generated_files().items():
        try:
            n2, w2 = read_csv(CORPUS_DIR / fname)
        except OSError:
            print(f"{fname}: missing")
            ok = False
            continue
        same = n2 == names and w2.shape == wp.shape and np.array_equal(w2, wp)
        print(f"{fname}: {'matches the generator' if same else 'DIFFERS from the generator'}")
        ok &= same
    for c in cases():
        build(c).problem()  # every case builds (limits, Assumption 1)
    return ok


def describe(built: Built) -> str:
    """One line about a case's path: waypoints, spacing spread, min ‖q'‖."""
    c = built.case
    if c.file is None:
        return f"{c.name}: {c.note}"
    _, wp = read_csv(CORPUS_DIR / c.file)
    d = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    dq = np.linalg.norm(built.path.dq(np.linspace(0, 1, 2001)), axis=1)
    return (f"{c.name}: {wp.shape[0]} waypoints, step ‖Δq‖ in [{d.min():.3g}, {d.max():.3g}], "
            f"min ‖q'(s)‖ = {dq.min():.3g}; {c.note}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help="regenerate the corpus files")
    g.add_argument("--check", action="store_true",
                   help="check the committed files against the generator")
    args = ap.parse_args(argv)
    if args.write:
        write_all()
        return 0
    if args.check:
        return 0 if check_all() else 1
    for c in cases():
        print(describe(build(c)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
