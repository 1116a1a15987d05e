"""The affine rows of eq. (1): lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k, k = 0 … K − 1.

The torque rows come first (the path dynamics, bounded by the torque limits); joint
acceleration limits add the rows (M, C, g) = (q'_i, q''_i, 0) with bounds
[a_min,i, a_max,i] (q̈ = q' s̈ + q'' ṡ²). Every formula of
:mod:`~kinoreach.xset.candidates` is written for these rows; this module holds the
rows themselves (:class:`AffineRows`), the scale of their zero-inertia test and their
per-row affine form in y = ṡ² (:func:`affine_coefficients`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .._util.rows import row_max
from ..model.dynamics import DynamicsSlope, PathSample
from ..model.limits import ConstantTorqueLimit, JointAccelerationLimit, TorqueLimit

__all__ = ["AffineRows", "affine_coefficients", "inertia_scale", "signed_terms"]

Array = NDArray[np.float64]


class AffineRows(TorqueLimit):
    """The rows lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k of eq. (1), k = 0 … K − 1.

    Rows 0 … nv − 1 are the torque rows (the path dynamics and ``torque``); each
    :class:`~kinoreach.model.limits.JointAccelerationLimit` of ``accel`` adds nv rows
    (q'_i, q''_i, 0) with bounds [a_min,i, a_max,i]. :meth:`sample` gives the K rows
    of a path sample (its ``M``, ``C``, ``g`` are ``(n, K)``; ``q``, ``dq`` stay the
    joints'), :meth:`bounds` their bounds, so that every function of this module taking
    a sample and a torque limit works on the rows. Zero inertia is judged within each
    group of rows (the torque rows against max_j |M_j|, each acceleration block against
    max_j |q'_j|): :attr:`groups`. Without acceleration limits :meth:`sample` returns the
    sample itself and :meth:`bounds` the torque limits' own arrays.

    The pair tolerances (:data:`~kinoreach.tolerances.BETA_SAMPLE_RTOL`,
    :data:`~kinoreach.tolerances.ALPHA_RTOL`, the problem's β floor) stay relative to
    the largest row: rows in N·m and in rad/s² have |M| of similar size for arms.

    Parameters
    ----------
    torque
        The torque limits.
    accel
        The joint acceleration limits (each of nv joints).
    nv
        Number of joints.
    """

    def __init__(self, torque: TorqueLimit, accel: Sequence[JointAccelerationLimit],
                 nv: int) -> None:
        self.torque = torque
        self.accel = tuple(accel)
        self.nv = nv
        self.n_blocks = len(self.accel)
        self.n_rows = nv * (1 + self.n_blocks)
        self.is_constant = torque.is_constant
        #: ``(start, stop)`` of each group of rows, or None for the torque rows alone
        self.groups: tuple[tuple[int, int], ...] | None = (
            tuple((k * nv, (k + 1) * nv) for k in range(1 + self.n_blocks))
            if self.accel else None)
        self.a_min = (np.concatenate([a.a_min for a in self.accel]) if self.accel
                      else np.empty(0))
        self.a_max = (np.concatenate([a.a_max for a in self.accel]) if self.accel
                      else np.empty(0))
        if isinstance(torque, ConstantTorqueLimit):
            self.tau_min = np.concatenate([torque.tau_min, self.a_min]) if self.accel \
                else torque.tau_min
            self.tau_max = np.concatenate([torque.tau_max, self.a_max]) if self.accel \
                else torque.tau_max

    def sample(self, smp: PathSample) -> PathSample:
        """The K rows of ``smp``: M = [M, q', …], C = [C, q'', …], g = [g, 0, …]."""
        if not self.accel:
            return smp
        b = self.n_blocks
        return PathSample(s=smp.s, q=smp.q, dq=smp.dq, ddq=smp.ddq,
                          M=np.concatenate([smp.M] + [smp.dq] * b, axis=1),
                          C=np.concatenate([smp.C] + [smp.ddq] * b, axis=1),
                          g=np.concatenate([smp.g, np.zeros((len(smp), self.nv * b))], axis=1))

    def slope(self, smp: PathSample, d_smp: DynamicsSlope, dddq: Array) -> DynamicsSlope:
        """d/ds of the rows of :meth:`sample` from d/ds of M, C, g and ``dddq`` = q'''."""
        if not self.accel:
            return d_smp
        b = self.n_blocks
        return DynamicsSlope(M=np.concatenate([d_smp.M] + [smp.ddq] * b, axis=1),
                             C=np.concatenate([d_smp.C] + [dddq] * b, axis=1),
                             g=np.concatenate([d_smp.g, np.zeros((len(smp), self.nv * b))],
                                              axis=1))

    def bounds(self, q: Array, dq: Array) -> tuple[Array, Array]:
        lo, hi = self.torque.bounds(q, dq)
        if not self.accel:
            return lo, hi
        shape = (q.shape[0], self.a_min.shape[0])
        return (np.concatenate([np.broadcast_to(lo, q.shape),
                                np.broadcast_to(self.a_min, shape)], axis=1),
                np.concatenate([np.broadcast_to(hi, q.shape),
                                np.broadcast_to(self.a_max, shape)], axis=1))

    def nominal(self) -> tuple[Array, Array]:
        lo, hi = self.torque.nominal()
        return np.concatenate([lo, self.a_min]), np.concatenate([hi, self.a_max])



def inertia_scale(absM: Array, groups: tuple[tuple[int, int], ...] | None) -> Array:
    """max |M_j| over each row's group (:attr:`AffineRows.groups`), the scale of the
    zero-inertia test: ``(n, 1)`` for one group, else ``(n, K)``."""
    if groups is None:
        return row_max(absM)[:, None]
    return np.concatenate([np.repeat(row_max(absM[:, a:b])[:, None], b - a, axis=1)
                           for a, b in groups], axis=1)


def signed_terms(sample: PathSample, tau_min: Array, tau_max: Array
                 ) -> tuple[Array, Array, Array]:
    """``(σ, τ^{σ}, τ^{−σ})`` per row: σ_i = sign M_i (+1 at M_i = 0) and the bound each
    side of the row meets (:mod:`~kinoreach.xset.candidates`, U_i and L_i)."""
    sigma = np.where(sample.M >= 0.0, 1.0, -1.0)
    tau_hi = np.where(sigma > 0, tau_max, tau_min)
    tau_lo = np.where(sigma > 0, tau_min, tau_max)
    return sigma, tau_hi, tau_lo



def affine_coefficients(M: Array, C: Array, g: Array, tau_min: Array | float,
                        tau_max: Array | float, active: NDArray[np.bool_] | None = None
                        ) -> tuple[Array, Array, Array, Array]:
    """``(aD, bD, aA, bA)``: the per-row candidates of eqs. (2)–(3) as affine functions
    of y = ṡ², D_i = aD_i + bD_i y and A_i = aA_i + bA_i y.

    Row i, lo_i ≤ M_i s̈ + C_i y + g_i ≤ hi_i, gives s̈ = (τ − g_i − C_i y) / M_i with
    τ = lo_i for D_i and hi_i for A_i where M_i ≥ 0, swapped where M_i < 0; so
    aD = (τ_lo − g) / M, aA = (τ_hi − g) / M and bD = bA = −C / M. Rows that are not
    ``active`` (zero inertia, :data:`~kinoreach.tolerances.ZERO_INERTIA_RTOL`) give
    D_i = −inf, A_i = inf (aD = −inf, aA = inf, b = 0); without ``active`` every row
    is divided by its M (the caller handles M = 0). The arrays broadcast together.
    """
    pos = M >= 0.0
    t_lo = np.where(pos, tau_min, tau_max)
    t_hi = np.where(pos, tau_max, tau_min)
    if active is None:
        b = -C / M
        return (t_lo - g) / M, b, (t_hi - g) / M, b
    Mi = np.where(active, M, 1.0)
    b = np.where(active, -C / Mi, 0.0)
    return (np.where(active, (t_lo - g) / Mi, -np.inf), b,
            np.where(active, (t_hi - g) / Mi, np.inf), b)

