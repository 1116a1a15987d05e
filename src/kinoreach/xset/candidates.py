"""Acceleration bounds D(x) ≤ s̈ ≤ A(x) and the torque maximum-velocity curve
(eqs. (1)–(4) and (7) of the paper; docs/paper_map.md, typo 2, for the garbled definitions).

Joint i gives τ_min,i ≤ M_i s̈ + C_i ṡ² + g_i ≤ τ_max,i (1). With σ_i = sign M_i
(σ_i = +1 when M_i = 0) write

    U_i = σ_i (τ_i^{σ_i} − g_i − C_i ṡ²),   L_i = σ_i (τ_i^{−σ_i} − g_i − C_i ṡ²),

where τ^{+} = τ_max and τ^{−} = τ_min. Then A_i = U_i/|M_i| and D_i = L_i/|M_i|
(paper_map.md, typo 2: the reading of the text after (1)), A = min_i A_i (2), D = max_i D_i (3).

A state admits some s̈ (D ≤ A, i.e. it lies in X') iff every pair satisfies
D_j ≤ A_i, which, multiplied by |M_i||M_j| ≥ 0, is

    G_ij = U_i |M_j| − L_j |M_i| ≥ 0      for all i, j.

G_ij has no division, is continuous through zero-inertia points, and at M_i = 0 it
reduces to the paper's state constraint τ_min,i ≤ C_i ṡ² + g_i ≤ τ_max,i. With
constant limits each G_ij is affine in y = ṡ², so the admissible ṡ² at each s is
an interval [y_lo, y_hi] given in closed form — the velocity limit curve.

Nothing here is specific to torque: every formula is written for K affine rows
lo_k ≤ M_k s̈ + C_k ṡ² + g_k ≤ hi_k (:class:`~kinoreach.xset.rows.AffineRows`). The torque rows come
first; joint acceleration limits add the rows (M, C, g) = (q'_i, q''_i, 0) with
bounds [a_min,i, a_max,i] (q̈ = q' s̈ + q'' ṡ²), whose zero-q'_i rows are the state
constraints a_min,i ≤ q''_i ṡ² ≤ a_max,i. Without them the rows are the torque rows
themselves (the same arrays, the same results).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._util.rows import row_any, row_max, row_min
from ..model.dynamics import DynamicsSlope, PathSample
from ..model.limits import ConstantTorqueLimit, StateLimit, TorqueLimit
from ..tolerances import ALPHA_RTOL, BETA_SAMPLE_RTOL, TIE_FLOOR, TIE_RTOL, ZERO_INERTIA_RTOL
from ._bisect import pair_margins, torque_sd_band_bisect, torque_sd_limit_bisect
from .rows import AffineRows, affine_coefficients, inertia_scale, signed_terms

__all__ = [  # the names of rows and _bisect stay importable from here
    "LOWER_TORQUE_COLUMNS", "AffineRows", "BoundaryColumns", "Candidates", "ColumnLayout",
    "Side", "accel_bound", "accel_bounds", "accel_candidates", "accel_candidates_point",
    "active", "affine_coefficients", "envelope", "envelope_slope", "inertia_scale", "inward",
    "one_sided_difference", "pair_margins", "tied", "torque_lower_slopes",
    "torque_pair_candidates", "torque_sd_band_bisect", "torque_sd_limit_bisect",
    "torque_sq_bounds", "torque_sq_bounds_point", "torque_sq_envelope"]

Array = NDArray[np.float64]
Side = Literal["upper", "lower"]


def _coefficients_at(sample: PathSample, sd: Array, torque: TorqueLimit
                     ) -> tuple[Array, Array, Array, Array, Array]:
    """:func:`affine_coefficients` of the rows at the states ``(sample.s, sd)`` (the
    bounds of a state-dependent limit taken there), and y = ṡ² as a column."""
    if torque.is_constant and isinstance(torque, (AffineRows, ConstantTorqueLimit)):
        tau_min, tau_max = torque.tau_min, torque.tau_max  # per row, broadcast below
    else:
        tau_min, tau_max = torque.bounds(sample.q, sample.dq * sd[:, None])
    absM = np.abs(sample.M)
    groups = torque.groups if isinstance(torque, AffineRows) else None
    active = absM > ZERO_INERTIA_RTOL * inertia_scale(absM, groups)
    return (*affine_coefficients(sample.M, sample.C, sample.g, tau_min, tau_max, active),
            (sd * sd)[:, None])


def accel_candidates(sample: PathSample, sd: Array, torque: TorqueLimit) -> tuple[Array, Array]:
    """Per-joint ``(D_i, A_i)``, each ``(n, nv)``, at the states ``(sample.s, sd)``;
    ``(-inf, inf)`` for zero-inertia joints (:data:`~kinoreach.tolerances.ZERO_INERTIA_RTOL`)."""
    aD, bD, aA, bA, y = _coefficients_at(sample, np.asarray(sd, dtype=float), torque)
    return aD + bD * y, aA + bA * y


def accel_bound(sample: PathSample, sd: Array, torque: TorqueLimit, which: Literal["D", "A"]
                ) -> Array:
    """D = max_i D_i (``which="D"``) or A = min_i A_i (``"A"``) alone at the states
    ``(sample.s, sd)``: :func:`accel_bounds` without the other bound (the same values)."""
    aD, bD, aA, bA, y = _coefficients_at(sample, np.asarray(sd, dtype=float), torque)
    return row_max(aD + bD * y) if which == "D" else row_min(aA + bA * y)


def accel_bounds(sample: PathSample, sd: Array, torque: TorqueLimit) -> tuple[Array, Array]:
    """``(D, A)`` at the states ``(sample.s, sd)``, eqs. (2)–(4).

    Outside X' the result has ``D > A`` (no admissible acceleration).
    """
    D_i, A_i = accel_candidates(sample, sd, torque)
    return row_max(D_i), row_min(A_i)  # eqs. (3), (2)


def _pair_form(a: Array, absM: Array, b: Array) -> Array:
    """``a_i |M_j| − |M_i| b_j`` for all pairs, ``(n, nv*nv)`` with column i*nv + j."""
    n = a.shape[0]
    out = (a[:, :, None] * absM[:, None, :]).reshape(n, -1)
    out -= (absM[:, :, None] * b[:, None, :]).reshape(n, -1)
    return out


def _pair_coefficients(sample: PathSample, tau_min: Array, tau_max: Array,
                       beta_floor: float) -> tuple[Array, Array, Array, Array, Array]:
    """``(α, β, tiny, u0, |M|)``: G_ij = α_ij + β_ij ṡ² for every pair (``(n, nv*nv)``),
    and the floor on |β| below which a pair is speed-independent to working precision
    (:data:`~kinoreach.tolerances.BETA_SAMPLE_RTOL` of the sample's own scale, or
    ``beta_floor``)."""
    sigma, tau_hi, tau_lo = signed_terms(sample, tau_min, tau_max)
    absM = np.abs(sample.M)
    u0 = sigma * (tau_hi - sample.g)
    l0 = sigma * (tau_lo - sample.g)
    u1 = -sigma * sample.C
    tiny = np.maximum(BETA_SAMPLE_RTOL * (row_max(np.abs(u1))[:, None]
                                          * row_max(absM)[:, None] + 1e-300), beta_floor)
    return _pair_form(u0, absM, l0), _pair_form(u1, absM, u1), tiny, u0, absM


def torque_sq_bounds(sample: PathSample, tau_min: Array, tau_max: Array,
                     beta_floor: float = 0.0) -> tuple[Array, Array]:
    """Closed-form ṡ² bounds from constant torque limits.

    Returns ``(upper, lower)``: ``upper`` has shape ``(n, nv*nv)``, one candidate
    ṡ² ≤ −α_ij/β_ij per pair with β_ij < 0 (``inf`` otherwise), so that
    ``upper.min(axis=1)`` is y_hi; ``lower`` has shape ``(n,)``, y_lo ≥ 0. Where
    some pair cannot be met at any speed (β_ij = 0 and α_ij < 0) ``lower`` is ``inf``.
    A pair with |β_ij| below :data:`~kinoreach.tolerances.BETA_SAMPLE_RTOL` of the
    sample's own scale, or below ``beta_floor`` (see
    :data:`~kinoreach.tolerances.BETA_FLOOR_RTOL`), is speed-independent.
    """
    alpha, beta, tiny, u0, absM = _pair_coefficients(sample, tau_min, tau_max, beta_floor)
    neg = beta < -tiny
    pos = beta > tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.divide(alpha, beta)
    np.negative(root, out=root)
    upper = np.where(neg, root, np.inf)
    lower = np.maximum(row_max(np.where(pos, root, 0.0)), 0.0)
    alpha_tol = ALPHA_RTOL * (row_max(np.abs(u0))[:, None] * row_max(absM)[:, None])
    flat_bad = (alpha < -alpha_tol) & ~(neg | pos)
    lower = np.where(row_any(flat_bad), np.inf, lower)
    return upper, lower


@cache
def _unordered_pairs(k: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The pairs i < j of k rows."""
    i, j = np.triu_indices(k, 1)
    return i.astype(np.intp), j.astype(np.intp)


def torque_sq_envelope(sample: PathSample, tau_min: Array, tau_max: Array,
                       beta_floor: float = 0.0) -> tuple[Array, Array]:
    """``(y_lo, y_hi)`` of :func:`torque_sq_bounds` (its ``lower`` and
    ``upper.min(axis=1)``), bit for bit, without the candidate of every ordered pair:
    β_ji = −β_ij exactly (the same two products) and α / (−β) = −(α / β), so the
    unordered pair i < j gives both of its candidates, −α_ij / β_ij and α_ji / β_ij,
    one an upper and one a lower bound by the sign of β_ij."""
    sigma, tau_hi, tau_lo = signed_terms(sample, tau_min, tau_max)
    absM = np.abs(sample.M)
    u0 = sigma * (tau_hi - sample.g)
    l0 = sigma * (tau_lo - sample.g)
    u1 = -sigma * sample.C
    m_max = row_max(absM)[:, None]
    tiny = np.maximum(BETA_SAMPLE_RTOL * (row_max(np.abs(u1))[:, None] * m_max + 1e-300),
                      beta_floor)
    alpha_tol = ALPHA_RTOL * (row_max(np.abs(u0))[:, None] * m_max)
    # the diagonal pairs (β_ii = 0): τ_max,i < τ_min,i beyond rounding
    flat_bad = row_any(u0 * absM - absM * l0 < -alpha_tol)
    i, j = _unordered_pairs(absM.shape[1])
    if not i.size:
        return np.where(flat_bad, np.inf, 0.0), np.full(absM.shape[0], np.inf)
    Mi, Mj = absM[:, i], absM[:, j]
    beta = u1[:, i] * Mj - Mi * u1[:, j]
    a_ij = u0[:, i] * Mj - Mi * l0[:, j]
    a_ji = u0[:, j] * Mi - Mj * l0[:, i]
    neg = beta < -tiny
    pos = beta > tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        r_ij = a_ij / beta
        r_ji = a_ji / beta
    upper = row_min(np.where(neg, -r_ij, np.where(pos, r_ji, np.inf)))
    lower = np.maximum(row_max(np.where(pos, -r_ij, np.where(neg, r_ji, 0.0))), 0.0)
    flat = ~(neg | pos)
    flat_bad |= row_any(flat & ((a_ij < -alpha_tol) | (a_ji < -alpha_tol)))
    return np.where(flat_bad, np.inf, lower), upper


def torque_pair_candidates(sample: PathSample, d_sample: DynamicsSlope | None,
                           rows: NDArray[np.intp], i: NDArray[np.intp], j: NDArray[np.intp],
                           tau_min: Array, tau_max: Array) -> tuple[Array, Array | None]:
    """The pair candidates −α_ij/β_ij of :func:`torque_sq_bounds` (column ``i * nv + j``)
    and their s-derivatives at the sample rows ``rows``, one pair per entry, from the
    s-derivatives of M, C, g in ``d_sample`` (None: values only). The sign pattern σ
    is held fixed, as it is on either side of a zero-inertia point; ``nan`` where
    β_ij = 0."""
    # rows i and j side by side (column 0: i, column 1: j), the same arithmetic per entry
    ij = np.stack([i, j], axis=1)
    r2 = rows[:, None]
    m = sample.M[r2, ij]
    sg = np.where(m >= 0.0, 1.0, -1.0)
    am = sg * m  # |M_i|, |M_j|
    # u0 = σ_i (τ_i^{σ_i} − g_i) and l0 = σ_j (τ_j^{−σ_j} − g_j)
    tau = np.where((sg > 0) == _FIRST_OF_PAIR, tau_max[ij], tau_min[ij])
    ul = sg * (tau - sample.g[r2, ij])
    nsg = -sg
    uu = nsg * sample.C[r2, ij]
    u0, l0, ui, uj, ami, amj = ul[:, 0], ul[:, 1], uu[:, 0], uu[:, 1], am[:, 0], am[:, 1]
    alpha = u0 * amj - l0 * ami
    beta = ui * amj - uj * ami
    flat = beta == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.where(flat, np.nan, -alpha / beta)
        if d_sample is None:
            return value, None
        dam = sg * d_sample.M[r2, ij]
        dul = nsg * d_sample.g[r2, ij]
        duu = nsg * d_sample.C[r2, ij]
        dami, damj, du0, dl0, dui, duj = dam[:, 0], dam[:, 1], dul[:, 0], dul[:, 1], \
            duu[:, 0], duu[:, 1]
        d_alpha = du0 * amj + u0 * damj - dl0 * ami - l0 * dami
        d_beta = dui * amj + ui * damj - duj * ami - uj * dami
        return value, np.where(flat, np.nan, (alpha * d_beta - d_alpha * beta) / (beta * beta))


#: which side of a pair each column of :func:`torque_pair_candidates` is (i, then j)
_FIRST_OF_PAIR = np.array([True, False])


def torque_lower_slopes(sample: PathSample, d_sample: DynamicsSlope, tau_min: Array,
                        tau_max: Array, beta_floor: float = 0.0) -> Array:
    """d/ds of the lower bound y_lo of :func:`torque_sq_bounds`: the slope of the pair
    that attains it, 0 where y_lo = 0 (no pair raises it)."""
    n, nv = sample.M.shape
    alpha, beta, tiny, _, _ = _pair_coefficients(sample, tau_min, tau_max, beta_floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.where(beta > tiny, -alpha / beta, -np.inf)
    k = root.argmax(axis=1)
    rows = np.arange(n)
    raised = np.isfinite(root[rows, k]) & (root[rows, k] > 0)
    out = np.zeros(n)
    if raised.any():
        r = rows[raised]
        out[r] = torque_pair_candidates(sample, d_sample, r, k[r] // nv, k[r] % nv, tau_min,
                                        tau_max)[1]
    return out


def accel_candidates_point(M: list[float], C: list[float], g: list[float], y: float,
                           tau_min: list[float], tau_max: list[float],
                           thresh: float | None = None) -> tuple[list[float], list[float]]:
    """Per-joint ``(D_i, A_i)`` of eqs. (2)–(3) at one state with constant limits, in
    plain Python (the integrators' hot path), with y = ṡ²: τ_min,i ≤ M_i s̈ + C_i y + g_i
    ≤ τ_max,i solved for s̈. Both are affine in y, so any y is accepted (y < 0 continues
    them smoothly past the line ṡ = 0). Joints with |M_i| ≤ ``thresh`` (default
    :data:`~kinoreach.tolerances.ZERO_INERTIA_RTOL` times max |M_i|; pass it to
    evaluate a subset of the joints) give ``(-inf, inf)``."""
    if thresh is None:
        thresh = ZERO_INERTIA_RTOL * max(abs(m) for m in M)
    D, A = [], []
    for m, c, gg, lo, hi in zip(M, C, g, tau_min, tau_max):
        if abs(m) <= thresh:
            D.append(-math.inf)
            A.append(math.inf)
            continue
        rest = gg + c * y
        if m > 0:
            A.append((hi - rest) / m)
            D.append((lo - rest) / m)
        else:
            A.append((lo - rest) / m)
            D.append((hi - rest) / m)
    return D, A


def torque_sq_bounds_point(M: list[float], C: list[float], g: list[float],
                           tau_min: list[float], tau_max: list[float],
                           beta_floor: float = 0.0) -> tuple[float, float]:
    """``(y_lo, y_hi)`` of :func:`torque_sq_bounds` at one s, in plain Python (the same
    pairs; β_ji = −β_ij, so each unordered pair is visited once, and β_ii = 0 with
    α_ii = |M_i| (τ_max,i − τ_min,i) ≥ 0 never bounds y)."""
    n = len(M)
    # σ_i (τ − g_i) and −σ_i C_i with σ_i = ±1: the products by ±1 are exact negations
    absm, u0, l0, u1 = [], [], [], []
    for m, c, gg, lo, hi in zip(M, C, g, tau_min, tau_max):
        absm.append(abs(m))
        if m >= 0:
            u0.append(hi - gg)
            l0.append(lo - gg)
            u1.append(-c)
        else:
            u0.append(-(lo - gg))
            l0.append(-(hi - gg))
            u1.append(c)
    m_max = max(absm)
    scale = max(map(abs, u1)) * m_max + 1e-300
    tiny = max(BETA_SAMPLE_RTOL * scale, beta_floor)
    alpha_tol = ALPHA_RTOL * max(map(abs, u0)) * m_max
    y_hi, y_lo = math.inf, 0.0
    for i in range(n):
        mi, u0i, l0i, u1i = absm[i], u0[i], l0[i], u1[i]
        if mi * (u0i - l0i) < -alpha_tol:  # the diagonal pair (τ_max < τ_min)
            y_lo = math.inf
        for j in range(i + 1, n):
            mj = absm[j]
            beta = u1i * mj - u1[j] * mi
            a_ij = u0i * mj - l0[j] * mi
            a_ji = u0[j] * mi - l0i * mj
            if beta < -tiny:  # (i, j) bounds y from above, (j, i) from below
                r_hi, r_lo = -a_ij / beta, a_ji / beta
            elif beta > tiny:
                r_hi, r_lo = a_ji / beta, -a_ij / beta
            else:
                if a_ij < -alpha_tol or a_ji < -alpha_tol:
                    y_lo = math.inf
                continue
            if r_hi < y_hi:
                y_hi = r_hi
            if r_lo > y_lo:
                y_lo = r_lo
    return y_lo, y_hi


# ------------------------------------------------------------ candidate columns of X
def one_sided_difference(f0: Array, f1: Array, f2: Array, h: float | Array) -> Array:
    """Second-order one-sided difference (−3 f(s) + 4 f(s + h) − f(s + 2h)) / (2h)
    (a left difference for h < 0)."""
    return (-3.0 * f0 + 4.0 * f1 - f2) / (2.0 * h)


def envelope(cols: Array, side: Side) -> Array:
    """C_u² = min of the candidates (``upper``) or C_l² = max (``lower``), per row."""
    return row_min(cols) if side == "upper" else row_max(cols)


def inward(c: Any, side: Side, delta: Any) -> Any:
    """The curve δ inside the boundary ``c`` of X: C_u − δ (``upper``), C_l + δ
    (``lower``); Algorithm 2's start (l. 21) and its offset stretches."""
    return c - delta if side == "upper" else c + delta


def active(cols: Array, side: Side) -> NDArray[np.intp]:
    """Index of the candidate attaining :func:`envelope` in each row."""
    return cols.argmin(axis=1) if side == "upper" else cols.argmax(axis=1)


def tied(c0: Array, side: Side) -> tuple[Array, NDArray[np.bool_]]:
    """The envelope of candidate curves ``c0`` (min for ``upper``, max for ``lower``)
    and which candidates are tied at it (finite ones within
    :data:`~kinoreach.tolerances.TIE_RTOL`)."""
    best = envelope(c0, side)
    with np.errstate(invalid="ignore"):
        close = np.abs(c0 - best[:, None]) <= TIE_RTOL * np.maximum(np.abs(best),
                                                                    TIE_FLOOR)[:, None]
    return best, close & np.isfinite(c0)


def envelope_slope(tied_: NDArray[np.bool_], slopes: Array, side: Side, direction: str
                   ) -> tuple[NDArray[np.bool_], Array]:
    """One-sided slope of the min (upper) or max (lower) of candidate curves.

    ``tied_`` marks the candidates at the envelope, ``slopes`` their one-sided slopes.
    Returns which tied candidates have a finite slope (a tied candidate that jumps to
    ±inf next to s is not active on that side) and the slope: the right derivative of
    a min is the min of the tied slopes, of a max the max; left derivatives swap the
    roles. ``inf`` where no tied slope is usable.
    """
    usable = tied_ & np.isfinite(slopes)
    if (side == "upper") == (direction == "right"):
        out = row_min(np.where(usable, slopes, np.inf))
    else:
        out = row_max(np.where(usable, slopes, -np.inf))
    return usable, out


@dataclass(frozen=True)
class BoundaryColumns:
    """Candidate ṡ² curves at some s: ``upper`` (n, K) and ``lower`` (n, K')."""

    upper: Array
    lower: Array

    def side(self, side: Side) -> Array:
        return self.upper if side == "upper" else self.lower


#: the torque columns of C_l²: "rest" (ṡ² ≥ 0) and "torque" (y_lo of the pairs)
LOWER_TORQUE_COLUMNS = 2


@dataclass(frozen=True)
class ColumnLayout:
    """Where each candidate lives among the columns of :class:`BoundaryColumns`.

    Upper side: the torque columns first (the K² pairs i·K + j of the K rows of
    :class:`AffineRows` in :func:`torque_sq_bounds` for constant limits, one "torque"
    column otherwise), then each state limit's ``n_upper`` columns. Lower side: "rest",
    "torque", then each state limit's ``n_lower`` columns. A pair is labelled
    ``torque[a|b]`` between torque rows and ``accel[a|b]`` when a row is a joint
    acceleration row (named ``joint''``); with a payload mass range a torque row names
    its end too (``elbow_joint@5 kg``).
    """

    nv: int
    pairs: bool
    upper_limits: tuple[slice, ...]
    lower_limits: tuple[slice, ...]
    upper_labels: tuple[str, ...]
    lower_labels: tuple[str, ...]
    #: number of rows K of :class:`AffineRows` (nv without acceleration limits)
    rows: int = 0
    #: number of torque rows among them (nv; 2 nv with a payload mass range)
    torque_rows: int = 0

    @classmethod
    def build(cls, joint_names: Sequence[str], constant_torque: bool,
              limits: Sequence[StateLimit], accel_blocks: int = 0,
              ends: tuple[str, str] | None = None) -> ColumnLayout:
        """The layout for these joints, torque limits, (bound) state limits,
        ``accel_blocks`` joint acceleration limits and the ``ends`` of a payload mass
        range (:meth:`~kinoreach.model.payload.PayloadRange.labels`)."""
        nv = len(joint_names)
        torque_names = list(joint_names) if ends is None else \
            [f"{a}@{end}" for end in ends for a in joint_names]
        n_t = len(torque_names)
        names = torque_names + [f"{a}''" for a in joint_names] * accel_blocks
        up = [f"{'torque' if i < n_t and j < n_t else 'accel'}[{a}|{b}]"
              for i, a in enumerate(names) for j, b in enumerate(names)] \
            if constant_torque else ["torque"]
        low = ["rest", "torque"]
        up_sl, low_sl = [], []
        for lim in limits:
            up_sl.append(slice(len(up), len(up) + lim.n_upper))
            low_sl.append(slice(len(low), len(low) + lim.n_lower))
            up += [f"{lim.name}[{k}]" if lim.n_upper > 1 else lim.name
                   for k in range(lim.n_upper)]
            low += [lim.name] * lim.n_lower
        return cls(nv, constant_torque, tuple(up_sl), tuple(low_sl), tuple(up), tuple(low),
                   len(names), n_t)

    @property
    def n_torque(self) -> int:
        """Number of torque columns of C_u² (K² pairs of rows, or 1)."""
        return self.rows * self.rows if self.pairs else 1

    def labels(self, side: Side) -> tuple[str, ...]:
        return self.upper_labels if side == "upper" else self.lower_labels

    def limit_start(self, side: Side) -> int:
        """Column of the first state-limit candidate on one side."""
        return self.n_torque if side == "upper" else LOWER_TORQUE_COLUMNS

    def limit_slices(self, side: Side) -> tuple[slice, ...]:
        """Each state limit's columns on one side."""
        return self.upper_limits if side == "upper" else self.lower_limits

    def single_column(self, side: Side, index: int) -> int | None:
        """The column of state limit ``index`` if it has exactly one on ``side``."""
        sl = self.limit_slices(side)[index]
        return sl.start if sl.stop - sl.start == 1 else None

    def is_torque(self, side: Side, k: NDArray[np.intp]) -> NDArray[np.bool_]:
        """Whether the columns ``k`` are torque columns (not state limits)."""
        return k < self.limit_start(side)

    def is_pair(self, side: Side, k: NDArray[np.intp]) -> NDArray[np.bool_]:
        """Whether the columns ``k`` are torque pairs of C_u² (closed form)."""
        return (k >= 0) & (k < self.rows * self.rows) if side == "upper" and self.pairs \
            else np.zeros(np.shape(k), dtype=bool)

    def pair_joints(self, k: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The rows (i, j) of :class:`AffineRows` (joints, for torque rows) of the pair
        columns ``k``."""
        return k // self.rows, k % self.rows


class Candidates:
    """The candidate ṡ² bounds of X at path samples (eqs. (1)–(7)): torque columns
    (the pairs of the rows, closed form for constant limits, bisection otherwise) and
    the state limits'.

    Parameters
    ----------
    model, data
        The pinocchio model and a data buffer for the state limits.
    torque
        The torque limits.
    rows
        The :class:`AffineRows` (torque rows and joint acceleration rows).
    limits
        The bound state limits.
    layout
        Their :class:`ColumnLayout`.
    beta_floor
        Returns the problem's floor on |β_ij| (:data:`~kinoreach.tolerances.BETA_FLOOR_RTOL`).
    """

    def __init__(self, model: pin.Model, data: pin.Data, torque: TorqueLimit,
                 limits: Sequence[StateLimit], layout: ColumnLayout,
                 beta_floor: Callable[[], float], rows: AffineRows | None = None) -> None:
        self.model, self.data = model, data
        self.torque = torque
        self.rows = rows if rows is not None else AffineRows(torque, (), model.nv)
        self.limits = tuple(limits)
        self.layout = layout
        self._beta_floor = beta_floor

    def columns(self, smp: PathSample) -> BoundaryColumns:
        """All candidate ṡ² bounds at a sample: C_u² = min(upper), C_l² = max(lower)."""
        n = len(smp)
        rows, rsmp = self.rows, self.rows.sample(smp)
        if rows.is_constant:
            up_t, low_t = torque_sq_bounds(rsmp, rows.tau_min, rows.tau_max, self._beta_floor())
        else:
            sd_hi = torque_sd_limit_bisect(rsmp, rows, np.full(n, 10.0))
            low_t = np.where(np.isnan(sd_hi), np.inf, 0.0)
            moving = np.flatnonzero(np.isnan(sd_hi))
            if moving.size:  # ṡ = 0 is infeasible: X starts above rest (C_l > 0, eq. (7))
                sd_lo_m, sd_hi_m = torque_sd_band_bisect(rsmp.take(moving), rows)
                sd_hi[moving] = sd_hi_m
                low_t[moving] = np.where(np.isnan(sd_lo_m), np.inf, sd_lo_m ** 2)
            up_t = (sd_hi ** 2)[:, None]
        if not self.limits:
            return BoundaryColumns(upper=up_t, lower=np.stack([np.zeros(n), low_t], axis=1))
        return BoundaryColumns(
            upper=np.concatenate([up_t, self.limit_columns("upper", smp)], axis=1),
            lower=np.concatenate([np.zeros((n, 1)), low_t[:, None],
                                  self.limit_columns("lower", smp)], axis=1))

    def limit_columns(self, side: Side, smp: PathSample) -> Array:
        """The state limits' candidate ṡ² columns on one side, ``(n, K)``."""
        cols = [lim.upper_sq(self.model, self.data, smp) if side == "upper"
                else lim.lower_sq(self.model, self.data, smp) for lim in self.limits]
        return np.concatenate(cols, axis=1) if cols else np.empty((len(smp), 0))

    def side(self, side: Side, smp: PathSample) -> Array:
        """The candidate columns of one side at a sample."""
        return self.columns(smp).side(side)

    def bounds_sq(self, smp: PathSample) -> tuple[Array, Array]:
        """``(C_l², C_u²)`` at a sample: the max of :attr:`BoundaryColumns.lower` and the
        min of :attr:`BoundaryColumns.upper` of :meth:`columns` (the same values; for
        constant limits from :func:`torque_sq_envelope`, without every pair's column)."""
        rows = self.rows
        if not rows.is_constant:
            cols = self.columns(smp)
            return row_max(cols.lower), row_min(cols.upper)
        lo, up = torque_sq_envelope(rows.sample(smp), rows.tau_min, rows.tau_max,
                                    self._beta_floor())
        lo = np.maximum(lo, 0.0)  # the column "rest"
        for side in ("upper", "lower"):
            extra = self.limit_columns(side, smp)
            if extra.shape[1]:
                if side == "upper":
                    up = np.minimum(up, row_min(extra))
                else:
                    lo = np.maximum(lo, row_max(extra))
        return lo, up

    def limit_curves(self, smp: PathSample) -> dict[str, Array]:
        """Each upper limit on ṡ on its own at a sample (:meth:`kinoreach.Problem.limit_curves`):
        ``"torque"``, ``"joint_acceleration"`` (the pairs with an acceleration row, for
        constant limits) and the lowest candidate of each speed limit."""
        cols = self.columns(smp).upper
        layout, n_rows = self.layout, self.layout.torque_rows or self.layout.nv
        n_t = layout.limit_start("upper")
        out = {"torque": np.sqrt(cols[:, :n_t].min(axis=1))}
        if self.rows.accel and layout.pairs:
            i, j = layout.pair_joints(np.arange(n_t))
            mixed = (i >= n_rows) | (j >= n_rows)
            out["torque"] = np.sqrt(cols[:, :n_t][:, ~mixed].min(axis=1))
            out["joint_acceleration"] = np.sqrt(cols[:, :n_t][:, mixed].min(axis=1))
        for lim, sl in zip(self.limits, layout.limit_slices("upper")):
            if lim.n_upper:
                out[lim.name] = np.sqrt(cols[:, sl].min(axis=1))
        return out

    def envelope(self, side: Side, smp: PathSample) -> Array:
        """C_u (or C_l) itself, not squared, at a sample."""
        return np.sqrt(np.maximum(envelope(self.side(side, smp), side), 0.0))
