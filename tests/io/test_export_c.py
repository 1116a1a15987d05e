"""The controller as a C99 header (issue #26): compiled with the system C compiler
(warnings as errors, and once under AddressSanitizer + UBSan), it agrees with Python's
controller, set and dynamics, and its own closed loop reaches the target within the
limits, torques recomputed by Pinocchio."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr
from kinoreach.io.export_c import export_c

CC = shutil.which("cc") or shutil.which("gcc")
HARNESS = Path(__file__).parents[1] / "data" / "c" / "harness.c"
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")
Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


def _build(header: Path, out: Path, *flags: str) -> Path:
    cmd = [CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", *flags,
           f"-DCONTROLLER=\"{header}\"", str(HARNESS), "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module", params=["ur5_line", "xarm7_accel", "ur5_payload_range"])
def case(request, tmp_path_factory):
    if request.param == "ur5_line":
        problem = kr.Problem(kr.robots.ur5(), kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
        target = kr.Target(0.9, 2.0, 4.0)
    elif request.param == "ur5_payload_range":  # both ends' torque rows in D and A
        robot = kr.robots.ur5().with_payload("tool0", mass=(0.0, 5.0), com=(0.0, 0.1, 0.05))
        problem = kr.Problem(robot, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
        target = kr.Target(0.9, 0.5, 1.4)
    else:  # a spline with joint acceleration rows beside the torque rows
        robot = kr.robots.load("xarm7")
        lo, hi = (np.clip(b, -2.0, 2.0) for b in robot.position_limits)
        wp = lo + (hi - lo) * np.random.default_rng(5).uniform(0.35, 0.65, (6, robot.nv))
        problem = kr.Problem(robot, kr.JointSpline(wp, knots="chord"),
                             joint_velocity_limits="robot",
                             joint_acceleration_limits=np.full(robot.nv, 6.0))
        target = kr.Target(1.0, 0.0, 0.0)
    ras = kr.reach_avoid_set(problem, target, eps=0.01)
    folder = tmp_path_factory.mktemp(request.param)
    header = folder / "controller.h"
    ctrl = export_c(ras, header, prefix="kr")
    says = "Payload at 'tool0': any mass in [0, 5] kg" in header.read_text()
    assert says == (problem.robot.payload is not None)  # the header says what it holds for
    return ras, ctrl, header, _build(header, folder / "harness")


def _states(ras, n, seed):
    rng = np.random.default_rng(seed)
    s = rng.uniform(ras.s_min, ras.target.s, n)
    up, lo = ras.upper(s), ras.lower(s)
    sd = np.maximum(lo + rng.uniform(-0.25, 1.25, n) * (up - lo), 0.0)
    return s, sd, up, lo


def _eval(exe, s, sd):
    x = np.column_stack([s, sd]).astype(np.float64)
    proc = subprocess.run([str(exe)], input=x.tobytes(), capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.frombuffer(proc.stdout).reshape(s.size, -1)


def test_inside_and_lambda_agree_with_python_on_1e5_states(case):
    ras, ctrl, _, exe = case
    s, sd, up, lo = _states(ras, 100_000, 1)
    out = _eval(exe, s, sd)
    assert np.array_equal(out[:, 1], ctrl(s, sd))  # the same table, the same arithmetic
    near = np.minimum(np.abs(sd - up), np.abs(sd - lo)) <= 1e-9 * np.maximum(up, 1.0)
    differ = (out[:, 0] == 1.0) != ras.contains(s, sd)
    assert not np.any(differ & ~near)
    assert 0.05 < np.mean(out[:, 0]) < 0.95  # both sides of both boundaries were tried


def test_the_command_agrees_with_the_dynamics_to_1e12(case):
    ras, ctrl, _, exe = case
    problem = ras.problem
    s, sd, _, _ = _states(ras, 3000, 2)
    out = _eval(exe, s, sd)
    D, A = np.array([problem.xset.accel_point(a, b) for a, b in zip(s, sd)]).T
    sdd = D + ctrl(s, sd) * (A - D)
    assert np.allclose(out[:, 2], sdd, rtol=1e-12, atol=1e-12 * np.abs(sdd).max())
    nv = problem.robot.nv
    smp = problem.sample(s)
    assert np.allclose(out[:, 4:4 + nv], smp.q, rtol=1e-12, atol=1e-13)
    assert np.allclose(out[:, 4 + nv:4 + 2 * nv], smp.dq * sd[:, None], rtol=1e-12, atol=1e-12)


def test_bad_inputs_get_safe_values_and_a_status(case):
    ras, _, _, exe = case
    s = np.array([np.nan, 0.5, ras.target.s + 0.05, -1.0, 0.5])
    sd = np.array([1.0, np.inf, 1.0, 0.0, -1.0])
    out = _eval(exe, s, sd)
    assert np.all(out[:, 3] == 2.0)  # BAD_INPUT
    assert np.all(out[:, 0] == 0.0)
    assert np.all(np.isfinite(out[:, 1:3]))
    assert out[0, 1] == 0.0 and out[1, 1] == 0.0  # maximum deceleration for NaN / inf


def test_a_closed_loop_in_c_reaches_the_target_within_the_limits(case):
    ras, _, _, exe = case
    problem = ras.problem
    robot = problem.robot
    s0 = ras.s_min + 0.02 * (ras.target.s - ras.s_min)
    x0 = (s0, 0.5 * float(ras.lower(s0)[0] + ras.upper(s0)[0]))
    proc = subprocess.run([str(exe), "loop", repr(x0[0]), repr(x0[1]), "1e-4", "60"],
                          capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    nv = robot.nv
    rows = np.frombuffer(proc.stdout).reshape(-1, 4 + 3 * nv)
    _, s_end, sd_end = (float(v) for v in proc.stderr.decode().split()[1:4])
    assert s_end >= ras.target.s
    # the crossing of s = c, between the last sample and the state after it
    s_last, sd_last = rows[-1, 1], rows[-1, 2]
    sd_c = sd_last + (sd_end - sd_last) * (ras.target.s - s_last) / (s_end - s_last)
    # to the resolution of a fixed 1e-4 s step (a rest target is met as sd -> 0)
    tol = 1e-4 * float(rows[:, 2].max())
    assert ras.target.sd_min - tol <= sd_c <= ras.target.sd_max + tol
    lo, hi = problem.torque.nominal()
    scale = np.maximum(np.abs(lo), np.abs(hi))
    # every model the controller must hold for: both ends of a payload mass range
    models = (robot.model,) if robot.payload is None else robot.payload.models
    for model in models:
        data = model.createData()
        for r in rows[:: max(1, rows.shape[0] // 400)]:
            q, qd, qdd = r[4:4 + nv], r[4 + nv:4 + 2 * nv], r[4 + 2 * nv:]
            tau = pin.rnea(model, data, robot.configuration(q), qd, qdd)
            assert np.all(tau <= hi + 1e-6 * scale) and np.all(tau >= lo - 1e-6 * scale)
    assert np.all(ras.contains(rows[:, 1], rows[:, 2]) | (np.abs(rows[:, 2] - ras.upper(rows[:, 1])) < 1e-6))


def test_the_header_is_clean_under_address_and_ub_sanitizers(case, tmp_path):
    ras, ctrl, header, _ = case
    exe = _build(header, tmp_path / "harness_san", "-fsanitize=address,undefined",
                 "-fno-sanitize-recover=all", "-g")
    s, sd, _, _ = _states(ras, 2000, 3)
    s = np.concatenate([s, [np.nan, np.inf, -np.inf, 1e300, -1e300, 0.0, 1.0]])
    sd = np.concatenate([sd, [0.0, 1.0, np.nan, 1e300, 0.0, -0.0, 1e-300]])
    out = _eval(exe, s, sd)
    assert np.array_equal(out[:-7, 1], ctrl(s[:-7], sd[:-7]))


def test_a_prefix_must_be_a_c_identifier(tmp_path):
    problem = kr.Problem(kr.robots.ur5(), kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
    ras = kr.reach_avoid_set(problem, kr.Target(0.9, 2.0, 4.0), eps=0.01)
    with pytest.raises(kr.InvalidInputError) as err:
        export_c(ras, tmp_path / "x.h", prefix="1bad-name")
    assert err.value.field == "prefix"

