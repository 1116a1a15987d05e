"""MoveIt's joint_limits.yaml read as limits (issue #24): the values a MoveIt user's
configuration gives, in the robot's joint order, and clear refusals of broken files."""

from __future__ import annotations

import os

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.model.moveit import read_joint_limits

#: (joint, max_velocity, max_acceleration or None) of a panda_moveit_config
ROWS = [("panda_joint1", 2.175, 3.75), ("panda_joint2", 2.175, 1.875),
        ("panda_joint3", 2.175, 2.5), ("panda_joint4", 2.175, 3.125),
        ("panda_joint5", 2.61, 3.75), ("panda_joint6", 2.61, 5.0),
        ("panda_joint7", 2.61, None), ("panda_finger_joint1", 0.1, None)]
PANDA = ("default_velocity_scaling_factor: 0.1\n"
         "default_acceleration_scaling_factor: 0.1\njoint_limits:\n"
         + "".join(f"  {j}:\n    has_velocity_limits: true\n    max_velocity: {v}\n"
                   f"    has_acceleration_limits: {'true' if a else 'false'}\n"
                   f"    max_acceleration: {a or 0}\n" for j, v, a in ROWS))
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


def test_values_in_the_robots_order_and_the_unused_joints_named(tmp_path):
    f = tmp_path / "joint_limits.yaml"
    f.write_text(PANDA)
    lim = read_joint_limits(f, ARM[::-1])
    assert lim.velocity.tolist() == [2.61, 2.61, 2.61, 2.175, 2.175, 2.175, 2.175]
    # joint 7 has has_acceleration_limits: false, so it has none whatever max_ says
    assert lim.acceleration is not None and lim.acceleration[0] == np.inf
    assert lim.acceleration[1:].tolist() == [5.0, 3.75, 3.125, 2.5, 1.875, 3.75]
    assert (lim.velocity_scaling, lim.acceleration_scaling) == (0.1, 0.1)
    assert lim.unused == ("panda_finger_joint1",)


def test_a_joint_the_file_leaves_out_has_no_limit_from_it(tmp_path):
    f = tmp_path / "joint_limits.yaml"
    f.write_text(PANDA)
    lim = read_joint_limits(f, ("panda_joint1", "elbow"))
    assert lim.velocity.tolist() == [2.175, np.inf]


BAD = [
    # (text, field, why)
    ("joint_limits: 3\n", "joint_limits", "not a mapping of joints"),
    ("joint_limits:\n  panda_joint1: {has_velocity_limits: true, max_velocity: -1}\n",
     "joint_limits.panda_joint1.max_velocity", "a negative limit is a typo, not a limit"),
    ("joint_limits:\n  panda_joint1: {has_velocity_limits: true}\n",
     "joint_limits.panda_joint1.max_velocity", "a flag without its value"),
    ("joint_limits:\n  panda_joint1: {has_velocity_limits: yes please}\n",
     "joint_limits.panda_joint1.has_velocity_limits", "a flag that is not a boolean"),
    ("default_velocity_scaling_factor: 2\njoint_limits: {}\n",
     "default_velocity_scaling_factor", "MoveIt's scaling factors lie in (0, 1]"),
    ("joint_limits: [\n", "file", "not YAML"),
]


@pytest.mark.parametrize(("text", "field", "why"), BAD)
def test_broken_files_are_refused_naming_the_key(tmp_path, text, field, why):
    f = tmp_path / "joint_limits.yaml"
    f.write_text(text)
    with pytest.raises(kr.InvalidInputError) as err:
        read_joint_limits(f, ARM)
    assert err.value.field == field, why


def test_a_fifo_is_refused_without_reading_it(tmp_path):
    # reading a FIFO with no writer would block forever
    fifo = tmp_path / "limits.yaml"
    os.mkfifo(fifo)
    with pytest.raises(kr.InvalidInputError, match="not a regular file"):
        read_joint_limits(fifo, ARM)
