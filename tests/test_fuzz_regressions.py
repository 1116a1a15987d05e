"""Inputs the fuzzers of fuzz/ found breaking the reader contract, replayed.

The contract (fuzz/README.md): an input either succeeds with a result free of NaN or
raises a :class:`kinoreach.KinoreachError`. Each row is a reproducer under
fuzz/regressions/<target>/, replayed through exactly the code the fuzzer ran
(fuzz/targets.py), and the documented error it must raise. A new finding goes in as
a row marked ``xfail(strict=True)`` (and its signature in fuzz/known_findings.txt);
its fix removes both.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import kinoreach as kr

FUZZ = Path(__file__).resolve().parent.parent / "fuzz"
sys.path.insert(0, str(FUZZ))
import targets  # noqa: E402  (fuzz/targets.py: the fuzz targets without atheris)

# (target, reproducer in fuzz/regressions/<target>/, the error it must raise, the bug it
#: found: what broke and where, before the fix)
CASES = [
    pytest.param(
        "waypoints", "huge_values.csv", kr.InvalidInputError,
        ("from_csv accepts finite waypoints of any size; 1e308 overflows the spline "
         "coefficients and SciPy's CubicSpline raises ValueError (path.py "
         "JointSpline.__init__)"),
        id="csv-waypoint-1e308"),
    pytest.param(
        "waypoints", "huge_values.npy", kr.InvalidInputError,
        ("from_array: the same unbounded magnitude through a .npy file; ValueError "
         "from CubicSpline in JointSpline.__init__"),
        id="npy-waypoint-1e308"),
    pytest.param(
        "waypoints", "unclosed_header.npy", kr.InvalidInputError,
        ("from_array catches OSError and ValueError of np.load, but a header dict "
         "with an unclosed parenthesis raises tokenize.TokenError"),
        id="npy-unclosed-header"),
    pytest.param(
        "waypoints", "header_indentation.npy", kr.InvalidInputError,
        ("the same np.load header parsing, another exception: a header spread over "
         "indented lines raises IndentationError (a SyntaxError) in from_array"),
        id="npy-header-indentation"),
    pytest.param(
        "waypoints", "nan_spline_1.8e307.csv", kr.InvalidInputError,
        ("one column up to 1.8e307 is accepted (finite) by from_csv and JointSpline, "
         "but the spline's q, q', q'' at s in [0, 1] hold NaN: a silent wrong path"),
        id="csv-spline-nan-1.8e307"),
    pytest.param(
        "waypoints", "unicode_beyond_max.npy", kr.InvalidInputError,
        ("a '<U1' .npy holding a code point beyond U+10FFFF: np.asarray(data, float) "
         "in from_array raises SystemError, which it does not catch"),
        id="npy-unicode-beyond-max"),
    pytest.param(
        "problem", "knot_gap_1e-300.toml", kr.InvalidInputError,
        ("path.s = [0, 1e-300, 1] passes the schema (in [0, 1], increasing); the "
         "spline's q' overflows and the Assumption 1 check (path.py "
         "JointSpline._min_speed, Polynomial.roots) raises numpy LinAlgError"),
        id="problem-knot-gap-1e-300"),
    pytest.param(
        "problem", "gravity_beyond_torques.toml", kr.InfeasibleError,
        ("gravity of 9.8e6 m/s^2 beyond a torque-speed curve leaves X empty: "
         "Problem.boundary_sq returned NaN there (xset/problem.py), now InfeasibleError"),
        id="problem-empty-x-nan"),
    pytest.param(
        "problem_bytes", "knot_gap_1e-300.toml", kr.InvalidInputError,
        ("the same file through load_problem_file: LinAlgError from "
         "JointSpline._min_speed"),
        id="problem-file-knot-gap-1e-300"),
    pytest.param(
        "urdf", "com_1e300.urdf", kr.InvalidInputError,
        ("Robot.from_urdf accepts a link centre of mass 1e300 m away: the gravity "
         "torques and the Problem's path dynamics are NaN and C_u² comes out inf, "
         "with no error (the model check does not bound the inertial magnitudes)"),
        id="urdf-com-1e300"),
    pytest.param(
        "urdf", "pendulum_mass_1.8e308.urdf", kr.InvalidInputError,
        ("a link mass of 1.8e308 kg is accepted by Robot.from_urdf; the gravity torque "
         "is NaN (the same missing bound on the inertial values)"),
        id="urdf-mass-1.8e308"),
    pytest.param(
        "urdf", "mass_1.8e308_rotated_joint.urdf", kr.InvalidInputError,
        ("the same mass on a link whose joint is rotated passed the inertia rules; the "
         "model check had no bound on masses and lengths (model/check.py, rule 7 now)"),
        id="urdf-mass-1.8e308-rotated"),
    pytest.param(
        "urdf", "joint_name_not_utf8.urdf", kr.InvalidInputError,
        ("urdfdom keeps a joint name that is not UTF-8; reading model.names in "
         "robot.py (from_model, Robot.__post_init__) raises UnicodeDecodeError"),
        id="urdf-joint-name-not-utf8"),
    pytest.param(
        "trajectory", "nan_velocity.json", kr.InvalidInputError,
        ("Python's json reads the literal NaN and read_joint_trajectory returns it "
         "in 'velocities' unchecked (trajectory.py read_joint_trajectory)"),
        id="trajectory-nan-velocity"),
    pytest.param(
        "trajectory", "huge_integer.json", kr.InvalidInputError,
        ("an integer beyond the float range in 'accelerations': np.array(..., "
         "dtype=float) raises OverflowError, which read_joint_trajectory does not catch"),
        id="trajectory-huge-integer"),
]


@pytest.mark.parametrize(("target", "name", "expected", "why"), CASES)
def test_fuzz_reproducer_raises_documented_error(target, name, expected, why):
    data = (FUZZ / "regressions" / target / name).read_bytes()
    with pytest.raises(expected):
        targets.run(target, data)


#: reproducers that kill the interpreter: replayed in a child process (target, file, why)
CRASHES = [
    pytest.param(
        "urdf", "self_loop_segfault.urdf",
        ("a joint whose parent and child are the same link (next to a valid tree) "
         "passes urdfdom and segfaults pinocchio.buildModelFromUrdf, called by "
         "Robot.from_urdf (robot.py) before any check of the tree"),
        id="urdf-self-loop-segfault"),
]


@pytest.mark.parametrize(("target", "name", "why"), CRASHES)
def test_fuzz_crash_reproducer_is_refused(target, name, why):
    import subprocess

    code = (f"import sys; sys.path.insert(0, {str(FUZZ)!r}); import targets\n"
            "from kinoreach.errors import InvalidInputError\n"
            f"data = open({str(FUZZ / 'regressions' / target / name)!r}, 'rb').read()\n"
            "try:\n"
            f"    targets.run({target!r}, data)\n"
            "except InvalidInputError:\n"
            "    sys.exit(0)\n"
            "sys.exit(2)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, f"exit {run.returncode}: {run.stderr[-500:]}"


def test_every_reproducer_has_a_row():
    rows = {(c.values[0], (FUZZ / "regressions" / c.values[0] / c.values[1]).resolve())
            for c in CASES + CRASHES}
    files = {p.resolve() for p in (FUZZ / "regressions").rglob("*") if p.is_file()}
    assert files <= {path for _, path in rows}, "a reproducer without a table row"


@pytest.mark.parametrize("target", sorted(targets.TARGETS))
def test_seed_corpus_keeps_the_contract(target):
    # the committed seeds are valid or near-valid inputs: each is accepted or refused
    # with a KinoreachError (a seed that broke the contract would belong in the table)
    seeds = sorted((FUZZ / "corpus" / target).iterdir())
    assert seeds
    accepted = 0
    for seed in seeds:
        try:
            targets.run(target, seed.read_bytes())
        except kr.KinoreachError:
            continue
        accepted += 1
    assert accepted >= 1  # at least one seed is a valid input that gets through


def test_waypoints_file_read_is_bounded(tmp_path):
    """Found by reading, beside the fuzzers: the problem file was bounded but the
    waypoints file it names was read whole, so /dev/zero ended in MemoryError."""
    import os
    import subprocess
    import textwrap

    (tmp_path / "p.toml").write_text(textwrap.dedent("""\
        [robot]
        name = "planar2r"
        [path]
        kind = "spline"
        waypoints_file = "/dev/zero"
        [target]
        s = 0.8
        sd_min = 0.0
        sd_max = 1.0
        """))
    # in a child with 1.5 GB of address space, so the unbounded read cannot take the machine's
    code = textwrap.dedent(f"""\
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (1_500_000_000, 1_500_000_000))
        from kinoreach.errors import InvalidInputError
        from kinoreach.io.problem_file import build, load_problem_file
        try:
            build(load_problem_file({str(tmp_path / "p.toml")!r}))
        except InvalidInputError as exc:
            sys.exit(0 if exc.field == "path.waypoints_file" else 3)
        sys.exit(2)
        """)
    src = Path(kr.__file__).resolve().parent.parent
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(src)})
    assert run.returncode == 0, run.stderr[-500:]
