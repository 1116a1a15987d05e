"""Issue #24 in solve, check and demo: ``check`` lists every limit by its name and
values, ``--json`` errors carry their field, ``--verbose`` shows the phases, the peak
joint jerk of the exported trajectory, report.html / joints.png / ``--export-c``, and
the demo's JointTrajectory files within the UR5's URDF velocity limits."""

from __future__ import annotations

import json

import numpy as np
import pytest

import kinoreach as kr
from helpers import PLANAR2R_REST as PLANAR
from kinoreach.app.cli import main

#: relative slack on a limit on the samples (the set's boundaries are met to ~1e-9)
SLACK = 1e-6


def _json_run(argv, capsys):
    code = main([*argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


# ------------------------------------------------------------------------- check
CHECK_FILE = """
[robot]
name = "ur5"
[path]
kind = "line"
start = [0.0, -1.2, 1.0, -1.0, 0.5, 0.0]
end = [0.4, -1.0, 1.3, -1.2, 0.8, 0.3]
[limits]
joint_acceleration = [11.0, 12.0, 13.0, 14.0, 15.0, 16.0]
kinetic_energy = 80.0
[target]
s = 1.0
sd_min = 0.0
sd_max = 0.0
"""


def test_check_lists_every_limit_by_name_and_values(tmp_path, capsys):
    problem = tmp_path / "p.toml"
    problem.write_text(CHECK_FILE)
    assert main(["check", str(problem)]) == 0
    text = capsys.readouterr().out
    for cls in ("ConstantTorqueLimit", "JointVelocityLimit", "JointAccelerationLimit",
                "KineticEnergyLimit", "Limit("):
        assert cls not in text
    lines = {line.strip().split("  ")[0]: line for line in text.splitlines()
             if line.startswith("    ")}
    assert set(lines) == {"torque", "joint velocity", "joint acceleration", "kinetic energy"}
    assert "shoulder_pan_joint [-150, 150]" in lines["torque"]
    assert "wrist_3_joint [-28, 28] N·m" in lines["torque"]
    assert "shoulder_pan_joint 3.15" in lines["joint velocity"]  # the URDF's
    assert "wrist_3_joint [-16, 16] rad/s²" in lines["joint acceleration"]
    assert "elbow_joint [-13, 13]" in lines["joint acceleration"]
    assert "max 80 J" in lines["kinetic energy"]
    assert main(["check", str(problem), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert "Limit" not in json.dumps(doc["limits"])
    by_name = {e["limit"]: e for e in doc["limits"]}
    assert by_name["joint acceleration"]["max"]["wrist_1_joint"] == 14.0
    assert by_name["torque"]["min"]["elbow_joint"] == -150.0


def test_check_says_which_robot_limits_the_paper_file_leaves_off(capsys):
    from importlib import resources

    with resources.as_file(resources.files("kinoreach") / "data" / "ur5.toml") as f:
        assert main(["check", str(f)]) == 0
        text = capsys.readouterr().out
        assert main(["check", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [e["limit"] for e in doc["limits"]] == ["torque"]  # the paper's: torques only
    assert doc["not_enforced"][0]["max"]["wrist_1_joint"] == 3.2
    assert 'not enforced: the robot\'s own joint velocity limits' in text
    assert "ConstantTorqueLimit" not in text


def test_check_names_tool_speed_and_curves(tmp_path, capsys):
    text = CHECK_FILE.replace("kinetic_energy = 80.0", 'ee_speed = { frame = "tool0", max = 0.5 }\n'
                              "velocity_curve = [[0.0, 5.0], [1.0, 5.0]]\n"
                              "lower_curve = [[0.0, 0.0], [1.0, 0.0]]")
    problem = tmp_path / "p.toml"
    problem.write_text(text)
    assert main(["check", str(problem)]) == 0
    out = capsys.readouterr().out
    assert "tool speed" in out and "frame tool0, max 0.5 m/s" in out
    assert "    velocity curve" in out and "    lower velocity curve" in out
    assert "_curve" not in out.split("limits", 1)[1].split("target")[0]


# ------------------------------------------------------------ --json error fields


@pytest.mark.parametrize(("extra", "code", "field"), [
    ('[trajectory]\nkind = "duration"\nduration = 0.001\n', 3, "trajectory.duration"),
    ('[trajectory]\nkind = "duration"\nduration = 1e9\n', 2, "trajectory.duration"),
    ('[trajectory]\nkind = "fastest"\nx0 = [0.0, 50.0]\n', 3, "trajectory.x0"),
    ('[simulate]\nx0 = [0.0, 50.0]\n', 3, "simulate.x0"),
    ('[trajectory]\nkind = "warp"\n', 2, "trajectory.kind"),
    ('[solver]\neps = -1.0\n', 2, "solver.eps"),
])
def test_json_errors_carry_the_field(tmp_path, capsys, extra, code, field):
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR + extra)
    got, err = _json_run(["solve", str(problem), "--out", str(tmp_path / "o"),
                          "--no-figures"], capsys)
    assert got == code and err["exit_code"] == code
    assert err["field"] == field, err
    assert err["message"].startswith(field + ": ") or f": {field}: " in err["message"]


def test_json_errors_of_files_and_targets_carry_the_field(tmp_path, capsys):
    got, err = _json_run(["solve", str(tmp_path / "missing.toml")], capsys)
    assert got == 2 and err["field"] is not None
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR.replace("sd_max = 0.0", "sd_max = 500.0")
                       .replace("sd_min = 0.0", "sd_min = 400.0"))
    got, err = _json_run(["solve", str(problem), "--out", str(tmp_path / "o")], capsys)
    assert got == 3 and err["field"] is not None and err["field"].startswith("target."), err
    got, err = _json_run(["check", str(problem)], capsys)
    assert got == 3 and err["field"].startswith("target."), err


def test_json_error_of_a_missed_closed_loop(tmp_path, capsys, monkeypatch):
    """A closed loop that misses its target: exit 4, the outputs written, and the
    JSON summary (not an error) says so."""
    import kinoreach.motion.closed_loop as sim

    real = sim.simulate

    def missed(*a, **k):
        run = real(*a, **k)
        return type(run)(**{**run.__dict__, "status": "missed"})

    monkeypatch.setattr(sim, "simulate", missed)
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR + "[simulate]\nx0 = [0.0, 0.0]\n")
    code = main(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-figures", "--json"])
    captured = capsys.readouterr()
    assert code == 4 and "missed" in captured.err
    assert json.loads(captured.out)["closed_loop"]["status"] == "missed"


def test_error_field_parses_the_message_as_a_fallback():
    from kinoreach.app._fields import error_field

    assert error_field(kr.InfeasibleError("trajectory.duration: 3 s is outside")) == \
        "trajectory.duration"
    assert error_field(kr.InfeasibleError("limits[2].max: too big")) == "limits[2].max"
    assert error_field(kr.InvalidInputError("x: y", field="target.s")) == "target.s"
    assert error_field(kr.InfeasibleError("X is empty at s = 0.5: no speed")) == "limits"
    assert error_field(kr.InfeasibleError("R_eps is empty: the extreme ...")) == "target"
    assert error_field(kr.IntegrationError("the integrator failed")) is None
    assert error_field(ValueError("a: b")) is None  # not kinoreach's: no convention


# ----------------------------------------------------------- --verbose and jerk
def test_verbose_shows_the_phases_with_their_times(tmp_path, capsys):
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR + '[trajectory]\nkind = "fastest"\n')
    assert main(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-figures",
                 "--quiet", "--verbose"]) == 0
    err = capsys.readouterr().err
    assert "the dynamics cache: " in err and "path points evaluated" in err
    for phase in ("building the problem and its dynamics cache",
                  "computing the reach-avoid set", "computing the fastest trajectory",
                  "writing outputs", "total"):
        line = next((x for x in err.splitlines() if phase in x), None)
        assert line is not None and line.rstrip().endswith(" s"), (phase, err)
        float(line.split()[-2])


def test_solve_json_reports_the_peak_jerk_of_the_exported_samples(tmp_path, capsys):
    from kinoreach.io.joint_limits import peak_jerk

    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR + '[trajectory]\nkind = "fastest"\ndt = 0.002\n')
    code, sm = _json_run(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-figures"],
                         capsys)
    assert code == 0
    jerk = sm["trajectory"]["peak_jerk"]
    traj = kr.read_joint_trajectory(tmp_path / "o" / "joint_trajectory.json")
    expected = peak_jerk(traj["t"], traj["accelerations"])
    assert list(jerk) == list(traj["joint_names"])
    np.testing.assert_allclose(list(jerk.values()), expected, rtol=1e-6)
    assert min(jerk.values()) > 0
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["trajectory"]["peak_jerk"] == jerk


# ----------------------------------------------- report.html, joints.png, export-c
def test_solve_writes_report_and_joints_figure_and_no_figures_writes_neither(tmp_path):
    from test_report import CHROMIUM, _chromium, _console

    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR + '[trajectory]\nkind = "fastest"\n')
    out = tmp_path / "o"
    assert main(["solve", str(problem), "--out", str(out), "--quiet"]) == 0
    page = out / "report.html"
    text = page.read_text()
    assert "<script src=" not in text and 'id="phase_plane"' in text and 'id="joints"' in text
    assert (out / "joints.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    assert matplotlib.image.imread(out / "joints.png").shape[0] > 200
    if CHROMIUM is not None:
        proc = _chromium(page, "--dump-dom")
        assert proc.returncode == 0 and _console(proc) == []
        assert proc.stdout.count('class="main-svg"') >= 2
    assert main(["solve", str(problem), "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert not (out / "report.html").exists() and not (out / "joints.png").exists()


def test_export_c_writes_the_controller_header(tmp_path, capsys):
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR)
    out = tmp_path / "o"
    code, sm = _json_run(["solve", str(problem), "--out", str(out), "--no-figures",
                          "--export-c"], capsys)
    assert code == 0 and sm["controller_header"] == str(out / "controller.h")
    header = (out / "controller.h").read_text()
    assert "#ifndef KR_CONTROLLER_H" in header and "kr_lambda" in header.replace("P_", "kr_")
    elsewhere = tmp_path / "ctl.h"
    assert main(["solve", str(problem), "--out", str(out), "--no-figures", "--quiet",
                 "--export-c", str(elsewhere)]) == 0
    assert elsewhere.read_text() == header
    assert not (out / "controller.h").exists()  # this run put it elsewhere
    fresh = tmp_path / "fresh"  # FILE inside the output folder this run makes
    assert main(["solve", str(problem), "--out", str(fresh), "--no-figures", "--quiet",
                 "--export-c", str(fresh / "ctl.h")]) == 0
    assert (fresh / "ctl.h").read_text() == header and (fresh / "result.json").exists()


def test_export_c_errors_name_export_c(tmp_path, capsys):
    problem = tmp_path / "p.toml"
    problem.write_text(PLANAR)
    code, err = _json_run(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-figures",
                           "--export-c", str(tmp_path / "no" / "such" / "dir" / "c.h")], capsys)
    assert code == 2 and err["field"] == "export_c", err
    assert not (tmp_path / "o").exists()  # refused before any work
    speed = tmp_path / "speed.toml"  # a torque-speed curve: limits that are not constant
    speed.write_text(PLANAR.replace('name = "planar2r"', 'name = "planar2r"\ntorque_speed = '
                                    '{ stall = [30.0, 12.0], no_load_speed = [20.0, 20.0] }'))
    code, err = _json_run(["solve", str(speed), "--out", str(tmp_path / "o2"), "--no-figures",
                           "--export-c"], capsys)
    assert code == 2 and err["field"] == "export_c", err
    assert "constant limits" in err["message"]
    assert not (tmp_path / "o2" / "result.json").exists()  # refused before any output


# ---------------------------------------------------------------------- the demo
def test_every_joint_trajectory_file_of_the_demo_holds_the_urdf_velocity_limits(tmp_path,
                                                                                  capsys):
    out = tmp_path / "demo"
    code, sm = _json_run(["demo", "--out", str(out), "--no-figures"], capsys)
    assert code == 0
    assert sm["situation"].startswith("6")  # the paper's set, as the paper's
    assert sm["closed_loop"]["status"] == "reached"
    limited = sm["trajectory"]["exported_with_urdf_velocity_limits"]
    v_max = kr.robots.load("ur5").velocity_limits
    files = sorted(out.glob("*joint_trajectory*"))
    assert {f.name for f in files} == {"joint_trajectory.json", "joint_trajectory.yaml",
                                       "fastest_joint_trajectory.json"}
    for f in files:
        traj = kr.read_joint_trajectory(f)
        v = np.abs(traj["velocities"]).max(axis=0)
        assert np.all(v <= v_max * (1 + SLACK)), (f.name, v / v_max)
        assert (v / v_max).max() > 0.95, f.name  # the limits bind: no slow trajectory
    assert kr.read_joint_trajectory(out / "fastest_joint_trajectory.json")["t"][-1] == \
        pytest.approx(limited["fastest_duration_s"], abs=1e-9)
    assert main(["demo", "--out", str(out), "--no-figures"]) == 0
    assert "URDF joint velocity limits on" in capsys.readouterr().out
