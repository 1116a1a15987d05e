"""The check every robot model passes before kinoreach uses it.

A URDF or a :class:`pinocchio.Model` can describe a robot no rigid body could be:
urdfdom drops an inertial whose mass is ``nan`` and the link becomes massless, a
joint whose axis is ``0 0 0`` moves nothing and its torque row binds nothing. Each
gives a wrong answer without any error, so :func:`check_model` refuses them. It runs
on every :class:`~kinoreach.Robot` (built from a URDF file, a model, a catalogue name,
by ``lock`` or ``with_payload``) and raises one :class:`InvalidInputError` naming the
joint or link, the field and the value.

Rules
-----
1. At least one joint moves (``nv >= 1``).
2. Every joint is revolute, continuous (Pinocchio's unbounded revolute,
   ``nq = 2``) or prismatic, about a principal or any other axis. Mimic joints
   (coupled, no own actuator), floating, planar, spherical, helical and
   composite joints are refused: kinoreach models an arm of independent
   one-degree-of-freedom joints, and treating a coupled joint as free would give
   the wrong torques.
3. Every joint's motion subspace ``S`` (its column of the local Jacobian) is
   finite and unit: a revolute joint turns about a unit axis, a prismatic one
   slides along one. A zero ``S`` (URDF ``<axis xyz="0 0 0"/>``) moves nothing;
   a non-unit one scales the joint's units.
4. Every joint placement is finite.
5. Every link's mass, centre of mass and rotational inertia are finite and the
   mass is ``>= 0``; a link with zero mass must have zero rotational inertia (a
   frame link such as ``world``: rotational inertia is ∫ r² dm, so it cannot be
   there without mass). The links are the bodies Pinocchio keeps per frame: the
   link a joint drives, and each link fixed to it (whose inertia Pinocchio merged
   into the joint's body and also keeps on the fixed joint's frame).
6. Every moving joint's body (the sum of its links, what the dynamics use) is
   either massless (mass 0 and rotational inertia 0: the joint carries nothing,
   e.g. a gripper finger without an inertial) or has mass ``> 0`` and a
   rotational inertia about its centre of mass that is symmetric positive
   semi-definite and meets the triangle inequality of its principal moments,
   ``I1 + I2 >= I3`` for every order, within :data:`INERTIA_RTOL` of the trace.
   Semi-definite, not definite: point masses and thin rods are the limits real
   models use. The rule is on the body and not on every link because physically
   consistent inertias add up to consistent ones, while exporters write links
   (e.g. a 1 g antenna) that break it by amounts the body never sees.

7. Every mass is at most :data:`MAX_MASS`, every centre of mass and joint placement
   within :data:`MAX_LENGTH` of its frame, every rotational inertia at most
   :data:`MAX_INERTIA`: far beyond any manipulator, and far below where the
   dynamics overflow (a mass of 1.8e308 kg gave NaN gravity torques).

Rules 5, 6 and 7 apply to a payload too (:func:`check_rigid_body`). urdfdom's
messages on a load go into the same error (``parser_text``); a load during which
urdfdom reported an ``Error`` is refused by :func:`check_parser_text`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InvalidInputError

#: relative tolerance of the inertia rules (5, 6): negative eigenvalues and
#: triangle-inequality defects up to this fraction of the trace are rounding
INERTIA_RTOL = 1e-9

#: how far the norm of a joint's motion subspace may be from 1 (rule 3); Pinocchio
#: normalises URDF axes, so a correct model is unit to rounding
AXIS_ATOL = 1e-9

#: Pinocchio joint kinds kinoreach supports (rule 2)
SUPPORTED_JOINTS = frozenset({
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
})


def check_model(model: pin.Model, *, source: str = "model", field: str = "robot.model",
                parser_text: str = "") -> None:
    """Raise :class:`InvalidInputError` unless ``model`` meets rules 1-6.

    Parameters
    ----------
    model
        The Pinocchio model.
    source
        What the model came from, for the message (e.g. ``"urdf 'arm.urdf'"``).
    field
        The ``field`` of the error.
    parser_text
        What the URDF parser printed while loading it; appended to the message.
    """
    try:
        _check_names(model, source, field)
        _check_joints(model, source, field)
        _check_links(model, source, field)
    except InvalidInputError as exc:
        detail = " ".join(parser_text.split())
        if not detail:
            raise
        raise InvalidInputError(f"{exc} (parser: {detail})", field=exc.field) from exc


def _check_names(model: pin.Model, source: str, field: str) -> None:
    """Every joint and frame name must be text: urdfdom keeps bytes that are not UTF-8,
    which Python cannot read back."""
    for what, names in (("joint", lambda: list(model.names)),
                        ("frame", lambda: [f.name for f in model.frames])):
        try:
            names()
        except UnicodeDecodeError as exc:
            raise InvalidInputError(f"{field}: {source} has a {what} name that is not UTF-8 "
                                    f"text ({exc.reason} at byte {exc.start})",
                                    field=field) from exc


def check_parser_text(text: str, source: str, field: str = "urdf") -> None:
    """Raise :class:`InvalidInputError` if urdfdom reported an ``Error`` on a load
    that still returned a model: it then dropped part of the file (an inertial with
    mass ``nan`` or ``inf``, say, leaving the link massless)."""
    if "error" in text.lower():
        raise InvalidInputError(
            f"{field}: {source} has errors the parser skipped (parser: "
            f"{' '.join(text.split())})", field=field)


#: the bounds of rule 7 (kg, m, kg·m²)
MAX_MASS, MAX_LENGTH, MAX_INERTIA = 1e6, 1e3, 1e8


def _check_size(mass: float, com: ArrayLike, rot: np.ndarray, what: str, field: str) -> None:
    """Rule 7 for one body."""
    far = float(np.abs(np.asarray(com, dtype=float)).max(initial=0.0))
    big = float(np.abs(rot).max(initial=0.0))
    for value, bound, name in ((mass, MAX_MASS, "mass"), (far, MAX_LENGTH, "centre of mass"),
                               (big, MAX_INERTIA, "rotational inertia")):
        if value > bound:
            raise InvalidInputError(f"{field}: {what} has a {name} of {value:g}, beyond "
                                    f"{bound:g} (no manipulator's)", field=field)


def check_rigid_body(mass: float, com: ArrayLike, rotational: ArrayLike, *, what: str,
                     field: str, consistent: bool = True) -> None:
    """Raise :class:`InvalidInputError` unless the body (``mass``, centre of mass
    ``com``, rotational inertia about it ``rotational``) meets rule 5 and, if
    ``consistent``, rule 6.

    ``what`` names the body in the message ("urdf 'arm.urdf', link 'l1'"). The
    tolerances are relative to the trace of ``rotational``.
    """
    rot = np.asarray(rotational, dtype=float)
    if not (np.isfinite(mass) and np.all(np.isfinite(com)) and np.all(np.isfinite(rot))):
        raise InvalidInputError(
            f"{field}: {what} has non-finite inertial values: mass = {mass}, com = "
            f"{np.asarray(com, dtype=float).tolist()}, inertia = {rot.tolist()}", field=field)
    if mass < 0:
        raise InvalidInputError(f"{field}: {what} has mass = {mass:g} < 0", field=field)
    _check_size(mass, com, rot, what, field)
    tol = INERTIA_RTOL * abs(float(np.trace(rot)))
    if mass == 0:
        if np.abs(rot).max() > tol:
            raise InvalidInputError(
                f"{field}: {what} has mass = 0 but rotational inertia {rot.tolist()}; a "
                "body without mass has none (give its mass, or zero inertia for a frame)",
                field=field)
        return
    if not consistent:
        return
    if np.abs(rot - rot.T).max() > tol:
        raise InvalidInputError(
            f"{field}: {what} has a non-symmetric inertia {rot.tolist()}", field=field)
    moments = np.linalg.eigvalsh(0.5 * (rot + rot.T))  # ascending
    if moments[0] < -tol:
        raise InvalidInputError(
            f"{field}: {what} has an inertia that is not positive semi-definite "
            f"(principal moments {moments.tolist()})", field=field)
    if moments[0] + moments[1] < moments[2] - tol:
        raise InvalidInputError(
            f"{field}: {what} has principal moments {moments.tolist()} with I1 + I2 < I3 "
            "(the triangle inequality of a rigid body's inertia)", field=field)


def _check_joints(model: pin.Model, source: str, field: str) -> None:
    """Rules 1-4."""
    if model.nv == 0:
        raise InvalidInputError(
            f"{field}: {source} has no movable joints (nv = 0; its joints "
            "are all fixed); kinoreach needs at least one revolute or prismatic joint",
            field=field)
    joints = list(enumerate(model.joints))[1:]
    mimic = [model.names[k] for k, j in joints if j.shortname() == "JointModelMimic"]
    if mimic:
        raise InvalidInputError(
            f"{field}: {source} has mimic joints {mimic} (coupled to another joint, "
            "without an actuator of their own); kinoreach models independent joints: "
            "remove the <mimic> element to make the joint independent, then fix it "
            "with robot.lock if it should not move", field=field)
    several = [(model.names[k], j.shortname()) for k, j in joints
               if not (j.nv == 1 and j.nq in (1, 2))]
    if several:
        raise InvalidInputError(
            f"{field}: {source} has joints with several degrees of freedom "
            f"{several} (floating, planar or spherical); kinoreach needs a fixed-base arm "
            "with revolute, prismatic or continuous joints", field=field)
    other = [(model.names[k], j.shortname()) for k, j in joints
             if j.shortname() not in SUPPORTED_JOINTS]
    if other:
        raise InvalidInputError(
            f"{field}: {source} has joints of unsupported kinds {other}; kinoreach "
            "supports revolute, continuous and prismatic joints", field=field)
    for k in range(1, model.njoints):
        placement = model.jointPlacements[k]
        if not (np.all(np.isfinite(placement.rotation))
                and np.all(np.isfinite(placement.translation))):
            raise InvalidInputError(
                f"{field}: {source}, joint {model.names[k]!r} has a non-finite placement "
                f"(origin xyz = {placement.translation.tolist()})", field=field)
        if np.abs(placement.translation).max() > MAX_LENGTH:  # rule 7
            raise InvalidInputError(
                f"{field}: {source}, joint {model.names[k]!r} is placed "
                f"{np.abs(placement.translation).max():g} m from its parent, beyond "
                f"{MAX_LENGTH:g}", field=field)
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    for k, j in joints:
        jac = np.asarray(pin.getJointJacobian(model, data, k, pin.ReferenceFrame.LOCAL))
        s = jac.reshape(6, -1)[:, j.idx_v]  # (6,) when nv = 1
        norm = float(np.linalg.norm(s))
        if not np.isfinite(norm) or abs(norm - 1.0) > AXIS_ATOL:
            what = "is zero: the joint moves nothing" if norm == 0 else \
                f"has norm {norm:g}, not 1"
            raise InvalidInputError(
                f"{field}: {source}, joint {model.names[k]!r}: its axis {what} (motion "
                f"subspace S = {_axis_text(s)}); give a non-zero <axis xyz=...>",
                field=field)


def _axis_text(s: ArrayLike) -> str:
    """``S`` as linear and angular parts."""
    v = np.asarray(s, dtype=float)
    return f"linear {v[:3].tolist()}, angular {v[3:].tolist()}"


def _check_links(model: pin.Model, source: str, field: str) -> None:
    """Rules 5 and 6."""
    frames = list(model.frames)
    fixed: list[list[int]] = [[] for _ in range(model.njoints)]
    driven: dict[int, str] = {}  # joint -> the first body frame on it (the link it drives)
    child: dict[int, str] = {}  # fixed-joint frame -> the body frame it carries
    for i, f in enumerate(frames):
        if f.type == pin.FrameType.FIXED_JOINT:
            fixed[f.parentJoint].append(i)
        elif f.type == pin.FrameType.BODY:
            driven.setdefault(int(f.parentJoint), str(f.name))
            child.setdefault(int(f.parentFrame), str(f.name))
    for k in range(model.njoints):
        body = model.inertias[k]
        own = body.toDynamicParameters().copy()  # linear in the inertia: parts subtract
        for i in fixed[k]:
            part = frames[i].inertia
            check_rigid_body(part.mass, part.lever, part.inertia, field=field,
                             what=f"{source}, link {child.get(i, frames[i].name)!r}",
                             consistent=False)
            own -= frames[i].placement.act(part).toDynamicParameters()
        if k == 0:
            continue  # the base: fixed to the world, no joint carries it
        link = f"link {driven.get(k, model.names[k])!r} (joint {model.names[k]!r})"
        # of the link the joint drives, only the mass is recovered without rounding
        # trouble; the body check below covers its inertia
        if not np.isfinite(own[0]) or own[0] < -INERTIA_RTOL * max(body.mass, 1.0):
            raise InvalidInputError(
                f"{field}: {source}, {link} has mass = {own[0]:g}", field=field)
        what = link if not fixed[k] else \
            f"the body of joint {model.names[k]!r} ({link} and the links fixed to it)"
        check_rigid_body(body.mass, body.lever, body.inertia, what=f"{source}, {what}",
                         field=field)
