"""A circular arc of the planar 2R arm's tip, mapped to joints by inverse kinematics."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..._util.validation import as_scalar, as_vector
from ...errors import InvalidInputError
from .base import Array, Path

#: how far inside its reachable annulus the tip must stay, relative to l1 + l2: on the
#: annulus' circles (and at the shoulder) the Jacobian is singular and q' = J⁻¹ p' is
#: unbounded
REACH_MARGIN = 1e-6


def _check_reach(lengths: Array, center: Array, radius: float, theta_start: float,
                 theta_end: float) -> None:
    """Raise :class:`InvalidInputError` naming the s where the tip of the arc comes
    within the margin of a singular circle of the 2R arm (r = l1 + l2 stretched,
    r = |l1 − l2| folded, the shoulder r = 0 when l1 = l2), found in closed form."""
    l1, l2 = float(lengths[0]), float(lengths[1])
    lo, hi = abs(l1 - l2), l1 + l2
    margin = REACH_MARGIN * hi
    exit_ = _first_exit(center, radius, theta_start, theta_end, lo + margin, hi - margin)
    if exit_ is None:
        return
    s, theta, r, outer = exit_
    annulus = f"the reachable annulus [{lo:.4g}, {hi:.4g}] of the arm"
    where = f"(theta = {theta:.7g}, tip distance {r:.6g} from the shoulder)"
    if s == 0.0:  # the arc starts outside (or on the margin)
        side = "beyond its outer" if outer else "inside its inner"
        raise InvalidInputError(
            f"path: the arc starts outside {annulus}, at s = 0 {where}: {side} circle, where "
            f"the arm is singular; the tip must stay {margin:.3g} inside the annulus",
            field="path")
    if outer:
        what = (f"reaches the outer circle r = l1 + l2 = {hi:.6g}, where the arm is "
                "stretched (q2 = 0, a singularity)")
    elif lo == 0.0:
        what = ("passes through the shoulder, the arm's base singularity (l1 = l2: q1 is "
                "undefined there)")
    else:
        what = (f"reaches the inner circle r = |l1 - l2| = {lo:.6g}, where the arm is "
                "folded (q2 = ±pi, a singularity)")
    raise InvalidInputError(
        f"path: the arc leaves {annulus} at s = {s:.7g} {where}: it {what}; the tip must "
        f"stay {margin:.3g} inside the annulus", field="path")


def _first_exit(center: Array, radius: float, theta_start: float, theta_end: float,
                r_lo: float, r_hi: float) -> tuple[float, float, float, bool] | None:
    """``(s, θ, r, outer)`` at the first s ∈ [0, 1] where the tip distance r(θ) from the
    shoulder is at most ``r_lo`` or at least ``r_hi`` (``outer``: the latter), or None.

    On the circle r(θ)² = A + B cos(θ − φ) with A = |c|² + R², B = 2 R |c| and
    φ = arg c, so r(θ) = b where cos(θ − φ) = (b² − A) / B: θ = φ ± arccos(·) + 2πk.
    The first such θ along the arc, if the arc starts inside, is where it leaves.
    """
    cx, cy = float(center[0]), float(center[1])
    r0 = float(np.hypot(cx + radius * np.cos(theta_start), cy + radius * np.sin(theta_start)))
    if not r_lo < r0 < r_hi:
        return 0.0, theta_start, r0, r0 >= r_hi
    span = theta_end - theta_start
    big_a, big_b = cx * cx + cy * cy + radius * radius, 2.0 * radius * float(np.hypot(cx, cy))
    if span == 0.0 or big_b == 0.0:  # a point, or a circle about the shoulder: r constant
        return None
    phi, d = float(np.arctan2(cy, cx)), float(np.sign(span))
    best: tuple[float, float, bool] | None = None
    for bound, outer in ((r_lo, False), (r_hi, True)):
        x = (bound * bound - big_a) / big_b
        if abs(x) > 1.0:
            continue  # the circle never reaches r = bound
        alpha = float(np.arccos(x))
        for target in (phi + alpha, phi - alpha):
            travel = float(np.mod(d * (target - theta_start), 2.0 * np.pi))
            if travel <= abs(span) and (best is None or travel < best[0]):
                best = (travel, bound, outer)
    if best is None:
        return None
    travel, bound, outer = best
    return travel / abs(span), theta_start + d * travel, bound, outer


class PlanarArc(Path):
    """A circular arc of a planar 2R arm's end effector, mapped to joints by IK.

    The tip moves on ``p(θ) = center + radius (cos θ, sin θ)`` with θ going linearly
    from ``theta_start`` to ``theta_end`` as s goes from 0 to 1. Inverse kinematics
    uses the closed form with the chosen elbow branch (``elbow = +1``: q2 > 0,
    ``-1``: q2 < 0); the derivatives are exact: q' = J⁻¹ p' and
    q'' = J⁻¹ (p'' − J̇(q, q') q').

    The tip must stay inside the arm's reachable annulus |l1 − l2| < r < l1 + l2 (r
    its distance from the shoulder), :data:`REACH_MARGIN` · (l1 + l2) away from its
    circles, where the arm is singular; the first s where the arc leaves it is found
    in closed form and named in the :class:`InvalidInputError` (field ``path``).
    """

    def __init__(self, lengths: ArrayLike, center: ArrayLike, radius: float,
                 theta_start: float, theta_end: float, elbow: int = 1) -> None:
        self.lengths = as_vector(lengths, "lengths", 2)
        self.center = as_vector(center, "path.center", 2)
        self.radius = as_scalar(radius, "path.radius", positive=True)
        self.theta_start = as_scalar(theta_start, "path.theta_start")
        self.theta_end = as_scalar(theta_end, "path.theta_end")
        if elbow not in (1, -1):
            raise InvalidInputError(f"path.elbow: must be +1 or -1, got {elbow!r}",
                                    field="path.elbow")
        self.elbow = elbow
        self.nv = 2
        _check_reach(self.lengths, self.center, self.radius, self.theta_start, self.theta_end)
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


