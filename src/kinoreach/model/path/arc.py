"""A circular arc of the planar 2R arm's tip, mapped to joints by inverse kinematics."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..._util.validation import as_scalar, as_vector
from ...errors import InvalidInputError
from .base import Array, Path


class PlanarArc(Path):
    """A circular arc of a planar 2R arm's end effector, mapped to joints by IK.

    The tip moves on ``p(θ) = center + radius (cos θ, sin θ)`` with θ going linearly
    from ``theta_start`` to ``theta_end`` as s goes from 0 to 1. Inverse kinematics
    uses the closed form with the chosen elbow branch (``elbow = +1``: q2 > 0,
    ``-1``: q2 < 0); the derivatives are exact: q' = J⁻¹ p' and
    q'' = J⁻¹ (p'' − J̇(q, q') q').
    """

    def __init__(self, lengths: ArrayLike, center: ArrayLike, radius: float,
                 theta_start: float, theta_end: float, elbow: int = 1) -> None:
        self.lengths = as_vector(lengths, "lengths", 2)
        self.center = as_vector(center, "path.center", 2)
        self.radius = as_scalar(radius, "path.radius", positive=True)
        self.theta_start = as_scalar(theta_start, "path.theta_start")
        self.theta_end = as_scalar(theta_end, "path.theta_end")
        if elbow not in (1, -1):
            raise InvalidInputError(f"path.elbow: must be +1 or -1, got {elbow!r}")
        self.elbow = elbow
        self.nv = 2
        l1, l2 = self.lengths
        th = np.linspace(self.theta_start, self.theta_end, 721)
        r = np.linalg.norm(self.center[None, :] + self.radius * np.c_[np.cos(th), np.sin(th)],
                           axis=1)
        lo, hi = abs(l1 - l2), l1 + l2
        margin = 1e-6 * hi
        if np.any(r > hi - margin) or np.any(r < lo + margin):
            raise InvalidInputError(
                f"path: the arc leaves the reachable annulus [{lo:.4g}, {hi:.4g}] of the arm "
                f"(tip distance ranges over [{r.min():.4g}, {r.max():.4g}])", field="path")
        # the branch: the continuous polar angle equals arctan2 at s = 0
        self._branch_offset = 0.0
        p0, _, _ = self._tip(np.zeros(1))
        th0 = np.array([self.theta_start])
        self._branch_offset = float(
            2 * np.pi * np.round((np.arctan2(p0[0, 1], p0[0, 0])
                                  - self._polar_angle(p0, th0)[0]) / (2 * np.pi)))

    def _theta(self, s: Array) -> Array:
        return self.theta_start + (self.theta_end - self.theta_start) * s

    def _tip(self, s: Array) -> tuple[Array, Array, Array]:
        w = self.theta_end - self.theta_start
        th = self._theta(s)
        c, sn = np.cos(th), np.sin(th)
        p = self.center + self.radius * np.stack([c, sn], axis=1)
        dp = self.radius * w * np.stack([-sn, c], axis=1)
        ddp = -self.radius * w * w * np.stack([c, sn], axis=1)
        return p, dp, ddp

    def _polar_angle(self, p: Array, th: Array) -> Array:
        """The polar angle of the tip p(θ), continuous in θ (no 2π jump where the
        tip crosses the −x axis), on the branch of ``arctan2`` at θ = theta_start.

        If the origin is not inside the circle (|c| ≥ r), c · p > 0 on the arc and
        the angle is arg c + atan2(c × p, c · p); if it is inside (|c| < r),
        p e^{−iθ} = r + c e^{−iθ} has a positive real part and the angle is
        θ + arg(p e^{−iθ}). Both arguments stay in (−π/2, π/2): no branch cut.
        """
        cx, cy = self.center
        if np.hypot(cx, cy) >= self.radius:
            phi = np.arctan2(cy, cx) + np.arctan2(cx * p[:, 1] - cy * p[:, 0],
                                                  cx * p[:, 0] + cy * p[:, 1])
        else:
            c, sn = np.cos(th), np.sin(th)
            phi = th + np.arctan2(p[:, 1] * c - p[:, 0] * sn, p[:, 0] * c + p[:, 1] * sn)
        return phi + self._branch_offset

    def _ik(self, p: Array, th: Array) -> Array:
        l1, l2 = self.lengths
        x, y = p[:, 0], p[:, 1]
        c2 = np.clip((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
        q2 = self.elbow * np.arccos(c2)
        raw = np.arctan2(y, x)
        # keep arctan2's value and add whole turns so that q1 is continuous along s
        turns = np.round((self._polar_angle(p, th) - raw) / (2 * np.pi))
        q1 = raw + 2 * np.pi * turns - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        return np.stack([q1, q2], axis=1)

    def _jacobian(self, q: Array) -> Array:
        l1, l2 = self.lengths
        s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
        s12, c12 = np.sin(q[:, 0] + q[:, 1]), np.cos(q[:, 0] + q[:, 1])
        J = np.empty((q.shape[0], 2, 2))
        J[:, 0, 0] = -l1 * s1 - l2 * s12
        J[:, 0, 1] = -l2 * s12
        J[:, 1, 0] = l1 * c1 + l2 * c12
        J[:, 1, 1] = l2 * c12
        return J

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        p, dp, ddp = self._tip(s)
        q = self._ik(p, self._theta(s))
        J = self._jacobian(q)
        dq = np.linalg.solve(J, dp[..., None])[..., 0]
        l1, l2 = self.lengths
        w1 = dq[:, 0]
        w12 = dq[:, 0] + dq[:, 1]
        c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
        c12, s12 = np.cos(q[:, 0] + q[:, 1]), np.sin(q[:, 0] + q[:, 1])
        # J̇ q' for the 2R arm: the tip acceleration due to q' alone
        jdot_dq = np.stack([-l1 * c1 * w1 * w1 - l2 * c12 * w12 * w12,
                            -l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12], axis=1)
        ddq = np.linalg.solve(J, (ddp - jdot_dq)[..., None])[..., 0]
        return q, np.asarray(dq, dtype=float), np.asarray(ddq, dtype=float)

    def _q(self, s: Array) -> Array:
        return self._ik(self._tip(s)[0], self._theta(s))

    def _dq(self, s: Array) -> Array:
        return self.evaluate(s)[1]

    def _ddq(self, s: Array) -> Array:
        return self.evaluate(s)[2]


