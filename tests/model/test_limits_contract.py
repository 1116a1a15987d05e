"""The limits contract: ``Problem(robot, path, limits=[...])`` and its two kinds.

A problem built from a list of limits is the problem the keywords build: the same
X (constraint_bounds, to the bit), the same D and A, the same description; and a
list holding anything else is refused, naming ``limits[k]``.
"""

from __future__ import annotations

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.model.limits import (
    CallableTorqueLimit,
    ConstantTorqueLimit,
    EndEffectorSpeedLimit,
    JointAccelerationLimit,
    JointVelocityLimit,
    KineticEnergyLimit,
    Limit,
    RowLimit,
    SpeedLimit,
    StateLimit,
    TorqueLimit,
    TorqueSpeedCurve,
    VelocityCurve,
)

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
S = np.linspace(0.0, 1.0, 301)


@pytest.fixture(scope="module")
def ur5():
    return kr.robots.ur5()


@pytest.fixture(scope="module")
def spline():
    return kr.JointSpline(np.array([UR5_Q0, np.zeros(6), [0.3, -1.0, 1.2, 0.2, 0.5, -0.4]]))


def _same_problem(a: kr.Problem, b: kr.Problem) -> None:
    """The two problems agree bit for bit on X, D and A, and describe themselves alike."""
    for x, y in zip(a.constraint_bounds(S), b.constraint_bounds(S)):
        np.testing.assert_array_equal(x, y)
    sd = 0.6 * a.velocity_limit(S)
    for x, y in zip(a.accel_bounds(S, sd), b.accel_bounds(S, sd)):
        np.testing.assert_array_equal(x, y)
    assert a.describe() == b.describe()
    assert a.active_constraint(S) == b.active_constraint(S)
    assert type(a.xset) is type(b.xset)
    assert a.layout == b.layout


def test_every_limit_has_one_of_the_two_kinds():
    rows = [ConstantTorqueLimit([-1.0], [1.0]), TorqueSpeedCurve([2.0], [3.0]),
            CallableTorqueLimit(lambda q, dq: (-1 - 0 * q, 1 + 0 * q)),
            JointAccelerationLimit([4.0])]
    speed = [JointVelocityLimit([1.0]), KineticEnergyLimit(5.0),
             EndEffectorSpeedLimit("tool0", 1.0), VelocityCurve([[0, 1.0], [1, 1.0]])]
    for lim in rows:
        assert isinstance(lim, RowLimit) and isinstance(lim, Limit) and lim.kind == "rows"
        assert not isinstance(lim, SpeedLimit)
    for lim in speed:
        assert isinstance(lim, SpeedLimit) and isinstance(lim, Limit) and lim.kind == "speed"
        assert not isinstance(lim, RowLimit)
    assert StateLimit is SpeedLimit  # the former name still works
    assert JointAccelerationLimit([4.0]).is_constant and not TorqueSpeedCurve([2.0], [3.0]).is_constant


def test_limits_list_is_the_keywords_problem(ur5, spline):
    tmin, tmax = ur5.torque_limits
    a_max = np.full(6, 8.0)
    curve = [[0.0, 2.0], [0.5, 1.0], [1.0, 2.0]]
    by_keywords = kr.Problem(ur5, spline, torque_limits=(0.8 * tmin, 0.8 * tmax),
                             joint_velocity_limits="robot", joint_acceleration_limits=a_max,
                             extra_limits=[KineticEnergyLimit(40.0), VelocityCurve(curve)])
    by_list = kr.Problem(ur5, spline, limits=[
        ConstantTorqueLimit(0.8 * tmin, 0.8 * tmax), JointVelocityLimit(ur5.velocity_limits),
        JointAccelerationLimit(a_max), KineticEnergyLimit(40.0), VelocityCurve(curve)],
                         joint_velocity_limits=None)
    _same_problem(by_keywords, by_list)
    assert by_list.xset.closed_form and len(by_list.accel_limits) == 1
    assert [lim.name for lim in by_list.limits] == ["joint_velocity", "kinetic_energy",
                                                    "velocity_curve"]
    np.testing.assert_array_equal(by_keywords.kinks(), by_list.kinks())
    # the order within a kind is the list's: the columns follow it, X does not
    swapped = kr.Problem(ur5, spline, limits=[
        VelocityCurve(curve), KineticEnergyLimit(40.0), JointVelocityLimit(ur5.velocity_limits),
        JointAccelerationLimit(a_max), ConstantTorqueLimit(0.8 * tmin, 0.8 * tmax)],
                         joint_velocity_limits=None)
    for x, y in zip(swapped.constraint_bounds(S), by_list.constraint_bounds(S)):
        np.testing.assert_array_equal(x, y)
    assert [lim.name for lim in swapped.limits] == ["velocity_curve", "kinetic_energy",
                                                    "joint_velocity"]


def test_state_dependent_torque_limit_in_the_list(ur5, spline):
    curve = TorqueSpeedCurve(ur5.torque_limits[1], np.full(6, 6.0))
    by_keywords = kr.Problem(ur5, spline, torque_limits=curve,
                             extra_limits=[KineticEnergyLimit(40.0)], joint_velocity_limits=None)
    by_list = kr.Problem(ur5, spline, limits=(KineticEnergyLimit(40.0), curve), joint_velocity_limits=None)
    _same_problem(by_keywords, by_list)
    assert by_list.torque is curve and not by_list.xset.closed_form


def test_no_torque_limit_means_the_robots_constant_limits(ur5, spline):
    default = kr.Problem(ur5, spline, joint_velocity_limits=None)
    for other in (kr.Problem(ur5, spline, limits=[], joint_velocity_limits=None),
                  kr.Problem(ur5, spline, [], joint_velocity_limits=None),
                  kr.Problem(ur5, spline, limits=[ConstantTorqueLimit(*ur5.torque_limits)],
                             joint_velocity_limits=None)):
        _same_problem(default, other)
    # no speed limit is added by default: C_u is the torque curve alone
    assert default.limits == () and default.accel_limits == ()
    assert set(default.limit_curves(S)) == {"torque"}


def test_keywords_and_list_together(ur5, spline):
    """The keywords' limits come first, then the list's, each kind in order."""
    ke, vc = KineticEnergyLimit(30.0), VelocityCurve([[0.0, 1.5], [1.0, 2.5]])
    mixed = kr.Problem(ur5, spline, limits=[vc], joint_velocity_limits="robot",
                       extra_limits=[ke])
    listed = kr.Problem(ur5, spline, limits=[JointVelocityLimit(ur5.velocity_limits), ke, vc],
                        joint_velocity_limits=None)
    _same_problem(mixed, listed)


def test_a_speed_limit_of_the_users_own(ur5, spline):
    """Any SpeedLimit that keeps the contract is a candidate of C_u."""

    class Cap(SpeedLimit):
        name = "cap"
        n_upper = 1

        def upper_sq(self, model, data, sample):
            return np.full((len(sample), 1), 0.25)  # ṡ ≤ 0.5

    plain = kr.Problem(ur5, spline, joint_velocity_limits=None)
    capped = kr.Problem(ur5, spline, limits=[Cap()], joint_velocity_limits=None)
    np.testing.assert_array_equal(capped.velocity_limit(S),
                                  np.minimum(plain.velocity_limit(S), 0.5))
    assert "cap" in capped.active_constraint(S) and "cap" in capped.limit_curves(S)


def _refused(fn, field: str, *words: str):
    with pytest.raises(kr.InvalidInputError) as info:
        fn()
    assert info.value.field == field, (info.value.field, str(info.value))
    assert str(info.value).startswith(field), str(info.value)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_wrong_limits_are_refused_naming_the_item(ur5, spline):
    ke = KineticEnergyLimit(40.0)
    tl = ConstantTorqueLimit(*ur5.torque_limits)
    _refused(lambda: kr.Problem(ur5, spline, limits=ke,
                                joint_velocity_limits=None), "limits", "KineticEnergyLimit")
    _refused(lambda: kr.Problem(ur5, spline, limits="robot", joint_velocity_limits=None), "limits", "str")
    _refused(lambda: kr.Problem(ur5, spline, limits=None, joint_velocity_limits=None), "limits", "NoneType")
    _refused(lambda: kr.Problem(ur5, spline, limits=[ke, 3], joint_velocity_limits=None), "limits[1]", "int")
    _refused(lambda: kr.Problem(ur5, spline, limits=[ur5.torque_limits],
                                joint_velocity_limits=None), "limits[0]", "tuple")
    _refused(lambda: kr.Problem(ur5, spline, limits=[ke, "ee_speed"],
                                joint_velocity_limits=None), "limits[1]", "str")
    _refused(lambda: kr.Problem(ur5, spline, limits=[tl, ke, TorqueSpeedCurve(np.ones(6),
                                                                              np.ones(6))],
                                joint_velocity_limits=None),
             "limits[2]", "TorqueSpeedCurve", "at most one")
    _refused(lambda: kr.Problem(ur5, spline, limits=[ke, tl], torque_limits=ur5.torque_limits,
                                joint_velocity_limits=None),
             "limits[1]", "ConstantTorqueLimit", "torque_limits")

    class Odd(RowLimit):
        name = "odd"

    _refused(lambda: kr.Problem(ur5, spline, limits=[Odd()],
                                joint_velocity_limits=None), "limits[0]", "Odd", "TorqueLimit")


def test_a_listed_limit_is_checked_against_the_robot(ur5, spline):
    with pytest.raises(kr.InvalidInputError, match="torque_limits: expected 6 joints, got 2"):
        kr.Problem(ur5, spline, limits=[ConstantTorqueLimit([-1.0, -1.0], [1.0, 1.0])],
                   joint_velocity_limits=None)
    _refused(lambda: kr.Problem(ur5, spline, limits=[JointVelocityLimit([1.0, 1.0])],
                                joint_velocity_limits=None),
             "limits.joint_velocity")
    _refused(lambda: kr.Problem(ur5, spline, limits=[JointAccelerationLimit([1.0])],
                                joint_velocity_limits=None),
             "limits.joint_acceleration")
    _refused(lambda: kr.Problem(ur5, spline, limits=[EndEffectorSpeedLimit("nowhere", 1.0)],
                                joint_velocity_limits=None),
             "limits.ee_speed.frame")


def test_torque_limit_subclass_in_the_list(ur5, spline):
    """A TorqueLimit of the user's own (bounds(q, dq)) is the problem's torque limit."""

    class Half(TorqueLimit):
        def bounds(self, q, dq):
            lo, hi = ur5.torque_limits
            return np.broadcast_to(0.5 * lo, q.shape), np.broadcast_to(0.5 * hi, q.shape)

    half = Half()
    problem = kr.Problem(ur5, spline, limits=[half], joint_velocity_limits=None)
    ref = kr.Problem(ur5, spline, torque_limits=CallableTorqueLimit(half.bounds), joint_velocity_limits=None)
    for x, y in zip(problem.constraint_bounds(S), ref.constraint_bounds(S)):
        np.testing.assert_array_equal(x, y)
    assert problem.torque is half and problem.describe()["torque_limits"] == {"kind": "Half"}
