"""A rigid payload fixed to a frame (:meth:`kinoreach.Robot.with_payload`): one known
mass, or a mass known only to lie in an interval [m_lo, m_hi].

Why the two ends of the interval are enough. The payload's centre of mass c is fixed
and its rotational inertia about c is m · I₁ (I₁ given per unit of mass; zero for a
point mass), so its spatial inertia is m times a fixed one. The recursive Newton–Euler
algorithm is linear in the bodies' spatial inertias, so at every joint state
(q, q̇, q̈) the joint torques are affine in m, and so are the path dynamics of
Section II: M(s), C(s) and g(s) of M(s) s̈ + C(s) ṡ² + g(s) = τ. A torque row
τ_min,i ≤ M_i s̈ + C_i ṡ² + g_i ≤ τ_max,i (eq. (1)) is then, at one state and one s̈,
an affine function of m between two bounds that do not depend on m (constant limits,
a torque–speed curve and a callable of (q, q̇) alike): it holds for every mass of the
interval exactly when it holds at m_lo and at m_hi. The robust constraint set X is the
intersection of the two ends' sets: both ends' torque rows at once in D(x) and A(x)
(eqs. (2)–(4)), and in C_u every pair of them, across the ends too (eq. (7)). No mass
inside the interval is sampled. A speed limit follows the same rule where it is affine
in m (the kinetic energy: evaluated at both ends, the tighter bound kept); limits of the
path alone (joint velocity, end-effector speed, curves) do not depend on m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._util.validation import as_scalar, as_vector
from ..errors import InvalidInputError
from ..tolerances import PAYLOAD_INERTIA_ATOL
from .check import check_rigid_body

Array = NDArray[np.float64]

__all__ = ["PayloadRange", "payload_model", "payload_range"]


@dataclass(frozen=True, eq=False)
class PayloadRange:
    """A payload whose mass is known only to lie in ``[mass[0], mass[1]]``.

    Attributes
    ----------
    frame
        The frame it is fixed to.
    mass
        ``(m_lo, m_hi)`` in kg, ``0 <= m_lo < m_hi``.
    com
        Its centre of mass in the frame's coordinates (m).
    inertia
        Its rotational inertia about the centre of mass per unit of mass, in the
        frame's axes (m², i.e. kg·m² per kg; zero for a point mass).
    models
        The robot's Pinocchio model with the payload at m_lo and at m_hi: the
        robot's :attr:`~kinoreach.Robot.model` is the first.
    """

    frame: str
    mass: tuple[float, float]
    com: Array
    inertia: Array
    models: tuple[pin.Model, pin.Model] = field(repr=False)

    def labels(self) -> tuple[str, str]:
        """The ends as outputs name them: ``("0 kg", "5 kg")``, with as many digits as
        tell them apart (``("2 kg", "2.0000001 kg")``)."""
        for digits in range(6, 18):
            lo, hi = (f"{m:.{digits}g} kg" for m in self.mass)
            if lo != hi:
                break
        return lo, hi

    def describe(self) -> dict[str, object]:
        """A JSON-ready description (result files, :meth:`kinoreach.Problem.describe`)."""
        return {"frame": self.frame, "mass": list(self.mass), "com": self.com.tolist(),
                "inertia_per_kg": self.inertia.tolist()}


def _rotational(inertia: ArrayLike | None) -> Array:
    """A 3×3 symmetric positive semi-definite matrix (zero if None)."""
    if inertia is None:
        return np.zeros((3, 3))
    try:
        rot = np.asarray(inertia, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"robot.payload.inertia: expected a 3x3 matrix, got {inertia!r:.80}",
            field="robot.payload.inertia") from exc
    if rot.shape != (3, 3) or not np.all(np.isfinite(rot)) \
            or np.abs(rot - rot.T).max() > PAYLOAD_INERTIA_ATOL \
            or np.linalg.eigvalsh(0.5 * (rot + rot.T)).min() < -PAYLOAD_INERTIA_ATOL:
        raise InvalidInputError(
            "robot.payload.inertia: expected a finite symmetric positive semi-definite "
            f"3x3 matrix, got {rot.tolist()}", field="robot.payload.inertia")
    return 0.5 * (rot + rot.T)


def _frame_joint(model: pin.Model, frame: object, robot_name: str) -> int:
    """The parent joint of ``frame`` (checked: it exists and is not fixed to the base)."""
    if not isinstance(frame, str) or not model.existFrame(frame):
        names = [f.name for f in model.frames]
        raise InvalidInputError(
            f"robot.payload.frame: no frame {frame!r} in {robot_name!r}; frames: "
            f"{', '.join(names[-8:])} ...", field="robot.payload.frame")
    joint = int(model.frames[model.getFrameId(frame)].parentJoint)
    if joint == 0:
        raise InvalidInputError(
            f"robot.payload.frame: {frame!r} is fixed to the base (universe); a payload "
            "there does not load any joint", field="robot.payload.frame")
    return joint


def _loaded(model: pin.Model, frame: str, mass: float, com: Array, rot: Array) -> pin.Model:
    """A copy of ``model`` with the body (mass, com, rot) added to ``frame``'s parent
    joint (moved there with the frame's placement)."""
    out = pin.Model(model)
    fr = out.frames[out.getFrameId(frame)]
    joint = int(fr.parentJoint)
    out.inertias[joint] = out.inertias[joint] + fr.placement.act(pin.Inertia(mass, com, rot))
    return out


def payload_model(model: pin.Model, frame: str, mass: float, com: ArrayLike,
                  inertia: ArrayLike | None, robot_name: str) -> pin.Model:
    """A copy of ``model`` with a rigid payload of one known ``mass`` fixed to ``frame``
    (``inertia``: about its centre of mass, kg·m²; see :meth:`kinoreach.Robot.with_payload`)."""
    _frame_joint(model, frame, robot_name)
    m = as_scalar(mass, "robot.payload.mass", nonnegative=True)
    c = as_vector(com, "robot.payload.com", 3)
    rot = _rotational(inertia)
    check_rigid_body(m, c, rot, what=f"the payload on {frame!r}", field="robot.payload.inertia")
    return _loaded(model, frame, m, c, rot)


def payload_range(model: pin.Model, frame: str, mass: object, com: ArrayLike,
                  inertia: ArrayLike | None, robot_name: str) -> PayloadRange:
    """The :class:`PayloadRange` of a payload of mass in ``mass = (m_lo, m_hi)`` fixed to
    ``frame`` (``inertia``: about its centre of mass per unit of mass, m²)."""
    _frame_joint(model, frame, robot_name)
    try:
        lo_hi = [float(m) for m in mass]  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"robot.payload.mass: expected a mass or (m_lo, m_hi) in kg, "
                                f"got {mass!r:.60}", field="robot.payload.mass") from exc
    if len(lo_hi) != 2:
        raise InvalidInputError(f"robot.payload.mass: expected (m_lo, m_hi), got {len(lo_hi)} "
                                f"values {lo_hi}", field="robot.payload.mass")
    lo = as_scalar(lo_hi[0], "robot.payload.mass", nonnegative=True)
    hi = as_scalar(lo_hi[1], "robot.payload.mass", nonnegative=True)
    if not lo < hi:
        raise InvalidInputError(
            f"robot.payload.mass: expected m_lo < m_hi, got ({lo:g}, {hi:g}); give one "
            "number for a known mass", field="robot.payload.mass")
    c = as_vector(com, "robot.payload.com", 3)
    unit = _rotational(inertia)
    check_rigid_body(1.0, c, unit, what=f"the payload on {frame!r} (per kg)",
                     field="robot.payload.inertia")
    return PayloadRange(frame=frame, mass=(lo, hi), com=c, inertia=unit,
                        models=(_loaded(model, frame, lo, c, lo * unit),
                                _loaded(model, frame, hi, c, hi * unit)))
