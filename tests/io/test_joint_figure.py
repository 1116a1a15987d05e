"""The joint-space figure (issue #24): q, q̇, q̈ and the jerk against the limits that
bound the run, and the robot's own velocity limits where the problem switched them off."""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.io import plot
from kinoreach.io.joint_limits import joint_limit_table, peak_jerk
from kinoreach.io.plot_joints import joint_histories_data

Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


@pytest.fixture(scope="module")
def ur5():
    return kr.robots.ur5()


def test_enforced_limits_are_drawn_and_the_urdf_ones_only_when_off(ur5):
    acc = np.array([5.0, 5.0, 6.0, 8.0, 8.0, 8.0])
    on = kr.Problem(ur5, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits="robot",
                    joint_acceleration_limits=acc)
    d = joint_histories_data(kr.time_optimal(on))
    assert np.array_equal(d["bounds"]["qd"][1], ur5.velocity_limits)
    assert np.array_equal(d["bounds"]["qdd"][0], -acc) and np.array_equal(d["bounds"]["qdd"][1], acc)
    assert not np.isfinite(d["robot_velocity"]).any()  # enforced: nothing extra to show
    # the run stays within what is drawn as its limits
    assert np.all(np.abs(d["series"]["qd"]) <= ur5.velocity_limits * (1 + 1e-6))
    assert np.all(np.abs(d["series"]["qdd"]) <= acc * (1 + 1e-6))
    off = kr.Problem(ur5, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
    table = joint_limit_table(off)
    assert np.array_equal(table.unenforced_velocity, ur5.velocity_limits)


def test_peak_jerk_is_the_largest_sampled_change_of_acceleration():
    t = np.array([0.0, 0.1, 0.2, 0.4])
    qdd = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, -1.0], [0.0, -1.0]])
    assert peak_jerk(t, qdd).tolist() == [10.0, 20.0]


def test_the_figure_has_a_row_per_joint_and_four_columns(ur5):
    problem = kr.Problem(ur5, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits="robot")
    fig = plot.joint_histories(kr.time_optimal(problem))
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 6 * 4
