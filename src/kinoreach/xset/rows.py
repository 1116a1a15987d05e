"""The affine rows of eq. (1): lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k, k = 0 … K − 1.

The torque rows come first (the path dynamics, bounded by the torque limits; with a
payload of uncertain mass, :mod:`kinoreach.model.payload`, the rows of both ends of its
mass range, m_lo's then m_hi's); joint acceleration limits add the rows
(M, C, g) = (q'_i, q''_i, 0) with bounds [a_min,i, a_max,i] (q̈ = q' s̈ + q'' ṡ²). Every formula of
:mod:`~kinoreach.xset.candidates` is written for these rows; this module holds the
rows themselves (:class:`AffineRows`), the scale of their zero-inertia test and their
per-row affine form in y = ṡ² (:func:`affine_coefficients`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from .._util.rows import row_max
from ..model.dynamics import DynamicsSlope, PathSample
from ..model.limits import ConstantTorqueLimit, JointAccelerationLimit, TorqueLimit

__all__ = ["AffineRows", "affine_coefficients", "inertia_scale", "row_end", "row_name",
           "row_values",
           "signed_terms"]

Array = NDArray[np.float64]


class AffineRows(TorqueLimit):
    """The rows lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k of eq. (1), k = 0 … K − 1.

    Rows 0 … nv − 1 are the torque rows (the path dynamics and ``torque``), followed,
    with a payload of uncertain mass, by nv rows of the dynamics at its heaviest
    (``other``, bounded by the same ``torque``: :attr:`n_torque` rows in all); each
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
    other
        ``other(s)``: the path sample of the robot with the payload at its heaviest
        (:class:`kinoreach.xset.payload.PayloadEnd`), or None without a payload range.
    """

    def __init__(self, torque: TorqueLimit, accel: Sequence[JointAccelerationLimit],
                 nv: int, other: Callable[[Array], PathSample] | None = None) -> None:
        self.torque = torque
        self.accel = tuple(accel)
        self.nv = nv
        self.other = other
        self.n_blocks = len(self.accel)
        #: number of torque rows: nv, or 2 nv with a payload range (both ends)
        self.n_torque = nv * (1 if other is None else 2)
        self.n_rows = self.n_torque + nv * self.n_blocks
        self.is_constant = torque.is_constant
        #: ``(start, stop)`` of each group of rows, or None for the torque rows alone
        self.groups: tuple[tuple[int, int], ...] | None = (
            tuple((k, k + nv) for k in range(0, self.n_rows, nv))
            if self.n_rows > nv else None)
        self.a_min = (np.concatenate([a.a_min for a in self.accel]) if self.accel
                      else np.empty(0))
        self.a_max = (np.concatenate([a.a_max for a in self.accel]) if self.accel
                      else np.empty(0))
        if isinstance(torque, ConstantTorqueLimit):
            ends = self.n_torque // nv
            self.tau_min = np.concatenate([torque.tau_min] * ends + [self.a_min]) \
                if self.n_rows > nv else torque.tau_min
            self.tau_max = np.concatenate([torque.tau_max] * ends + [self.a_max]) \
                if self.n_rows > nv else torque.tau_max

    def sample(self, smp: PathSample) -> PathSample:
        """The K rows of ``smp``: M = [M, (M at m_hi), q', …], C = [C, (C at m_hi),
        q'', …], g = [g, (g at m_hi), 0, …]."""
        if self.n_rows == self.nv:
            return smp
        b = self.n_blocks
        M, C, g = [smp.M], [smp.C], [smp.g]
        if self.other is not None:
            heavy = self.other(smp.s)
            M.append(heavy.M)
            C.append(heavy.C)
            g.append(heavy.g)
        return PathSample(s=smp.s, q=smp.q, dq=smp.dq, ddq=smp.ddq,
                          M=np.concatenate(M + [smp.dq] * b, axis=1),
                          C=np.concatenate(C + [smp.ddq] * b, axis=1),
                          g=np.concatenate(g + [np.zeros((len(smp), self.nv * b))], axis=1))

    def slope(self, smp: PathSample, d_smp: DynamicsSlope, dddq: Array) -> DynamicsSlope:
        """d/ds of the rows of :meth:`sample` from d/ds of M, C, g and ``dddq`` = q'''
        (the closed form's; a payload range is evaluated numerically, never here)."""
        if self.other is not None:
            raise NotImplementedError("AffineRows.slope with a payload range")
        if not self.accel:
            return d_smp
        b = self.n_blocks
        return DynamicsSlope(M=np.concatenate([d_smp.M] + [smp.ddq] * b, axis=1),
                             C=np.concatenate([d_smp.C] + [dddq] * b, axis=1),
                             g=np.concatenate([d_smp.g, np.zeros((len(smp), self.nv * b))],
                                              axis=1))

    def bounds(self, q: Array, dq: Array) -> tuple[Array, Array]:
        lo, hi = self.torque.bounds(q, dq)
        if self.n_rows == self.nv:
            return lo, hi
        ends = self.n_torque // self.nv
        shape = (q.shape[0], self.a_min.shape[0])
        return (np.concatenate([np.broadcast_to(lo, q.shape)] * ends
                               + [np.broadcast_to(self.a_min, shape)], axis=1),
                np.concatenate([np.broadcast_to(hi, q.shape)] * ends
                               + [np.broadcast_to(self.a_max, shape)], axis=1))

    def nominal(self) -> tuple[Array, Array]:
        lo, hi = self.torque.nominal()
        ends = self.n_torque // self.nv
        return (np.concatenate([lo] * ends + [self.a_min]),
                np.concatenate([hi] * ends + [self.a_max]))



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



def row_values(rows: AffineRows, smp: PathSample, sd: Array, sdd: Array
               ) -> tuple[Array, Array, Array]:
    """``(value, lo, hi)`` of every row of eq. (1) at the states (s, ṡ, s̈) of a sample,
    each ``(n, K)``: M_k s̈ + C_k ṡ² + g_k and its bounds (torque rows, of both ends of a
    payload mass range, then joint accelerations): what a built trajectory must hold."""
    rs = rows.sample(smp)
    value = rs.M * sdd[:, None] + rs.C * (sd * sd)[:, None] + rs.g
    lo, hi = rows.bounds(smp.q, smp.dq * sd[:, None])
    return value, np.broadcast_to(lo, value.shape), np.broadcast_to(hi, value.shape)


def row_end(rows: AffineRows, k: int) -> int | None:
    """The end of a payload mass range (0: m_lo, 1: m_hi) whose torque row ``k`` of
    :class:`AffineRows` is, or None for a joint acceleration row."""
    return k // rows.nv if k < rows.n_torque else None


def row_name(rows: AffineRows, k: int, joint_names: Sequence[str],
             ends: tuple[str, str] | None = None) -> str:
    """Row ``k`` of :class:`AffineRows` in words: ``"torque of elbow_joint"`` (``"... at
    5 kg"`` for an end of a payload mass range) or ``"acceleration of elbow_joint"``."""
    nv, end = rows.nv, row_end(rows, k)
    joint = joint_names[k % nv] if joint_names else f"joint {k % nv}"
    if end is None:
        return f"acceleration of {joint}"
    return f"torque of {joint}" + ("" if ends is None else f" at {ends[end]}")
