"""The command line on hostile inputs (issue #10): every case ends, in bounded time,
in its documented exit code with one line on stderr, never a traceback."""

import json
import os
import subprocess
import sys
import warnings

import pytest

from helpers import PLANAR2R_PROBLEM
from kinoreach.app.cli import main

GOOD = PLANAR2R_PROBLEM
NO_X0 = GOOD.replace("x0 = [0.1, 3.0]\n", "")


def run(*args, timeout=120):
    """``python -m kinoreach`` in a subprocess, killed after ``timeout`` seconds."""
    proc = subprocess.run([sys.executable, "-m", "kinoreach", *args], capture_output=True,
                          text=True, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def one_line(err):
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture
def problem(tmp_path):
    def write(text=GOOD, name="p.toml"):
        f = tmp_path / name
        f.write_text(text)
        return f
    return write


def in_process(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------- output folders
def test_out_under_a_regular_file(problem, tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code, _, err = in_process(capsys, "solve", problem(), "--out", blocker / "sub", "--quiet",
                              "--no-figures")
    assert code == 2
    line = one_line(err)
    assert "out:" in line and "afile" in line and "not a folder" in line
    assert blocker.read_text() == "x"


@pytest.mark.parametrize("out", ["/proc/kinoreach-no-such/out", "/proc"])
def test_out_under_proc(problem, capsys, out):
    # root may write anywhere on a normal file system; /proc refuses even root
    code, _, err = in_process(capsys, "solve", problem(), "--out", out, "--quiet", "--no-figures")
    assert code == 2
    assert one_line(err).startswith("kinoreach: error: out: cannot write")


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores directory permissions")
def test_out_read_only_folder(problem, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, _, err = in_process(capsys, "solve", problem(), "--out", ro, "--quiet",
                                  "--no-figures")
    finally:
        ro.chmod(0o755)
    assert code == 2 and "out: cannot write" in one_line(err)


def test_manifest_is_a_directory(problem, tmp_path, capsys):
    out = tmp_path / "o"
    (out / ".kinoreach-manifest.json").mkdir(parents=True)
    code, _, err = in_process(capsys, "solve", problem(), "--out", out, "--quiet", "--no-figures")
    assert code == 2
    assert "manifest" in one_line(err) and "not a regular file" in err


def test_out_naming_the_problem_file_refused_before_any_work(problem, capsys, monkeypatch):
    import kinoreach.reachavoid as ra

    def never(*a, **k):
        raise AssertionError("the reach-avoid set must not be computed")

    monkeypatch.setattr(ra, "reach_avoid_set", never)
    f = problem()
    code, _, err = in_process(capsys, "solve", f, "--out", f, "--quiet")
    assert code == 2
    assert "is not a folder" in one_line(err)
    assert f.read_text() == GOOD


def test_stale_outputs_of_an_earlier_run_removed(problem, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["solve", str(problem()), "--out", str(out), "--quiet"]) == 0
    assert (out / "trajectory.csv").exists() and (out / "time_histories.png").exists()
    (out / "notes.txt").write_text("mine")
    assert main(["solve", str(problem(NO_X0)), "--out", str(out), "--quiet"]) == 0
    assert not (out / "trajectory.csv").exists()
    assert not (out / "time_histories.png").exists()
    assert (out / "phase_plane.png").exists() and (out / "notes.txt").read_text() == "mine"
    doc = json.loads((out / "result.json").read_text())
    assert "closed_loop" not in doc
    manifest = json.loads((out / ".kinoreach-manifest.json").read_text())["files"]
    assert "trajectory.csv" not in manifest and "result.json" in manifest


# ------------------------------------------------------------------- problem files
@pytest.mark.parametrize("nest", [
    "a = " + "[" * 500 + "]" * 500,
    "a = " + "{b = " * 500 + "1" + "}" * 500,
])
def test_toml_nested_500_deep(problem, capsys, nest):
    f = problem(GOOD.replace("[target]", "[limits]\n" + nest + "\n[target]"))
    code, _, err = in_process(capsys, "check", f)
    assert code == 2
    assert f"{f}: file: " in one_line(err) and "nested too deeply" in err


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace("rate = 200", "rate = 1e9"), "simulate.rate"),
    (lambda t: t.replace("rate = 200", "rate = 1e5\nt_max = 100"), "simulate.rate"),
])
def test_too_many_output_samples(problem, tmp_path, edit, field):
    # a subprocess with a timeout: unbounded, this run never ends or exhausts memory
    code, _, err = run("solve", str(problem(edit(GOOD))), "--out", str(tmp_path / "o"),
                       "--quiet", "--no-figures", timeout=60)
    assert code == 2
    line = one_line(err)
    assert f"{field}:" in line and "200000" in line and "output samples" in line


def test_t_max_bounded(problem, capsys):
    code, _, err = in_process(capsys, "check", problem(GOOD.replace("rate = 200",
                                                                    "rate = 1\nt_max = 1e5")))
    assert code == 2 and "simulate.t_max" in one_line(err) and "600" in err


def test_solve_dev_zero_bounded():
    code, _, err = run("solve", "/dev/zero", "--quiet", timeout=60)
    assert code == 2
    assert "/dev/zero: file: larger than 1048576 bytes" in one_line(err)


def test_big_file_refused(problem, capsys):
    f = problem(GOOD + "#" * (1 << 20))
    code, _, err = in_process(capsys, "check", f)
    assert code == 2 and "larger than 1048576 bytes" in one_line(err)


@pytest.mark.parametrize("value, message", [
    ("200000", "must be in [64, 100000]"),
    ("99999999999999999999999", "must be in [64, 100000]"),
    ("-5", "must be in [64, 100000]"),
    ("2000.0", "expected an integer"),
])
def test_n_scan_bounds(problem, capsys, value, message):
    f = problem(GOOD.replace("eps = 0.01", f"eps = 0.01\nn_scan = {value}"))
    code, _, err = in_process(capsys, "check", f)
    assert code == 2
    assert f"solver.n_scan: {message}" in one_line(err)


@pytest.mark.parametrize("eps", ["1e-12", "1e-10", "5e-10"])
def test_eps_below_what_the_integrator_resolves(problem, capsys, eps):
    code, _, err = in_process(capsys, "check", problem(GOOD.replace("eps = 0.01", f"eps = {eps}")))
    assert code == 2
    assert "solver.eps: must be >= 1e-09" in one_line(err)


def test_eps_at_the_bound_accepted(problem, capsys):
    assert in_process(capsys, "check", problem(GOOD.replace("eps = 0.01", "eps = 1e-9")))[0] == 0


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace("min = [-30.0, -12.0], max = [30.0, 12.0]",
                         "min = [-1e300, -1e300], max = [1e300, 1e300]"),
     "robot.torque_limits.min[0]"),
    (lambda t: t.replace("max = [30.0, 12.0]", "max = [30.0, 2e9]"), "robot.torque_limits.max[1]"),
    (lambda t: t + "[limits]\nkinetic_energy = 1e300\n", "limits.kinetic_energy"),
])
def test_absurd_magnitudes(problem, capsys, edit, field):
    code, _, err = in_process(capsys, "check", problem(edit(GOOD)))
    assert code == 2
    assert f"{field}: magnitude must be <= 1e+09" in one_line(err)


def test_broken_urdf_one_line_with_urdfdom_text(problem, tmp_path):
    (tmp_path / "arm.urdf").write_text('<robot name="x"><link name="a"/><joint name="j" '
                                       'type="revolute"><parent link="a"/>')
    f = problem('[robot]\nurdf = "arm.urdf"\n[path]\nkind = "line"\nstart = [0.0]\n'
                'end = [1.0]\n[target]\ns = 0.5\nsd_min = 0.0\nsd_max = 1.0\n')
    code, _, err = run("check", str(f))
    assert code == 2
    line = one_line(err)
    assert line.startswith(f"kinoreach: error: {f}: robot.urdf: cannot parse")
    assert "XML_ERROR" in line  # urdfdom's own diagnosis, folded into the line


def test_capture_restores_fd2(capfd):
    from kinoreach._util.stderr import CapturedStderr

    cap = CapturedStderr()
    with cap:
        os.write(2, b"native\nnoise\n")
    os.write(2, b"after\n")
    assert cap.text == "native\nnoise\n"
    assert capfd.readouterr().err == "after\n"


# ------------------------------------------------------------------- JSON and exit codes
def test_check_json_is_valid_json_with_null_for_inf(problem, capsys):
    # no gravity, only joint 1 moving with q2 = 0: no torque binds, C_u = inf
    f = problem(GOOD.replace('name = "planar2r"', 'name = "planar2r"\ngravity = false')
                .replace("start = [0.3, 0.2]", "start = [0.0, 0.0]")
                .replace("end = [1.4, -0.9]", "end = [1.0, 0.0]"))
    code, out, _ = in_process(capsys, "check", f, "--json")
    assert code == 0

    def strict(name):
        raise ValueError(f"not JSON: {name}")

    doc = json.loads(out, parse_constant=strict)
    assert doc["velocity_limit_at_target"] is None
    assert doc["lower_limit_at_target"] == 0.0


@pytest.mark.parametrize("edit, code, error, field", [
    (lambda t: t.replace("s = 0.6", "s = 1.5"), 2, "ProblemFileError", "target.s"),
    # the field its message names (every --json error carries one)
    (lambda t: t.replace("sd_max = 4.0", "sd_max = 400.0"), 3, "InfeasibleError",
     "target.sd_max"),
])
def test_json_errors_on_stdout(problem, capsys, edit, code, error, field):
    f = problem(edit(GOOD))
    got, out, err = in_process(capsys, "solve", f, "--json", "--no-figures", "--out",
                               f.parent / "o")
    assert got == code
    doc = json.loads(out)
    assert doc["error"] == error and doc["field"] == field
    assert doc["message"] in one_line(err)


def test_closed_loop_timeout_exit_4(problem, tmp_path, capsys):
    out = tmp_path / "o"
    f = problem(GOOD.replace("rate = 200", "rate = 200\nt_max = 0.05"))
    code, stdout, err = in_process(capsys, "solve", f, "--out", out, "--json", "--no-figures")
    assert code == 4
    assert json.loads(stdout)["closed_loop"]["status"] == "timeout"
    assert "timeout" in one_line(err)
    doc = json.loads((out / "result.json").read_text())
    assert doc["closed_loop"]["status"] == "timeout" and doc["closed_loop"]["reached"] is False
    assert (out / "trajectory.csv").stat().st_size > 100


def test_closed_loop_missed_exit_4(problem, tmp_path, capsys, monkeypatch):
    import importlib

    sim = importlib.import_module("kinoreach.motion.closed_loop")
    real = sim.simulate

    def missed(*a, **k):
        run = real(*a, **k)
        return type(run)(**{**run.__dict__, "status": "missed", "reached": False})

    monkeypatch.setattr(sim, "simulate", missed)
    out = tmp_path / "o"
    code, _, err = in_process(capsys, "solve", problem(), "--out", out, "--quiet",
                              "--no-figures")
    assert code == 4 and "missed" in one_line(err)
    assert json.loads((out / "result.json").read_text())["closed_loop"]["status"] == "missed"


def test_library_warnings_do_not_reach_stderr(problem, tmp_path):
    # rtol below machine precision: scipy warns and clamps it; the run succeeds
    f = problem(GOOD.replace("eps = 0.01", "eps = 0.01\nrtol = 1e-16"))
    code, _, err = run("solve", str(f), "--out", str(tmp_path / "o"), "--quiet")
    assert code == 0
    assert err == ""


def test_warning_filter_is_not_global_at_import(problem, tmp_path):
    # importing kinoreach installs no blanket filter (NumPy and SciPy add their own
    # message-specific ones); running main restores the filters it found
    probe = ("import warnings, kinoreach.app.cli, kinoreach.io, sys;"
             "sys.exit(any(f[0] == 'ignore' and f[1] is None and f[2] in (Warning, UserWarning, "
             "RuntimeWarning) for f in warnings.filters))")
    assert subprocess.run([sys.executable, "-c", probe]).returncode == 0
    before = list(warnings.filters)
    assert main(["solve", str(problem()), "--out", str(tmp_path / "o"), "--quiet",
                 "--no-figures"]) == 0
    assert list(warnings.filters) == before


def test_unexpected_exception_is_one_line_exit_1(problem, tmp_path, capsys, monkeypatch):
    import kinoreach.reachavoid as ra

    def bug(*a, **k):
        raise ValueError("Axis limits cannot be NaN or Inf")

    monkeypatch.setattr(ra, "reach_avoid_set", bug)
    code, _, err = in_process(capsys, "solve", problem(), "--out", tmp_path / "o")
    assert code == 1
    assert one_line(err) == ("kinoreach: internal error: ValueError: Axis limits cannot be "
                             "NaN or Inf")


def test_warnings_of_every_kind_filtered_in_process(problem, tmp_path, capsys, monkeypatch):
    import kinoreach.reachavoid as ra

    real = ra.reach_avoid_set

    def noisy(*a, **k):
        warnings.warn("Attempting to set identical low and high ylims", UserWarning, stacklevel=2)
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=2)
        return real(*a, **k)

    monkeypatch.setattr(ra, "reach_avoid_set", noisy)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        code, _, err = in_process(capsys, "solve", problem(), "--out", tmp_path / "o",
                                  "--quiet", "--no-figures")
        warnings.warn("outside a command, warnings are untouched", UserWarning, stacklevel=2)
    assert code == 0 and err == ""
    assert [str(w.message) for w in seen] == ["outside a command, warnings are untouched"]


DOUBLE_PENDULUM = """
[robot]
name = "double_pendulum"
{limits}
[path]
kind = "line"
start = [0.2, 0.1]
end = [1.0, -0.5]
[target]
s = 0.9
sd_min = 0.2
sd_max = 0.5
[simulate]
x0 = [0.1, 0.3]
rate = 200
"""


def test_robot_without_urdf_effort_limits_takes_the_files_torque_limits(problem, tmp_path, capsys):
    """Item 10: example-robot-data's double pendulum has effort = 0 in its URDF; with
    robot.torque_limits in the file it solves (the closed loop reaches within them),
    without them the error names robot.torque_limits."""
    given = problem(DOUBLE_PENDULUM.format(
        limits="torque_limits = { min = [-20, -20], max = [20, 20] }"))
    code, _, err = in_process(capsys, "solve", given, "--out", tmp_path / "o", "--quiet",
                              "--no-figures")
    assert code == 0, err
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["closed_loop"]["status"] == "reached"
    missing = problem(DOUBLE_PENDULUM.format(limits=""), name="q.toml")
    code, _, err = in_process(capsys, "check", missing)
    assert code == 2
    assert "robot.torque_limits" in one_line(err)
