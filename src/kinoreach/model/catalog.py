"""A catalogue of ready robots: the paper's UR5, a planar 2R arm, and every robot
shipped by ``example-robot-data``."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._util.validation import as_vector
from ..errors import InvalidInputError, UnknownRobotError
from .robot import Gravity, Robot, gravity_motion

#: UR5 joint torque limits from the manufacturer (N·m), as used in the paper.
UR5_TORQUE_LIMITS = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


def available() -> list[str]:
    """Names :func:`load` loads: the built-ins and the fixed-base robots of
    example-robot-data (its floating-base robots — humanoids, quadrupeds, drones —
    are refused by :func:`load` and not listed). A few, e.g. ``"double_pendulum"``,
    have no effort limits in their URDF and need ``torque_limits=``."""
    return sorted({"planar2r", "ur5", *_fixed_base_names()})


def _fixed_base_names() -> list[str]:
    """example-robot-data robots whose loader does not add a floating base."""
    from example_robot_data.robots_loader import ROBOTS

    return [n for n, loader in ROBOTS.items() if not getattr(loader, "free_flyer", True)]


#: the gripper joints of the catalogue's arms, locked by :func:`load` (MoveIt users
#: plan for the arm; the fingers are held at the middle of their range)
ARM_GRIPPERS: dict[str, tuple[str, ...]] = {
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
    "panda_collision": ("panda_finger_joint1", "panda_finger_joint2"),
    "z1": ("jointGripper",),
    "talos_arm": ("gripper_left_joint",),
}


def load(name: str, *, gravity: Gravity = True,
         torque_limits: tuple[ArrayLike, ArrayLike] | None = None,
         velocity_limits: ArrayLike | None = None, full: bool = False) -> Robot:
    """Load a robot by name.

    ``"ur5"`` gives :func:`ur5`, ``"planar2r"`` the default :func:`planar2r`; any
    other name is looked up in example-robot-data (e.g. ``"ur10"``, ``"xarm7"``,
    ``"panda"``, ``"kinova"`` — a Kinova Jaco 2 with three continuous joints), with
    torque limits from its URDF; :func:`available` lists them.

    Parameters
    ----------
    gravity
        True (the model's, −9.81 m/s² along the base z axis), False, or a vector
        ``[gx, gy, gz]`` in the base frame (wall or ceiling mounts).
    torque_limits
        ``(tau_min, tau_max)`` replacing the robot's own limits; needed for a robot
        whose URDF has zero or missing effort limits (e.g. ``"double_pendulum"``).
    velocity_limits
        Joint speed limits replacing the robot's own.
    full
        An arm with a gripper (:data:`ARM_GRIPPERS`: ``"panda"``, ``"z1"``, ...) loads
        as the arm, its gripper joints locked at the middle of their range (the robot's
        :attr:`~kinoreach.Robot.locked` says which); ``full=True`` keeps them (the
        limits given are then for every joint).

    Raises
    ------
    UnknownRobotError
        The name is not known.
    InvalidInputError
        The robot has a floating base (``robot.name``), or no usable effort limits
        and ``torque_limits`` is not given (the message names ``robot.torque_limits``),
        or the limits are invalid.
    """
    if not isinstance(name, str):
        raise UnknownRobotError(f"robot.name: expected a string, got {name!r}", field="robot.name")
    if name == "ur5":
        return ur5(gravity=gravity, torque_limits=torque_limits,
                   velocity_limits=velocity_limits)
    if name == "planar2r":
        extra: dict[str, object] = {}
        if torque_limits is not None:
            extra["torque_limits"] = torque_limits
        if velocity_limits is not None:
            extra["velocity_limits"] = velocity_limits
        return planar2r(gravity=gravity, **extra)  # type: ignore[arg-type]
    import example_robot_data as erd

    if name not in erd.robots_loader.ROBOTS:
        raise UnknownRobotError(
            f"robot.name: unknown robot {name!r}; known: {', '.join(available())}", field="robot.name"
        )
    if name not in _fixed_base_names():
        raise InvalidInputError(
            f"robot.name: {name!r} of example-robot-data has a floating base; kinoreach "
            f"needs a fixed-base arm, one of: {', '.join(available())}", field="robot.name")
    model = _erd_model(name)
    grip = () if full else ARM_GRIPPERS.get(name, ())
    whole = Robot.from_model(model, None if grip else torque_limits,
                             None if grip else velocity_limits, gravity=gravity, name=name,
                             source=f"example-robot-data robot {name!r}")
    if not grip:
        return whole
    lo, hi = whole.position_limits
    mid = {j: float(0.5 * (lo[i] + hi[i])) for i, j in enumerate(whole.joint_names) if j in grip}
    arm = whole.lock(mid)
    if torque_limits is not None or velocity_limits is not None:  # given for the arm's joints
        from dataclasses import replace

        tl = arm.torque_limits if torque_limits is None else torque_limits
        vl = arm.velocity_limits if velocity_limits is None else velocity_limits
        arm = replace(arm, torque_limits=tl, velocity_limits=vl)  # type: ignore[arg-type]
    return arm


def _erd_model(name: str) -> pin.Model:
    """A fresh copy of example-robot-data's model ``name`` (the caller may change it)."""
    return pin.Model(_cached_erd_model(name))


@cache
def _cached_erd_model(name: str) -> pin.Model:
    """example-robot-data's kinematic and dynamic model of ``name``, once per process.

    ``example_robot_data.load`` also builds the visual and collision models, reading
    every mesh (1.5 s for the UR10, 1000 times the URDF itself); kinoreach uses only
    the model. A loader that only parses its URDF and SRDF (the base class's
    ``__init__``, a URDF, no floating base) is replayed here without the meshes:
    ``pin.buildModelFromUrdf`` as ``RobotWrapper.BuildFromURDF`` calls it, then
    ``readParamsFromSrdf`` as the loader does (tests compare ``saveToString`` with
    ``erd.load`` for every such robot). Other loaders go through ``erd.load``.
    """
    from os.path import join

    import example_robot_data as erd
    from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

    loader = erd.robots_loader.ROBOTS[name]
    if not _model_only(loader, RobotLoader):
        return erd.load(name).model
    df_path = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_path = loader.model_path if loader.model_path is not None else getModelPath(df_path)
    model = pin.buildModelFromUrdf(join(model_path, df_path), False)
    if loader.srdf_filename:
        readParamsFromSrdf(model, join(model_path, loader.path, loader.srdf_subpath,
                                       loader.srdf_filename),
                           False, loader.has_rotor_parameters, loader.ref_posture)
    return model


def _model_only(loader: Any, base: Any) -> bool:
    """True if ``loader`` builds its model the base RobotLoader way from a URDF without
    a floating base (so its model can be built without the meshes)."""
    return (loader.__init__ is base.__init__ and bool(loader.urdf_filename)
            and not loader.sdf_filename and not loader.free_flyer)


def ur5(*, gravity: Gravity = True, torque_limits: tuple[ArrayLike, ArrayLike] | None = None,
        velocity_limits: ArrayLike | None = None) -> Robot:
    """The UR5 of example-robot-data with the manufacturer's torque limits
    (150, 150, 150, 28, 28, 28 N·m), as in the paper's Section VI, unless
    ``torque_limits`` (and ``velocity_limits``) are given."""
    model = _erd_model("ur5")
    limits = (-UR5_TORQUE_LIMITS, UR5_TORQUE_LIMITS) if torque_limits is None else torque_limits
    return Robot.from_model(model, limits, velocity_limits, gravity=gravity, name="ur5")


def planar2r(
    lengths: ArrayLike = (1.0, 1.0),
    masses: ArrayLike = (1.0, 1.0),
    *,
    gravity: Gravity = True,
    torque_limits: tuple[ArrayLike, ArrayLike] | ArrayLike = (20.0, 10.0),
    velocity_limits: ArrayLike = (np.inf, np.inf),
) -> Robot:
    """The two-link planar arm of the paper's Fig. 1, built in Pinocchio.

    Both joints turn about the z axis; the arm moves in the x–y plane and gravity
    (``gravity=True``) acts along −y (9.81 m/s²; a vector ``[gx, gy, gz]`` replaces
    it). Link ``k`` is a uniform thin rod of length ``l_k`` and
    mass ``m_k``: centre of mass at ``l_k/2`` along the link's x axis and rotational
    inertia ``m_k l_k² / 12`` about its centre (about z; the same about y, and a
    negligible ``1e-9·m_k l_k²`` about the rod's own axis to keep the inertia positive
    definite). Link 2 is attached at the tip of link 1.

    ``torque_limits`` is either symmetric magnitudes ``(t1, t2)`` or a pair
    ``(tau_min, tau_max)`` of arrays.
    """
    lengths = as_vector(lengths, "lengths", 2)
    masses = as_vector(masses, "masses", 2)
    if np.any(lengths <= 0):
        raise InvalidInputError(f"lengths: must be > 0, got {lengths.tolist()}")
    if np.any(masses <= 0):
        raise InvalidInputError(f"masses: must be > 0, got {masses.tolist()}")
    try:
        tl = np.asarray(torque_limits, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"torque_limits: expected (t1, t2) or (min, max) of 2 values each, got "
            f"{torque_limits!r}") from exc
    if tl.shape == (2,):
        if np.any(tl <= 0):
            raise InvalidInputError(f"torque_limits: must be > 0, got {tl.tolist()}")
        limits = (-tl, tl)
    elif tl.shape == (2, 2):
        limits = (tl[0], tl[1])
    else:
        raise InvalidInputError(f"torque_limits: expected (t1, t2) or (min, max), got {tl.tolist()}")

    model = pin.Model()
    model.name = "planar2r"
    parent, parent_frame = 0, 0
    placement = pin.SE3.Identity()
    for k in range(2):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{k + 1}")
        # a joint frame and a body frame per link, so that frame algorithms (e.g.
        # pin.buildReducedModel in Robot.lock) find each frame's parent
        parent_frame = model.addJointFrame(jid, parent_frame)
        m, l = masses[k], lengths[k]
        i_rod = m * l * l / 12.0
        inertia = pin.Inertia(m, np.array([l / 2.0, 0.0, 0.0]),
                              np.diag([1e-9 * m * l * l, i_rod, i_rod]))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        model.addBodyFrame(f"link{k + 1}", jid, pin.SE3.Identity(), parent_frame)
        parent = jid
        placement = pin.SE3(np.eye(3), np.array([l, 0.0, 0.0]))
    model.addFrame(pin.Frame("tip", parent, parent_frame, placement, pin.FrameType.OP_FRAME))
    model.lowerPositionLimit = np.full(2, -4 * np.pi)
    model.upperPositionLimit = np.full(2, 4 * np.pi)
    model.gravity = gravity_motion(gravity, pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3)))
    return Robot(model=model, torque_limits=limits,
                 velocity_limits=np.asarray(velocity_limits, dtype=float), name="planar2r")


def kinematic(n: int, *, velocity: ArrayLike, acceleration: ArrayLike | None = None,
              names: list[str] | tuple[str, ...] | None = None,
              position: tuple[ArrayLike, ArrayLike] | None = None) -> Robot:
    """A robot known by its joint limits alone, as TOTG's and ``contopptraj``'s users
    have one: ``n`` revolute joints without mass, so its path dynamics vanish and the
    joint velocity and acceleration limits are all that bound a motion.

    Its torques are zero and its torque limits (±1, bound by nothing) only keep the
    rows of eq. (1) well defined; a problem on it applies ``velocity`` and
    ``acceleration`` (per joint, ``inf`` for none) as its robot's own limits.

    Parameters
    ----------
    n
        Number of joints.
    velocity, acceleration
        Joint speed and acceleration limits (rad/s, rad/s²), ``n`` values each.
    names
        Joint names (default ``joint1`` … ``joint<n>``), e.g. a MoveIt file's.
    position
        ``(q_min, q_max)``; unlimited by default.
    """
    from .._util.validation import as_int

    n = as_int(n, "n", 1, 64)
    names = tuple(names) if names is not None else tuple(f"joint{k + 1}" for k in range(n))
    if len(names) != n or not all(isinstance(x, str) and x for x in names) \
            or len(set(names)) != n:
        raise InvalidInputError(f"names: expected {n} distinct joint names, got {names!r:.80}",
                                field="names")
    vel = as_vector(velocity, "velocity", n, finite=False)
    acc = None if acceleration is None else as_vector(acceleration, "acceleration", n,
                                                      finite=False)
    model = pin.Model()
    model.name = "kinematic"
    parent, parent_frame = 0, 0
    for k, name in enumerate(names):
        parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3.Identity(), name)
        # a joint frame and a body frame per link: pin.buildReducedModel (Robot.lock)
        # looks up every frame's parent
        parent_frame = model.addJointFrame(parent, parent_frame)
        model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
        parent_frame = model.addBodyFrame(f"link{k + 1}", parent, pin.SE3.Identity(),
                                          parent_frame)
    if position is not None:
        model.lowerPositionLimit = as_vector(position[0], "position.min", n)
        model.upperPositionLimit = as_vector(position[1], "position.max", n)
    else:
        model.lowerPositionLimit = np.zeros(n)  # lower == upper: unlimited (Robot)
        model.upperPositionLimit = np.zeros(n)
    model.gravity = pin.Motion.Zero()
    return Robot(model=model, torque_limits=(-np.ones(n), np.ones(n)), velocity_limits=vel,
                 name="kinematic", joint_names=names, acceleration_limits=acc)
