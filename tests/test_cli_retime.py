"""``kinoreach retime WAYPOINTS.csv`` (issue #24): a waypoint CSV retimed rest to rest
into JointTrajectory files that hold the robot's URDF velocity and torque limits (RNEA
on the samples) or a MoveIt joint_limits.yaml's, a kinematic robot from such a file
alone, and errors that name their field."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr
from kinoreach.app.cli import main

UR5_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
              "wrist_2_joint", "wrist_3_joint"]
WAYPOINTS = np.array([[0.0, -1.2, 1.0, -1.0, 0.5, 0.0],
                      [0.4, -1.0, 1.3, -1.2, 0.8, 0.3],
                      [0.9, -0.7, 1.1, -0.9, 1.0, 0.6],
                      [1.2, -0.9, 0.8, -0.6, 0.7, 0.9]])
#: a MoveIt joint_limits.yaml tighter than the UR5's URDF (velocity) and with
#: accelerations (the URDF has none)
MOVEIT = {"shoulder_pan_joint": (1.0, 2.0), "shoulder_lift_joint": (1.2, 2.5),
          "elbow_joint": (1.5, 3.0), "wrist_1_joint": (2.0, 4.0),
          "wrist_2_joint": (2.0, 4.0), "wrist_3_joint": (2.0, 4.0)}
#: relative slack on a limit on the samples (the set's boundaries are met to ~1e-9)
SLACK = 1e-6


def _csv(tmp_path, names=UR5_JOINTS, rows=WAYPOINTS):
    path = tmp_path / "wp.csv"
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r)
                                                        for r in rows) + "\n")
    return path


def _moveit_yaml(tmp_path):
    lines = ["default_velocity_scaling_factor: 1.0", "joint_limits:"]
    for name, (v, a) in MOVEIT.items():
        lines += [f"  {name}:", "    has_velocity_limits: true", f"    max_velocity: {v}",
                  "    has_acceleration_limits: true", f"    max_acceleration: {a}"]
    path = tmp_path / "joint_limits.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _json_run(argv, capsys):
    code = main([*argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def _rnea(robot, traj):
    """Joint torques of the samples, recomputed by Pinocchio's RNEA."""
    data = robot.model.createData()
    return np.array([pin.rnea(robot.model, data, q, v, a) for q, v, a in
                     zip(traj["positions"], traj["velocities"], traj["accelerations"])])


# ------------------------------------------------------------------------ retime
def test_retime_ur5_holds_the_urdf_velocity_and_torque_limits(tmp_path, capsys):
    out = tmp_path / "out"
    code, sm = _json_run(["retime", str(_csv(tmp_path)), "--robot", "ur5", "--out", str(out)],
                         capsys)
    assert code == 0
    assert sm["robot"] == "ur5" and sm["joints"] == UR5_JOINTS
    robot = kr.robots.load("ur5")
    for suffix in ("yaml", "json"):
        traj = kr.read_joint_trajectory(out / f"joint_trajectory.{suffix}")
        assert list(traj["joint_names"]) == UR5_JOINTS
        assert traj["t"][-1] == pytest.approx(sm["duration_s"], abs=1e-9)
        np.testing.assert_allclose(traj["positions"][0], WAYPOINTS[0], atol=1e-9)
        np.testing.assert_allclose(traj["positions"][-1], WAYPOINTS[-1], atol=1e-9)
        # rest to rest
        assert np.abs(traj["velocities"][[0, -1]]).max() < 1e-6
        v = np.abs(traj["velocities"]).max(axis=0)
        assert np.all(v <= robot.velocity_limits * (1 + SLACK)), v / robot.velocity_limits
        # some joint is at its limit: the fastest trajectory, not a slow one
        assert (v / robot.velocity_limits).max() > 0.99
        tau = _rnea(robot, traj)
        lo, hi = robot.torque_limits
        assert np.all(tau <= hi * (1 + SLACK) + 1e-6) and np.all(tau >= lo * (1 + SLACK) - 1e-6)
    # the summary's ratios are those of the samples
    v_peak = np.abs(kr.read_joint_trajectory(out / "joint_trajectory.json")["velocities"])
    for j, name in enumerate(UR5_JOINTS):
        assert sm["velocity"]["limit"][name] == pytest.approx(robot.velocity_limits[j])
        assert sm["velocity"]["peak_over_limit"][name] == pytest.approx(
            v_peak[:, j].max() / robot.velocity_limits[j], rel=1e-6)
        assert 0 < sm["torque"]["peak_over_limit"][name] <= 1 + SLACK
        assert sm["acceleration"]["peak_over_limit"][name] is None  # the URDF has none
        assert sm["peak_jerk"][name] > 0
    assert not (out / "trajectory.csv").exists()  # default --format yaml,json


def test_retime_with_moveit_limits_holds_its_velocities_and_accelerations(tmp_path, capsys):
    out = tmp_path / "out"
    code, sm = _json_run(["retime", str(_csv(tmp_path)), "--robot", "ur5", "--limits",
                          str(_moveit_yaml(tmp_path)), "--out", str(out), "--format", "yaml,csv"],
                         capsys)
    assert code == 0
    traj = kr.read_joint_trajectory(out / "joint_trajectory.yaml")
    v_max = np.array([MOVEIT[n][0] for n in UR5_JOINTS])
    a_max = np.array([MOVEIT[n][1] for n in UR5_JOINTS])
    v = np.abs(traj["velocities"]).max(axis=0)
    a = np.abs(traj["accelerations"]).max(axis=0)
    assert np.all(v <= v_max * (1 + SLACK)) and np.all(a <= a_max * (1 + SLACK)), (v, a)
    assert max((v / v_max).max(), (a / a_max).max()) > 0.99
    assert (out / "trajectory.csv").read_text().startswith("t,s,sd,sdd,lambda,q_")
    assert not (out / "joint_trajectory.json").exists()
    assert sm["acceleration"]["limit"]["elbow_joint"] == pytest.approx(3.0)


def test_retime_kinematic_robot_from_moveit_limits_alone(tmp_path, capsys):
    out = tmp_path / "out"
    code, sm = _json_run(["retime", str(_csv(tmp_path)), "--limits", str(_moveit_yaml(tmp_path)),
                          "--out", str(out), "--velocity-scaling", "0.5"], capsys)
    assert code == 0
    assert sm["robot"] == "kinematic" and sm["joints"] == UR5_JOINTS  # from the CSV header
    assert "torque" not in sm  # a kinematic robot has no dynamics
    traj = kr.read_joint_trajectory(out / "joint_trajectory.json")
    assert list(traj["joint_names"]) == UR5_JOINTS
    v_max = 0.5 * np.array([MOVEIT[n][0] for n in UR5_JOINTS])
    a_max = np.array([MOVEIT[n][1] for n in UR5_JOINTS])
    assert np.all(np.abs(traj["velocities"]).max(axis=0) <= v_max * (1 + SLACK))
    assert np.all(np.abs(traj["accelerations"]).max(axis=0) <= a_max * (1 + SLACK))
    assert max(sm["velocity"]["peak_over_limit"].values()) > 0.99


def test_retime_from_a_urdf_file_matches_the_named_robot(tmp_path, capsys):
    from pathlib import Path

    import example_robot_data

    root = Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf"))
    urdf = root / "ur_description" / "urdf" / "ur5_robot.urdf"
    wp = str(_csv(tmp_path))
    code, named = _json_run(["retime", wp, "--robot", "ur5", "--out", str(tmp_path / "a")],
                            capsys)
    assert code == 0
    code, sm = _json_run(["retime", wp, "--urdf", str(urdf), "--out", str(tmp_path / "b")],
                         capsys)
    assert code == 0 and sm["joints"] == UR5_JOINTS
    # the URDF's velocity and effort limits are the catalogue UR5's
    assert sm["velocity"]["limit"] == named["velocity"]["limit"]
    assert sm["duration_s"] == pytest.approx(named["duration_s"], rel=1e-6)


def test_retime_duration_and_knots(tmp_path, capsys):
    wp = str(_csv(tmp_path))
    code, fast = _json_run(["retime", wp, "--robot", "ur5", "--out", str(tmp_path / "a")], capsys)
    assert code == 0
    slow = 2.0 * fast["duration_s"]
    code, sm = _json_run(["retime", wp, "--robot", "ur5", "--duration", f"{slow!r}",
                          "--knots", "centripetal", "--out", str(tmp_path / "b")], capsys)
    assert code == 0 and sm["duration_s"] == pytest.approx(slow, rel=1e-6)
    traj = kr.read_joint_trajectory(tmp_path / "b" / "joint_trajectory.yaml")
    assert traj["t"][-1] == pytest.approx(slow, rel=1e-6)


@pytest.mark.parametrize(("extra", "code", "field"), [
    ([], 2, "robot"),  # neither --robot, --urdf nor --limits
    (["--robot", "ur5", "--velocity-scaling", "1.5"], 2, "velocity_scaling"),
    (["--robot", "ur5", "--acceleration-scaling", "0"], 2, "acceleration_scaling"),
    (["--robot", "ur5", "--format", "yaml,xml"], 2, "format"),
    (["--robot", "ur5", "--dt", "-1"], 2, "dt"),
    (["--robot", "ur5", "--duration", "0.01"], 3, "duration"),  # faster than the fastest
    (["--robot", "nosuchrobot"], 2, "robot.name"),
    (["--urdf", "/nonexistent/arm.urdf"], 2, "urdf"),
    (["--robot", "ur5", "--limits", "/nonexistent/joint_limits.yaml"], 2, "file"),
])
def test_retime_errors_name_their_field(tmp_path, capsys, extra, code, field):
    got, err = _json_run(["retime", str(_csv(tmp_path)), "--out", str(tmp_path / "o"), *extra],
                         capsys)
    assert got == code, err
    assert err["field"] == field, err
    assert not (tmp_path / "o" / "joint_trajectory.yaml").exists()


def test_retime_missing_waypoint_file_names_waypoints(tmp_path, capsys):
    code, err = _json_run(["retime", str(tmp_path / "none.csv"), "--robot", "ur5", "--out",
                           str(tmp_path / "o")], capsys)
    assert code == 2 and err["field"] == "waypoints" and "none.csv" in err["message"]


def test_retime_header_of_other_joints_is_refused(tmp_path, capsys):
    names = [f"j{k}" for k in range(6)]
    code, err = _json_run(["retime", str(_csv(tmp_path, names=names)), "--robot", "ur5",
                           "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and err["field"] is not None


def test_retime_in_a_subprocess_has_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "kinoreach", "retime", str(_csv(tmp_path)),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("kinoreach: error: robot:")


def test_retime_verbose_shows_its_phases(tmp_path, capsys):
    assert main(["retime", str(_csv(tmp_path)), "--robot", "ur5", "--out", str(tmp_path / "r"),
                 "--quiet", "--verbose"]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    for phase in ("loading the robot", "the problem, dynamics cache, set and trajectory",
                  "checking the exported samples", "writing the exports", "total"):
        line = next((x for x in captured.err.splitlines() if phase in x), None)
        assert line is not None and line.rstrip().endswith(" s"), (phase, captured.err)
        float(line.split()[-2])
