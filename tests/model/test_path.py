import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import kinoreach as kr


def _fd_check(path, s, h=1e-6):
    dq_fd = (path.q(s + h) - path.q(s - h)) / (2 * h)
    ddq_fd = (path.dq(s + h) - path.dq(s - h)) / (2 * h)
    np.testing.assert_allclose(path.dq(s), dq_fd, atol=1e-6)
    np.testing.assert_allclose(path.ddq(s), ddq_fd, atol=1e-5)


def test_joint_line_shapes_and_values():
    p = kr.JointLine([1.0, 2.0], [0.0, 0.0])
    s = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(p.q(s), [[1, 2], [0.5, 1], [0, 0]])
    assert p.dq(s).shape == (3, 2) and np.allclose(p.dq(s), [-1, -2])
    assert np.all(p.ddq(s) == 0)


def test_spline_interpolates_and_is_c2():
    wp = np.array([[0.0, 0.0], [1.0, -0.5], [0.5, 1.0], [2.0, 0.3]])
    p = kr.JointSpline(wp)
    np.testing.assert_allclose(p.q(np.linspace(0, 1, 4)), wp, atol=1e-12)
    _fd_check(p, np.linspace(0.05, 0.95, 7))
    knot = 1 / 3
    np.testing.assert_allclose(p.ddq([knot - 1e-9]), p.ddq([knot + 1e-9]), atol=1e-6)


@given(r=st.floats(0.2, 0.6), th0=st.floats(-1.0, 0.5), span=st.floats(0.3, 2.0),
       elbow=st.sampled_from([1, -1]))
def test_planar_arc_tracks_circle_with_exact_derivatives(r, th0, span, elbow):
    lengths = (1.0, 0.8)
    p = kr.PlanarArc(lengths, center=(1.0, 0.2), radius=r, theta_start=th0,
                     theta_end=th0 + span, elbow=elbow)
    s = np.linspace(0.02, 0.98, 9)
    q = p.q(s)
    tip = np.c_[np.cos(q[:, 0]) + 0.8 * np.cos(q[:, 0] + q[:, 1]),
                np.sin(q[:, 0]) + 0.8 * np.sin(q[:, 0] + q[:, 1])]
    th = th0 + span * s
    np.testing.assert_allclose(tip, np.c_[1.0 + r * np.cos(th), 0.2 + r * np.sin(th)], atol=1e-10)
    assert np.all(np.sign(q[:, 1]) == elbow)
    _fd_check(p, s)


def test_arc_outside_workspace_is_refused():
    with pytest.raises(kr.InvalidInputError, match="reachable annulus"):
        kr.PlanarArc((1.0, 1.0), center=(1.5, 0.0), radius=1.0, theta_start=0, theta_end=1)


def test_assumption1_is_checked(ur5):
    q = np.zeros(6)
    with pytest.raises(kr.AssumptionError, match="Assumption 1.*s = 0"):
        kr.Problem(ur5, kr.JointLine(q, q), joint_velocity_limits=None)
    # a spline that stops in joint space half way
    wp = np.array([[0.0], [1.0], [1.0], [2.0]])
    p = kr.JointSpline(np.c_[wp, wp], s=[0, 0.4, 0.6, 1.0])
    robot = kr.robots.planar2r()
    with pytest.raises(kr.AssumptionError):
        kr.Problem(robot, p, alpha0=0.5, joint_velocity_limits=None)


def test_position_limits_are_checked(ur5):
    with pytest.raises(kr.InvalidInputError, match="position limits of elbow_joint"):
        kr.Problem(ur5, kr.JointLine(np.zeros(6), [0, 0, 4.0, 0, 0, 0]), joint_velocity_limits=None)


@pytest.mark.parametrize("args, field", [
    (([0.0, np.nan], [1.0, 1.0]), "path.start"),
    (([0.0, 0.0], [1.0]), "path.end"),
    (([[0.0, 1.0]],), None),
])
def test_bad_path_inputs_name_field(args, field):
    with pytest.raises(kr.InvalidInputError) as info:
        if len(args) == 2:
            kr.JointLine(*args)
        else:
            kr.JointSpline(*args)
    assert (field or "path.waypoints") in str(info.value)


def test_wrong_joint_count(ur5):
    with pytest.raises(kr.InvalidInputError, match="path: has 2 joints"):
        kr.Problem(ur5, kr.JointLine([0, 0], [1, 1]), joint_velocity_limits=None)
