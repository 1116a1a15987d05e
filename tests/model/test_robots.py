import numpy as np
import pytest

import kinoreach as kr


def test_ur5_limits(ur5):
    tau_min, tau_max = ur5.torque_limits
    np.testing.assert_array_equal(tau_max, [150, 150, 150, 28, 28, 28])
    np.testing.assert_array_equal(tau_min, -tau_max)
    assert ur5.nv == 6
    assert np.allclose(ur5.model.gravity.linear, [0, 0, -9.81])


def test_load_example_robot_data():
    r = kr.robots.load("ur10")
    assert r.nv == 6 and r.name == "ur10"
    np.testing.assert_allclose(r.torque_limits[1], r.model.effortLimit)


def test_unknown_robot_names_field():
    with pytest.raises(kr.UnknownRobotError, match="robot.name.*nope"):
        kr.robots.load("nope")


def test_from_urdf_needs_limits(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text("""<robot name="arm">
  <link name="base"/><link name="l1">
   <inertial><mass value="1"/><origin xyz="0.5 0 0"/>
   <inertia ixx="0.01" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
   <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="0" velocity="2"/></joint>
</robot>""")
    with pytest.raises(kr.InvalidInputError, match="torque_limits.*j1"):
        kr.Robot.from_urdf(urdf)
    r = kr.Robot.from_urdf(urdf, torque_limits=([-5.0], [5.0]))
    assert r.nv == 1 and r.torque_limits[1][0] == 5.0
    assert r.velocity_limits[0] == 2.0
    with pytest.raises(kr.InvalidInputError, match="urdf: no such file"):
        kr.Robot.from_urdf(tmp_path / "missing.urdf")


def test_planar2r_inertia_is_uniform_rod():
    r = kr.robots.planar2r(lengths=(0.8, 0.5), masses=(2.0, 1.0))
    inert = r.model.inertias[1]
    assert inert.mass == pytest.approx(2.0)
    np.testing.assert_allclose(inert.lever, [0.4, 0, 0])
    assert inert.inertia[2, 2] == pytest.approx(2.0 * 0.8 ** 2 / 12)


@pytest.mark.parametrize("bad", [dict(lengths=(1, -1)), dict(masses=(1, 0)),
                                 dict(torque_limits=(1, -2))])
def test_planar2r_rejects_bad_values(bad):
    with pytest.raises(kr.InvalidInputError):
        kr.robots.planar2r(**bad)


def test_arms_load_as_the_arm_with_a_note_of_the_gripper_locked():
    # MoveIt users plan for a Panda's 7 joints; limits given are then the arm's
    panda = kr.robots.load("panda")
    assert panda.nv == 7 and "panda_finger_joint1" not in panda.joint_names
    assert dict(panda.locked) == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    full = kr.robots.load("panda", full=True)
    assert full.nv == 9 and full.locked == ()
    # the same arm dynamics as the full model with its fingers held there
    same = full.lock(dict(panda.locked))
    assert np.array_equal(same.model.inertias[3].toDynamicParameters(),
                          panda.model.inertias[3].toDynamicParameters())
    arm = kr.robots.load("panda", velocity_limits=np.full(7, 1.0))
    assert arm.velocity_limits.tolist() == [1.0] * 7
