"""The model check (issue #25): impossible URDFs and models are refused with one
error naming the link or joint, the field and the value, however the robot is built."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr
from kinoreach.model.check import check_model

INERTIA = 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"'


def arm_urdf(mass: str = "1", inertia: str = INERTIA, axis: str = "0 0 1",
             kind: str = "revolute", velocity: str = "2", mimic: str = "",
             tool: str = "") -> str:
    """A planar 2R arm; the arguments replace link l1's inertial, joint j1's axis,
    kind and velocity limit, add a <mimic> to j2 or a link fixed to l2."""
    return f"""<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><mass value="{mass}"/><origin xyz="0.5 0 0"/>
   <inertia {inertia}/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
   <inertia {INERTIA}/></inertial></link>
  <joint name="j1" type="{kind}"><parent link="base"/><child link="l1"/>
   <axis xyz="{axis}"/><limit lower="-3" upper="3" effort="20" velocity="{velocity}"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/>
   <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/>{mimic}</joint>
  {tool}
</robot>"""


def tool_link(mass: str, inertia: str = INERTIA) -> str:
    """A link 'tool' fixed to l2 (Pinocchio merges it into j2's body)."""
    return f"""<link name="tool"><inertial><mass value="{mass}"/><inertia {inertia}/>
   </inertial></link>
  <joint name="fx" type="fixed"><parent link="l2"/><child link="tool"/>
   <origin xyz="0.3 0 0"/></joint>"""


# case -> (URDF, error field, substrings of the message); why each must be refused
CASES = {
    # urdfdom drops the inertial, the link would be massless
    "nan_mass": (arm_urdf(mass="nan"), "urdf", ["mass [nan]", "Link [l1]"]),
    "inf_mass": (arm_urdf(mass="inf"), "urdf", ["mass [inf]", "Link [l1]"]),
    # Pinocchio keeps it, with a centre of mass 1e31 m away
    "negative_mass": (arm_urdf(mass="-1"), "robot.model", ["link 'l1'", "mass = -1"]),
    # rotational inertia without mass is no rigid body
    "zero_mass_with_inertia": (arm_urdf(mass="0"), "robot.model",
                               ["link 'l1'", "mass = 0 but rotational inertia"]),
    # a negative link hidden in a positive body: l2 (1 kg) + tool (-0.5 kg)
    "negative_fixed_link": (arm_urdf(tool=tool_link("-0.5")), "robot.model",
                            ["link 'tool'", "mass = -0.5"]),
    "nan_inertia": (arm_urdf(inertia=INERTIA.replace('"0.01"', '"nan"', 1)), "urdf",
                    ["ixx is not a valid double", "Link [l1]"]),
    "not_psd": (arm_urdf(inertia=INERTIA.replace('"0.01"', '"-0.01"', 1)), "robot.model",
                ["link 'l1'", "not positive semi-definite", "-0.01"]),
    # Izz = 0.05 > Ixx + Iyy = 0.02: no mass distribution has these moments
    "triangle": (arm_urdf(inertia=INERTIA.replace('izz="0.01"', 'izz="0.05"')), "robot.model",
                 ["link 'l1'", "I1 + I2 < I3", "0.05"]),
    # the joint would move nothing and its torque row bind nothing
    "zero_axis": (arm_urdf(axis="0 0 0"), "robot.model", ["joint 'j1'", "axis is zero"]),
    "zero_axis_prismatic": (arm_urdf(axis="0 0 0", kind="prismatic"), "robot.model",
                            ["joint 'j1'", "axis is zero"]),
    "zero_axis_continuous": (arm_urdf(axis="0 0 0", kind="continuous"), "robot.model",
                             ["joint 'j1'", "axis is zero"]),
    # j2 follows j1 without an actuator: independent joints give the wrong torques
    "mimic": (arm_urdf(mimic='<mimic joint="j1" multiplier="2" offset="0"/>'), "robot.model",
              ["mimic joints ['j2']"]),
    "floating": (arm_urdf(kind="floating"), "robot.model",
                 ["several degrees of freedom", "'j1', 'JointModelFreeFlyer'"]),
    "planar": (arm_urdf(kind="planar"), "robot.model",
               ["several degrees of freedom", "'j1', 'JointModelPlanar'"]),
    # a speed limit of 0 is a placeholder, not a limit: inf would be a guess
    "zero_velocity": (arm_urdf(velocity="0"), "robot.velocity_limits",
                      ["joints ['j1']", "velocity = [0.0]"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_urdf_is_refused_naming_field_value_and_file(case, tmp_path, capfd):
    text, field, parts = CASES[case]
    urdf = tmp_path / f"{case}.urdf"
    urdf.write_text(text)
    capfd.readouterr()
    with pytest.raises(kr.InvalidInputError) as info:
        kr.Robot.from_urdf(urdf)
    assert info.value.field == field
    message = str(info.value)
    assert message.startswith(f"{field}: ")
    assert f"{case}.urdf" in message
    for part in parts:
        assert part in message
    assert capfd.readouterr().err == ""  # urdfdom's text is in the error, not on stderr


def test_good_urdf_variants_load(tmp_path):
    """What the check must not refuse: a massless frame link, a non-unit URDF axis
    (Pinocchio normalises it), a fixed link with a valid inertia, and a zero speed
    limit when velocity limits are given."""
    cases = {"massless_frame": arm_urdf(mass="0", inertia=INERTIA.replace("0.01", "0")),
             "axis_not_unit": arm_urdf(axis="0 0 2"),
             "fixed_tool": arm_urdf(tool=tool_link("0.5"))}
    for name, text in cases.items():
        (tmp_path / f"{name}.urdf").write_text(text)
        robot = kr.Robot.from_urdf(tmp_path / f"{name}.urdf")
        assert robot.nv == 2, name
    tool = kr.Robot.from_urdf(tmp_path / "fixed_tool.urdf")
    assert tool.model.inertias[2].mass == pytest.approx(1.5)
    # Pinocchio normalised xyz = 0 0 2 to a unit axis: a rotation of θ, not 2θ
    j = kr.Robot.from_urdf(tmp_path / "axis_not_unit.urdf").model.joints[1]
    assert j.shortname() == "JointModelRevoluteUnaligned"
    (tmp_path / "v.urdf").write_text(arm_urdf(velocity="0"))
    given = kr.Robot.from_urdf(tmp_path / "v.urdf", velocity_limits=[1.0, np.inf])
    np.testing.assert_array_equal(given.velocity_limits, [1.0, np.inf])
    every = kr.Robot.from_urdf(tmp_path / "v.urdf", velocity_limits=np.inf)
    np.testing.assert_array_equal(every.velocity_limits, [np.inf, np.inf])


def _pin_model(axis=(0.0, 0.0, 1.0), mass=1.0, rot=None):
    """One-joint model built in Pinocchio (no URDF parser in between)."""
    rot = np.diag([0.01, 0.01, 0.01]) if rot is None else rot
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRevoluteUnaligned(np.asarray(axis, float)),
                         pin.SE3.Identity(), "j")
    model.appendBodyToJoint(jid, pin.Inertia(mass, np.array([0.5, 0.0, 0.0]), rot),
                            pin.SE3.Identity())
    return model


@pytest.mark.parametrize("kwargs, match", [
    ({"axis": (0.0, 0.0, 0.0)}, "joint 'j': its axis is zero"),
    # not normalised: the joint angle would be in units of 2 rad
    ({"axis": (0.0, 0.0, 2.0)}, "joint 'j': its axis has norm 2, not 1"),
    ({"mass": -2.0}, "link 'j' .*mass = -2"),
    ({"mass": float("nan")}, "mass = nan"),
    ({"rot": np.diag([0.01, 0.01, 0.03])}, r"I1 \+ I2 < I3"),
])
def test_models_are_checked_too(kwargs, match):
    model = _pin_model(**kwargs)
    with pytest.raises(kr.InvalidInputError, match=match) as info:
        kr.Robot.from_model(model, torque_limits=([-1.0], [1.0]))
    assert info.value.field == "robot.model"
    with pytest.raises(kr.InvalidInputError, match=match):  # the constructor checks too
        kr.Robot(model=model, torque_limits=(np.array([-1.0]), np.array([1.0])),
                 velocity_limits=np.array([np.inf]))
    check_model(_pin_model())  # the same model with good values passes


def test_mimic_model_is_refused():
    # Pinocchio's parser with mimic=True: j2 is a JointModelMimic (nv = 0)
    model = pin.buildModelFromXML(CASES["mimic"][0], mimic=True)
    assert model.joints[2].shortname() == "JointModelMimic"
    with pytest.raises(kr.InvalidInputError, match=r"mimic joints \['j2'\]") as info:
        kr.Robot.from_model(model, torque_limits=([-1.0], [1.0]))
    assert info.value.field == "robot.model"


def test_every_listed_robot_passes():
    for name in kr.robots.available():
        nv = kr.robots.planar2r().nv if name == "planar2r" else \
            kr.robots._erd_model(name).nv
        robot = kr.robots.load(name, torque_limits=(-np.ones(nv), np.ones(nv)), full=True)
        check_model(robot.model, source=name)
        assert robot.nv == nv


def test_lock_and_payload_results_are_checked(monkeypatch):
    panda = kr.robots.load("panda", full=True)
    arm = panda.lock({"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.03})
    check_model(arm.model)
    # the lock result goes through the check: a broken reduced model is refused
    real = pin.buildReducedModel

    def broken(*args):
        model = real(*args)
        model.inertias[1] = pin.Inertia(-1.0, np.zeros(3), np.eye(3) * 0.01)
        return model

    monkeypatch.setattr(pin, "buildReducedModel", broken)
    with pytest.raises(kr.InvalidInputError, match="panda_joint1.*mass = -1"):
        panda.lock({"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.03})
    monkeypatch.undo()
    ur5 = kr.robots.ur5()
    for kwargs, match in [
        ({"mass": -1.0}, "robot.payload.mass"),
        # diag(1, 1, 3): positive definite, but no rigid body has these moments
        ({"mass": 1.0, "inertia": np.diag([1.0, 1.0, 3.0])}, r"I1 \+ I2 < I3"),
        ({"mass": 0.0, "inertia": np.eye(3)}, "mass = 0 but rotational inertia"),
        ({"mass": 1.0, "inertia": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}, "semi-definite"),
    ]:
        with pytest.raises(kr.InvalidInputError, match=match) as info:
            ur5.with_payload("tool0", **kwargs)
        assert info.value.field.startswith("robot.payload.")
    heavy = ur5.with_payload("tool0", 2.0, inertia=np.diag([0.01, 0.02, 0.025]))
    check_model(heavy.model)


def test_velocity_placeholders_on_every_joint_are_no_limits():
    """example-robot-data's double pendulum writes effort = velocity = 0 on every
    joint (a URDF without limits): with torque limits given it loads, unlimited."""
    robot = kr.robots.load("double_pendulum", torque_limits=([-3.0, -2.0], [3.0, 2.0]))
    np.testing.assert_array_equal(robot.velocity_limits, [np.inf, np.inf])


PROBLEM = """
[robot]
urdf = "{urdf}"
[path]
kind = "line"
start = [0.2, 0.1]
end = [1.0, -0.5]
[target]
s = 0.9
sd_min = 0.2
sd_max = 0.5
{extra}
"""


@pytest.mark.parametrize("case, field, extra, code", [
    ("negative_mass", "robot.model", "", 2),
    ("nan_mass", "robot.urdf", "", 2),
    ("zero_axis", "robot.model", "", 2),
    ("zero_velocity", "limits.joint_velocity", "", 2),
    ("zero_velocity", None, "[limits]\njoint_velocity = [1.0, 2.0]", 0),
    ("zero_velocity", None, '[limits]\njoint_velocity = "none"', 0),
])
def test_cli_check_names_the_field(case, field, extra, code, tmp_path, capsys):
    from kinoreach.app.cli import main

    (tmp_path / "arm.urdf").write_text(CASES[case][0])
    toml = tmp_path / "p.toml"
    toml.write_text(PROBLEM.format(urdf="arm.urdf", extra=extra))
    assert main(["check", "--json", str(toml)]) == code
    doc = json.loads(capsys.readouterr().out)
    if code:
        assert doc["field"] == field and doc["exit_code"] == 2
        assert "arm.urdf" in doc["message"]
    else:
        assert doc["valid"] is True
