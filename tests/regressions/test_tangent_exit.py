"""The fastest trajectory leaving V^u where it can no longer be followed (case
ur10-tangent-exit in cases.py): there the flight of maximum acceleration starts
tangent to C_u, and rounding put its first step a hair above it."""

from __future__ import annotations

from pathlib import Path as FsPath

import kinoreach as kr
from helpers import check_fastest_from_rest

CSV = FsPath(__file__).parents[1] / "data" / "ur10_tangent_exit_10_waypoints.csv"


def test_fastest_leaves_a_velocity_limit_stretch_tangentially():
    """The UR10 with 10 kg at the tool (centre of mass 8 cm off the flange axis) along
    this chord-knot spline: C_u is the wrist_3 velocity limit near s = 0.3434, rising
    faster than the torques allow beyond it. fastest from rest leaves it there and
    reaches the target inside R_ε and X, torques within the limits by RNEA."""
    base = kr.robots.load("ur10")
    robot = base.with_payload("tool0", 10.0, com=(0.0, 0.08, 0.06))
    problem = kr.Problem(robot, kr.JointSpline.from_csv(CSV, base, knots="chord"))
    ras = kr.reach_avoid_set(problem, kr.Target(1.0, 0.0, 0.01), eps=1e-4)
    check_fastest_from_rest(problem, ras)
    rest = kr.time_optimal(problem)  # rest to rest, the call that stopped
    assert 0.77 < rest.duration < 0.78
