"""The kinoreach command: every command and exit code, outputs, malformed files."""

import csv
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import kinoreach as kr
from helpers import PLANAR2R_PROBLEM
from kinoreach.app.cli import main

GOOD = PLANAR2R_PROBLEM


def run(*args):
    """The installed console entry point in a subprocess (as a user runs it)."""
    proc = subprocess.run([sys.executable, "-m", "kinoreach", *args], capture_output=True,
                          text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    code, stdout, stderr = run("demo", "--out", str(out), "--json")
    assert code == 0, stderr
    return out, json.loads(stdout)


def test_demo_outputs(demo_out):
    out, summary = demo_out
    assert summary["situation"].startswith("6")
    assert summary["x_a_boundary"] == "lower" and summary["x_d_boundary"] == "upper"
    assert summary["closed_loop"]["status"] == "reached"
    for name in ("result.json", "trajectory.csv", "phase_plane.png", "triptych.png",
                 "time_histories.png"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "phase_plane.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "result.json").read_text())
    assert doc["inputs"]["target"] == {"s": 0.9, "sd_min": 2.0, "sd_max": 4.0}
    up = doc["reach_avoid_set"]["upper"]
    assert len(up["s"]) == len(up["sd"]) > 400
    assert doc["reach_avoid_set"]["lower_boundary_valid"] is True
    assert doc["kinoreach_version"]
    rows = list(csv.reader((out / "trajectory.csv").open()))
    header, data = rows[0], rows[1:]
    assert header[:5] == ["t", "s", "sd", "sdd", "lambda"]
    assert "tau_shoulder_pan_joint" in header and "q_wrist_3_joint" in header
    t = [float(r[0]) for r in data]
    assert abs((t[1] - t[0]) - 1e-3) < 1e-12, "default rate is 1 kHz"
    assert float(data[-1][1]) == pytest.approx(0.9)


def test_demo_reuses_folder_without_deleting(demo_out):
    out, _ = demo_out
    mine = out / "notes.txt"
    mine.write_text("keep me")
    code, _, stderr = run("demo", "--out", str(out), "--quiet", "--no-figures")
    assert code == 0, stderr
    assert mine.read_text() == "keep me"


def test_refuses_to_overwrite_a_users_file(tmp_path):
    (tmp_path / "result.json").write_text("user data")
    code, _, stderr = run("demo", "--out", str(tmp_path), "--quiet")
    assert code == 2
    assert "was not written by kinoreach" in stderr and "Traceback" not in stderr
    assert (tmp_path / "result.json").read_text() == "user data"


def test_demo_planar2r(tmp_path):
    assert main(["demo", "planar2r", "--out", str(tmp_path), "--quiet", "--no-figures"]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["inputs"]["path"]["kind"] == "arc"
    assert doc["closed_loop"]["reached"]


def test_solve_and_check(tmp_path, capsys):
    f = tmp_path / "arm.toml"
    f.write_text(GOOD)
    assert main(["check", str(f)]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["check", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["understood"]["target"]["s"] == 0.6
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--json", "--no-figures"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["closed_loop"]["status"] == "reached"
    rows = list(csv.reader((tmp_path / "o" / "trajectory.csv").open()))
    assert float(rows[2][0]) - float(rows[1][0]) == pytest.approx(1 / 200)


def test_help_for_every_command():
    for args in ([], ["demo"], ["solve"], ["check"]):
        code, out, _ = run(*args, "--help")
        assert code == 0 and "usage: kinoreach" in out


def test_infeasible_exit_3(tmp_path, capsys):
    f = tmp_path / "far.toml"
    f.write_text(GOOD.replace("sd_max = 4.0", "sd_max = 400.0"))
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "target.sd_max" in err and "outside X" in err


def test_other_failure_exit_1(tmp_path, monkeypatch, capsys):
    import kinoreach.reachavoid as ra
    from kinoreach.errors import IntegrationError

    def boom(*a, **k):
        raise IntegrationError("step size underflow")

    monkeypatch.setattr(ra, "reach_avoid_set", boom)
    f = tmp_path / "arm.toml"
    f.write_text(GOOD)
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    assert "step size underflow" in capsys.readouterr().err


MALFORMED = [
    ("path.start", lambda t: t.replace("start = [0.3, 0.2]", "start = [0.3, 0.2, 0.1]")),
    ("path.start", lambda t: t.replace("start = [0.3, 0.2]", 'start = "zero"')),
    ("robot.colour", lambda t: t.replace('name = "planar2r"', 'name = "planar2r"\ncolour = 1')),
    ("robot.name", lambda t: t.replace('name = "planar2r"', 'name = "nope"')),
    ("target.s", lambda t: t.replace("s = 0.6", "s = 1.5")),
    ("target.s", lambda t: t.replace("s = 0.6", "s = -0.1")),
    ("target.sd_min", lambda t: t.replace("sd_min = 3.0", "sd_min = 5.0")),
    ("solver.eps", lambda t: t.replace("eps = 0.01", "eps = -1")),
    ("limits.kinetic_energy", lambda t: t + "[limits]\nkinetic_energy = -5.0\n"),
    ("limits.joint_velocity", lambda t: t + "[limits]\njoint_velocity = [1.0]\n"),
    ("limits.ee_speed.frame", lambda t: t + '[limits]\nee_speed = { frame = "nope", max = 1 }\n'),
    ("robot.torque_limits.max", lambda t: t.replace("max = [30.0, 12.0]", "max = [30.0]")),
    ("simulate.x0", lambda t: t.replace("x0 = [0.1, 3.0]", "x0 = [0.7, 3.0]")),
    ("path.kind", lambda t: t.replace('kind = "line"', 'kind = "helix"')),
    ("target", lambda t: t.replace("[target]\ns = 0.6\nsd_min = 3.0\nsd_max = 4.0\n", "")),
    ("file", lambda t: t + "[[[broken"),
    ("path", lambda t: t.replace("end = [1.4, -0.9]", "end = [0.3, 0.2]")),
]


@pytest.mark.parametrize("field, edit", MALFORMED, ids=[m[0] + str(i) for i, m in enumerate(MALFORMED)])
def test_malformed_files_name_the_field(tmp_path, capsys, field, edit):
    f = tmp_path / "bad.toml"
    f.write_text(edit(GOOD))
    code = main(["check", str(f)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"{f}: {field}" in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_missing_file(capsys):
    assert main(["check", "/nonexistent/problem.toml"]) == 2
    assert "/nonexistent/problem.toml: file: cannot read" in capsys.readouterr().err


def test_subprocess_error_has_no_traceback(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(GOOD.replace("s = 0.6", "s = 1.5"))
    code, _, err = run("solve", str(f))
    assert code == 2 and "Traceback" not in err and "target.s" in err


toml_scalars = st.one_of(st.integers(-10, 10), st.floats(-1e3, 1e3, allow_nan=False),
                         st.booleans(), st.sampled_from(["ur5", "line", "planar2r", "", "x"]))
keys = st.sampled_from(["robot", "path", "target", "limits", "solver", "simulate", "name",
                        "kind", "start", "end", "s", "sd_min", "sd_max", "eps", "x0",
                        "waypoints", "kinetic_energy", "urdf", "junk"])
toml_values = st.recursive(toml_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=4)), max_leaves=12)


def _dump(d, prefix=""):
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    out = "\n".join(lines) + "\n"
    for k, v in tables:
        out += f"[{prefix}{k}]\n" + _dump(v, prefix=f"{prefix}{k}.")
    return out


@given(doc=st.dictionaries(keys, toml_values, max_size=6))
def test_random_toml_never_tracebacks(tmp_path_factory, doc):
    text = _dump(doc)
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        pass  # invalid TOML must be refused the same way
    f = tmp_path_factory.mktemp("junk") / "p.toml"
    f.write_text(text)
    import io
    from contextlib import redirect_stderr, redirect_stdout
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        code = main(["check", str(f)])
    assert code in (0, 2, 3), err.getvalue()
    assert "Traceback" not in err.getvalue()


# ----------------------------------------------------------- the spec (issue #9)
def test_spec_is_frozen_dataclasses_echoed_as_before():
    import dataclasses

    from kinoreach.io.problem_file import PathSpec, TargetSpec, parse_problem

    spec = parse_problem(tomllib.loads(GOOD), source="g.toml")
    assert isinstance(spec.target, TargetSpec) and isinstance(spec.path, PathSpec)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.target.s = 0.5
    echo = spec.echo()
    assert echo["target"] == {"s": 0.6, "sd_min": 3.0, "sd_max": 4.0}
    assert echo["path"] == {"kind": "line", "start": [0.3, 0.2], "end": [1.4, -0.9]}
    assert echo["solver"] == {"eps": 0.01, "rtol": 1e-10, "atol": 1e-10, "n_scan": 2000}
    assert echo["simulate"] == {"x0": [0.1, 3.0], "rate": 200.0, "t_max": 60.0}
    assert echo["robot"]["torque_limits"] == {"min": [-30.0, -12.0], "max": [30.0, 12.0]}


def test_allowed_keys_are_the_dataclass_fields(tmp_path, capsys):
    import dataclasses

    from kinoreach.io.problem_file import SolverSpec

    f = tmp_path / "p.toml"
    f.write_text(GOOD.replace("eps = 0.01", "eps = 0.01\ntol = 1"))
    assert main(["check", str(f)]) == 2
    names = sorted(fl.name for fl in dataclasses.fields(SolverSpec))
    assert f"solver.tol: unknown key (allowed: {', '.join(names)})" in capsys.readouterr().err


def test_lower_curve_error_names_lower_curve(tmp_path, capsys):
    # the library names both curves limits.velocity_curve; the file field is lower_curve
    f = tmp_path / "p.toml"
    f.write_text(GOOD + "[limits]\nlower_curve = [[0.0, 0.0], [0.5, 0.1]]\n")
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"{f}: limits.lower_curve: the table must cover s in [0, 1]" in err, err


def test_library_field_not_message_names_the_file_field(tmp_path, capsys, monkeypatch):
    from kinoreach.errors import InvalidInputError
    from kinoreach.io import problem_file

    def odd(*a, **k):
        raise InvalidInputError("no field name at the start of this text", field="masses")

    monkeypatch.setattr(problem_file.robots, "planar2r", odd)
    f = tmp_path / "p.toml"
    f.write_text(GOOD)
    assert main(["check", str(f)]) == 2
    assert f"{f}: robot.masses: no field name at the start" in capsys.readouterr().err


def test_robots_lists_the_names_load_accepts(capsys):
    assert main(["robots", "--json"]) == 0
    names = json.loads(capsys.readouterr().out)["robots"]
    assert names == kr.robots.available()
    assert {"ur5", "ur10", "planar2r"} <= set(names)
    assert kr.robots.load("ur10").nv == 6  # a listed name loads


def test_unknown_robot_in_a_file_lists_the_known_names(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text('[robot]\nname = "nosuch"\n[path]\nkind = "line"\nstart = [0.0]\nend = [1.0]\n'
                 '[target]\ns = 0.5\nsd_min = 0.0\nsd_max = 1.0\n')
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "robot.name: unknown robot 'nosuch'" in err and "ur10" in err


def test_batch_is_dispatched_to_kinoreach_batch(capsys):
    assert main(["batch", "--help"]) == 0
    assert "--scheduler" in capsys.readouterr().out


def test_demo_reports_the_urdf_velocity_limits_it_leaves_off(tmp_path, capsys):
    """The demo keeps the paper's torque-only setting; its summary says by how much
    the paper's closed loop exceeds the UR5's URDF joint velocity limits (its
    exported files come from a second set that holds them: the test below)."""
    assert main(["demo", "--out", str(tmp_path), "--json", "--no-figures"]) == 0
    sm = json.loads(capsys.readouterr().out)
    excess = sm["trajectory"]["unenforced_velocity_limits"]
    assert set(excess) == {"closed loop"}  # the exported trajectories exceed nothing
    rows = {r["joint"]: r for r in excess["closed loop"]}
    w1 = rows["wrist_1_joint"]
    assert w1["limit"] == pytest.approx(3.2)
    assert w1["peak"] == pytest.approx(4.705, abs=2e-3)
    assert w1["excess_percent"] == pytest.approx(100 * (w1["peak"] / 3.2 - 1))
    assert "elbow_joint" not in rows  # within its limit on the closed loop
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["schema_version"] == 2 and doc["versions"]["pin"]
    assert len(doc["model_sha256"]) == 64


UR10_FILE = """
[robot]
name = "ur10"
{robot}
[path]
kind = "spline"
waypoints_file = "wp.csv"
knots = "chord"
[target]
s = 1.0
sd_min = 0.0
sd_max = 0.01
"""


def _ur10_file(tmp_path, robot=""):
    import shutil
    from pathlib import Path

    shared = Path(__file__).resolve().parents[1] / "examples" / "ur10_50_waypoints.csv"
    shutil.copy(shared, tmp_path / "wp.csv")
    f = tmp_path / "p.toml"
    f.write_text(UR10_FILE.format(robot=robot))
    return f


def test_file_with_waypoints_file_chord_knots_and_urdf_velocity_limits(tmp_path, capsys):
    """path.waypoints_file (relative to the file) + path.knots give the library's
    JointSpline.from_csv path; the URDF velocity limits are on by default, and
    limits.joint_velocity = "none" turns them off (C_u rises)."""
    from kinoreach.io.problem_file import build, load_problem_file

    f = _ur10_file(tmp_path)
    built = build(load_problem_file(f))
    ref = kr.JointSpline.from_csv(tmp_path / "wp.csv", robot=kr.robots.load("ur10"),
                                  knots="chord")
    s = np.linspace(0, 1, 101)
    np.testing.assert_array_equal(built.problem.path.q(s), ref.q(s))
    assert [lim.name for lim in built.problem.limits] == ["joint_velocity"]
    f.write_text(f.read_text() + '[limits]\njoint_velocity = "none"\n')
    off = build(load_problem_file(f))
    assert off.problem.limits == ()
    assert np.all(off.problem.velocity_limit(s) >= built.problem.velocity_limit(s) - 1e-12)
    assert np.any(off.problem.velocity_limit(s) > built.problem.velocity_limit(s) * 1.01)
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--quiet", "--no-figures"]) == 0
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    import hashlib
    assert doc["inputs"]["file_sha256"]["path.waypoints_file"] == hashlib.sha256(
        (tmp_path / "wp.csv").read_bytes()).hexdigest()


def test_file_robot_lock_payload_and_gravity_vector(tmp_path):
    from kinoreach.io.problem_file import build, parse_problem

    base = {"path": {"kind": "line", "start": [0.1, 0.2, 0.0, -1.5, 0.0, 1.8, 0.5],
                     "end": [0.5, 0.4, 0.2, -1.2, 0.3, 2.0, 0.9]},
            "target": {"s": 0.9, "sd_min": 0.0, "sd_max": 0.1}}
    spec = parse_problem({"robot": {"name": "panda", "lock": {"panda_finger_joint1": 0.02,
                                                              "panda_finger_joint2": 0.02}},
                          **base})
    assert build(spec).problem.robot.nv == 7
    heavy = parse_problem({"robot": {"name": "panda", "lock": {"panda_finger_joint1": 0.02,
                                                               "panda_finger_joint2": 0.02},
                                     "payload": {"frame": "panda_hand", "mass": 2.0}}, **base})
    g = np.linspace(0, 1, 11)
    light_g = build(spec).problem.path_dynamics(g)[2]
    heavy_g = build(heavy).problem.path_dynamics(g)[2]
    assert np.abs(heavy_g - light_g).max() > 1.0  # 2 kg at the hand: N·m of gravity torque
    sideways = parse_problem({"robot": {"name": "ur5", "gravity": [0.0, 9.81, 0.0]},
                              "path": {"kind": "line", "start": [0.1] * 6, "end": [0.5] * 6},
                              "target": {"s": 0.9, "sd_min": 0.0, "sd_max": 0.1}})
    np.testing.assert_allclose(build(sideways).problem.robot.model.gravity.linear, [0, 9.81, 0])
    with pytest.raises(kr.InvalidInputError, match="robot.gravity"):
        parse_problem({"robot": {"name": "ur5", "gravity": [0.0, 9.81]}, **base})


def test_file_torque_limits_with_lock_list_either_joint_set():
    """With robot.lock, robot.torque_limits may list the joints left after the lock (as
    every other per-joint array of the file does) or all of them; both give the same
    limits on the moving joints. Before, neither count was accepted."""
    from kinoreach.io.problem_file import ProblemFileError, build, parse_problem

    lock = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    base = {"path": {"kind": "line", "start": [0.1, 0.2, 0.0, -1.5, 0.0, 1.8, 0.5],
                     "end": [0.5, 0.4, 0.2, -1.2, 0.3, 2.0, 0.9]},
            "target": {"s": 0.9, "sd_min": 0.0, "sd_max": 0.1}}
    tau = np.array([80.0, 70.0, 60.0, 50.0, 40.0, 30.0, 20.0])
    got = []
    for values in (tau, np.append(tau, [5.0, 5.0])):
        spec = parse_problem({"robot": {"name": "panda", "lock": lock, "torque_limits": {
            "min": (-values).tolist(), "max": values.tolist()}}, **base})
        robot = build(spec).problem.robot
        assert robot.nv == 7
        got.append(robot.torque_limits)
    for lo, hi in got:
        np.testing.assert_array_equal(hi, tau)
        np.testing.assert_array_equal(lo, -tau)
    with pytest.raises(ProblemFileError, match="robot.torque_limits.min: has 3 values"):
        build(parse_problem({"robot": {"name": "panda", "lock": lock, "torque_limits": {
            "min": [-1.0] * 3, "max": [1.0] * 3}}, **base}))


def test_file_joint_acceleration_limits_are_the_librarys(tmp_path):
    from kinoreach.io.problem_file import build, parse_problem

    table = {"robot": {"name": "ur5"},
             "path": {"kind": "line", "start": [1.5708, 1.5708, 1.0472, 2.0944, -1.5708, -1.0472],
                      "end": [0.0] * 6},
             "limits": {"joint_velocity": "none", "joint_acceleration": [20.0] * 6},
             "target": {"s": 0.9, "sd_min": 0.0, "sd_max": 1.0}}
    built = build(parse_problem(table))
    lib = kr.Problem(built.problem.robot, built.problem.path, joint_velocity_limits=None,
                     extra_limits=[kr.JointAccelerationLimit([20.0] * 6)])
    s = np.linspace(0, 1, 51)
    np.testing.assert_array_equal(built.problem.velocity_limit(s), lib.velocity_limit(s))
    plain = kr.Problem(built.problem.robot, built.problem.path, joint_velocity_limits=None)
    assert np.all(lib.velocity_limit(s) <= plain.velocity_limit(s) + 1e-12)
    assert np.any(lib.velocity_limit(s) < 0.99 * plain.velocity_limit(s))
    table["limits"]["joint_acceleration"] = [20.0] * 5
    with pytest.raises(kr.InvalidInputError, match="limits.joint_acceleration"):
        build(parse_problem(table))
