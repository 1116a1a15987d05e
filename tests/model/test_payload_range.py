"""Robot.with_payload with a mass range: the two end models, what is refused, and the
limits that follow the payload's mass (kinoreach.model.payload, kinoreach.xset.payload)."""

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr
from kinoreach.errors import InvalidInputError
from kinoreach.model.limits import KineticEnergyLimit, SpeedLimit, TorqueSpeedCurve

Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
COM = (0.0, 0.1, 0.05)
UNIT = np.diag([1e-3, 2e-3, 1.5e-3])  # rotational inertia per kg (m²)
#: the paper's UR5 line with a payload of ``mass`` at the tool, as a problem file
PROBLEM = """[robot]
name = "ur5"
payload = {{ frame = "tool0", mass = {mass}, com = [0, 0.1, 0.05] }}
[path]
kind = "line"
start = [1.5708, 1.5708, 1.0472, 2.0944, -1.5708, -1.0472]
end = [0, 0, 0, 0, 0, 0]
[target]
s = 0.9
sd_min = 0.5
sd_max = 1.4
"""


@pytest.fixture(scope="module")
def ur5():
    return kr.robots.ur5()


def test_the_ends_are_the_fixed_payload_models(ur5):
    """The range's models are the one-mass models at m_lo and m_hi (inertia scaled by
    the mass); the robot's own model is the light end; the robot given is unchanged."""
    rng = ur5.with_payload("tool0", mass=(1.0, 4.0), com=COM, inertia=UNIT)
    q = ur5.configuration(np.array(Q0))
    v, a = np.linspace(-1, 1, 6), np.linspace(2, -2, 6)
    for m, model in zip((1.0, 4.0), rng.payload.models):
        fixed = ur5.with_payload("tool0", m, com=COM, inertia=m * UNIT).model
        assert np.allclose(pin.rnea(model, model.createData(), q, v, a),
                           pin.rnea(fixed, fixed.createData(), q, v, a), rtol=1e-13, atol=1e-12)
    assert rng.model is rng.payload.models[0]
    assert ur5.payload is None and ur5.model.inertias[6].mass < 1.0
    assert rng.payload.labels() == ("1 kg", "4 kg")


def test_torques_are_affine_in_the_mass(ur5):
    """The reason two ends suffice: τ(m) at a joint state is affine in m."""
    q, v, a = np.array([Q0]), np.array([np.linspace(-1, 1, 6)]), np.array([np.linspace(2, -2, 6)])
    tau = [ur5.with_payload("tool0", m, com=COM, inertia=m * UNIT).inverse_dynamics(q, v, a)[0]
           for m in (0.0, 1.5, 5.0)]
    assert np.allclose(tau[1], tau[0] + 0.3 * (tau[2] - tau[0]), rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("mass, field", [((3.0, 1.0), "robot.payload.mass"),
                                         ((-1.0, 2.0), "robot.payload.mass"),
                                         ((0.0, 1.0, 2.0), "robot.payload.mass"),
                                         ((0.0, float("nan")), "robot.payload.mass"),
                                         (("a", 1.0), "robot.payload.mass")])
def test_bad_ranges_name_the_field(ur5, mass, field):
    with pytest.raises(InvalidInputError) as exc:
        ur5.with_payload("tool0", mass=mass)
    assert exc.value.field == field


def test_a_second_range_and_a_lock_after_one_are_refused(ur5):
    rng = ur5.with_payload("tool0", mass=(0.0, 2.0))
    with pytest.raises(InvalidInputError, match="one range"):
        rng.with_payload("tool0", mass=(0.0, 1.0))
    with pytest.raises(InvalidInputError, match="before adding a payload range"):
        rng.lock({"wrist_3_joint": 0.0})
    both = rng.with_payload("wrist_2_link", 1.0)  # a known payload is added to both ends
    assert [m.inertias[5].mass - rng.payload.models[k].inertias[5].mass
            for k, m in enumerate(both.payload.models)] == pytest.approx([1.0, 1.0])


def test_kinetic_energy_holds_at_both_ends_other_speed_limits_unchanged(ur5):
    """A kinetic-energy cap (affine in the mass) is the tighter of both ends' bounds;
    joint velocity limits do not depend on the mass."""
    path = kr.JointLine(Q0, np.zeros(6))
    s = np.linspace(0, 1, 51)
    ends = [kr.Problem(ur5.with_payload("tool0", m, com=COM), path,
                       extra_limits=[KineticEnergyLimit(20.0)]) for m in (0.0, 5.0)]
    rob = kr.Problem(ur5.with_payload("tool0", mass=(0.0, 5.0), com=COM), path,
                     extra_limits=[KineticEnergyLimit(20.0)])
    curves = [p.limit_curves(s)["kinetic_energy"] for p in (*ends, rob)]
    assert np.allclose(curves[2], np.minimum(curves[0], curves[1]), rtol=1e-9)
    assert not np.allclose(curves[0], curves[1], rtol=1e-3)  # the mass matters here
    assert np.allclose(rob.limit_curves(s)["joint_velocity"],
                       ends[0].limit_curves(s)["joint_velocity"], rtol=1e-12)


def test_a_speed_limit_that_does_not_say_how_it_depends_on_the_mass_is_refused(ur5):
    class Mine(SpeedLimit):
        name = "mine"
        n_upper = 1

        def upper_sq(self, model, data, sample):
            return np.full((len(sample), 1), 4.0)

    path = kr.JointLine(Q0, np.zeros(6))
    kr.Problem(ur5, path, extra_limits=[Mine()])  # fine without a range
    with pytest.raises(InvalidInputError) as exc:
        kr.Problem(ur5.with_payload("tool0", mass=(0.0, 5.0)), path, extra_limits=[Mine()])
    assert "payload" in str(exc.value) and "Mine" in str(exc.value)
    assert exc.value.field == "limits"


def test_a_torque_speed_curve_holds_at_both_ends(ur5):
    """State-dependent torque bounds do not depend on the mass: the rows of both ends
    are bounded by the same curve, C_u below both nominal ones."""
    path = kr.JointLine(Q0, np.zeros(6))
    curve = TorqueSpeedCurve(ur5.torque_limits[1], np.full(6, 6.0))
    s = np.linspace(0.05, 0.95, 7)
    cu = [kr.Problem(r, path, torque_limits=curve, joint_velocity_limits=None).velocity_limit(s)
          for r in (ur5.with_payload("tool0", 0.0, com=COM),
                    ur5.with_payload("tool0", 5.0, com=COM),
                    ur5.with_payload("tool0", mass=(0.0, 5.0), com=COM))]
    assert np.all(cu[2] <= np.minimum(cu[0], cu[1]) * (1 + 1e-6))
    assert np.all(cu[2] >= np.minimum(cu[0], cu[1]) * (1 - 0.2))


def test_inverse_dynamics_matches_the_path_dynamics(ur5):
    """Robot.inverse_dynamics (RNEA) gives the path dynamics' τ = M s̈ + C ṡ² + g."""
    problem = kr.Problem(ur5, kr.JointLine(Q0, np.zeros(6)), joint_velocity_limits=None)
    s, sd, sdd = np.array([0.2, 0.7]), np.array([1.0, 2.0]), np.array([-3.0, 4.0])
    smp = problem.sample(s)
    tau = ur5.inverse_dynamics(smp.q, smp.dq * sd[:, None],
                               smp.dq * sdd[:, None] + smp.ddq * (sd * sd)[:, None])
    assert np.allclose(tau, problem.torques(smp, sd, sdd), rtol=1e-9, atol=1e-9)
    with pytest.raises(InvalidInputError) as exc:
        ur5.inverse_dynamics(smp.q, smp.dq[:, :5], smp.dq)
    assert exc.value.field == "dq"


def test_problem_file_mass_range(tmp_path):
    """``payload = { mass = [lo, hi] }`` in a problem file builds the range; a reversed
    one is refused naming the field."""
    from kinoreach.io.problem_file import build, load_problem_file
    from kinoreach.io.problem_schema import ProblemFileError

    good = tmp_path / "good.toml"
    good.write_text(PROBLEM.format(mass="[0.0, 5.0]"))
    built = build(load_problem_file(good))
    assert built.problem.robot.payload.mass == (0.0, 5.0)
    bad = tmp_path / "bad.toml"
    bad.write_text(PROBLEM.format(mass="[5.0, 1.0]"))
    with pytest.raises(ProblemFileError) as exc:
        build(load_problem_file(bad))
    assert "robot.payload.mass" in str(exc.value)


def test_the_ends_are_told_apart_however_close(ur5):
    assert ur5.with_payload("tool0", mass=(2.0, 2.0000001)).payload.labels() == \
        ("2 kg", "2.0000001 kg")


def test_a_payload_the_arm_cannot_hold_names_the_joints_and_the_end(ur5):
    """0-50 kg on a UR5: X is empty at rest, and the message says which joint's torque
    at which end rest alone breaks."""
    robot = ur5.with_payload("tool0", mass=(0.0, 50.0), com=COM)
    with pytest.raises(kr.InfeasibleError, match=r"at rest the torque of \w+_joint at 50 kg is"):
        kr.reach_avoid_set(kr.Problem(robot, kr.JointLine(Q0, np.zeros(6))),
                           kr.Target(1.0, 0.0, 0.0), eps=1e-2)


def test_the_command_line_says_what_the_range_is_and_which_end_binds(tmp_path):
    import json
    import subprocess
    import sys

    problem = tmp_path / "p.toml"
    problem.write_text(PROBLEM.format(mass="[0.0, 5.0]"))
    run = subprocess.run([sys.executable, "-m", "kinoreach", "solve", str(problem), "--no-figures",
                          "--out", str(tmp_path / "out"), "--json"], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    payload = json.loads(run.stdout)["payload"]
    assert payload["mass"] == [0.0, 5.0] and payload["torques_shown_at"] == "0 kg"
    assert set(payload["binding"]) == {"upper", "lower"}
    check = subprocess.run([sys.executable, "-m", "kinoreach", "check", str(problem)],
                           capture_output=True, text=True, timeout=300)
    assert "payload 0-5 kg at tool0" in check.stdout
