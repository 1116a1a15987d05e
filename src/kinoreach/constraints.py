"""Acceleration bounds D(x) ≤ s̈ ≤ A(x) and the torque maximum-velocity curve
(eqs. (1)–(4) and (7) of the paper; NOTES item 2 for the garbled definitions).

Joint i gives τ_min,i ≤ M_i s̈ + C_i ṡ² + g_i ≤ τ_max,i (1). With σ_i = sign M_i
(σ_i = +1 when M_i = 0) write

    U_i = σ_i (τ_i^{σ_i} − g_i − C_i ṡ²),   L_i = σ_i (τ_i^{−σ_i} − g_i − C_i ṡ²),

where τ^{+} = τ_max and τ^{−} = τ_min. Then A_i = U_i/|M_i| and D_i = L_i/|M_i|
(the NOTES reading of the text after (1)), A = min_i A_i (2), D = max_i D_i (3).

A state admits some s̈ (D ≤ A, i.e. it lies in X') iff every pair satisfies
D_j ≤ A_i, which, multiplied by |M_i||M_j| ≥ 0, is

    G_ij = U_i |M_j| − L_j |M_i| ≥ 0      for all i, j.

G_ij has no division, is continuous through zero-inertia points, and at M_i = 0 it
reduces to the paper's state constraint τ_min,i ≤ C_i ṡ² + g_i ≤ τ_max,i. With
constant limits each G_ij is affine in y = ṡ², so the admissible ṡ² at each s is
an interval [y_lo, y_hi] given in closed form — the velocity limit curve.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .dynamics import DynamicsSlope, PathSample
from .limits import TorqueLimit

Array = NDArray[np.float64]

#: A pair whose speed coefficient |β_ij(s)| is below BETA_FLOOR_RTOL times the largest
#: max_i |C_i| · max_j |M_j| along the path is speed-independent (the problem passes
#: this ``beta_floor``): where C(s) is at the round-off level of the RNEA (e.g. a
#: stretched arm at the end of a path without gravity, where C = 0 exactly) the
#: velocity limit −α/β would be set by round-off (3.4e9 in one case) and is unbounded
#: instead; any genuine limit so removed is above 1e6 times the path's typical ones.
BETA_FLOOR_RTOL = 1e-12

#: A joint with |M_i(s)| ≤ ZERO_INERTIA_RTOL · max_j |M_j(s)| is treated as a
#: zero-inertia joint in A and D: it is left out of the min/max (its constraint acts
#: on the state only, through G_ij). Why it is safe: leaving joint i out changes the
#: torque it would need by |M_i| |s̈| ≤ 1e-9 · max_j |M_j| · |s̈|, i.e. a relative
#: torque error of about 1e-9, while |U_i| / |M_i| can no longer overflow (Lemma 1
#: gives max_j |M_j| ≥ α_1 > 0 under Assumption 1).
ZERO_INERTIA_RTOL = 1e-9


def _signed_terms(sample: PathSample, tau_min: Array, tau_max: Array):
    sigma = np.where(sample.M >= 0.0, 1.0, -1.0)
    tau_hi = np.where(sigma > 0, tau_max, tau_min)
    tau_lo = np.where(sigma > 0, tau_min, tau_max)
    return sigma, tau_hi, tau_lo


def _upper_lower(sample: PathSample, sd: Array, torque: TorqueLimit
                 ) -> tuple[Array, Array, Array]:
    """``(U, L, |M|)`` of the module docstring at the states ``(sample.s, sd)``."""
    tau_min, tau_max = torque.bounds(sample.q, sample.dq * sd[:, None])
    sigma, tau_hi, tau_lo = _signed_terms(sample, tau_min, tau_max)
    rest = sample.g + sample.C * (sd * sd)[:, None]
    return sigma * (tau_hi - rest), sigma * (tau_lo - rest), np.abs(sample.M)


def accel_candidates(sample: PathSample, sd: Array, torque: TorqueLimit) -> tuple[Array, Array]:
    """Per-joint ``(D_i, A_i)``, each ``(n, nv)``, at the states ``(sample.s, sd)``;
    ``(-inf, inf)`` for zero-inertia joints (:data:`ZERO_INERTIA_RTOL`)."""
    U, L, absM = _upper_lower(sample, np.asarray(sd, dtype=float), torque)
    active = absM > ZERO_INERTIA_RTOL * absM.max(axis=1, keepdims=True)
    denom = np.where(active, absM, 1.0)
    return np.where(active, L / denom, -np.inf), np.where(active, U / denom, np.inf)


def accel_bounds(sample: PathSample, sd: Array, torque: TorqueLimit) -> tuple[Array, Array]:
    """``(D, A)`` at the states ``(sample.s, sd)``, eqs. (2)–(4).

    Outside X' the result has ``D > A`` (no admissible acceleration).
    """
    D_i, A_i = accel_candidates(sample, sd, torque)
    return D_i.max(axis=1), A_i.min(axis=1)  # eqs. (3), (2)


def pair_margins(sample: PathSample, sd: Array, torque: TorqueLimit) -> Array:
    """``G_ij`` of the module docstring at ``(s, sd)``, shape ``(n, nv, nv)``."""
    U, L, absM = _upper_lower(sample, np.asarray(sd, dtype=float), torque)
    return U[:, :, None] * absM[:, None, :] - L[:, None, :] * absM[:, :, None]


def _pair_form(a: Array, absM: Array, b: Array) -> Array:
    """``a_i |M_j| − |M_i| b_j`` for all pairs, ``(n, nv*nv)`` with column i*nv + j."""
    n = a.shape[0]
    out = np.einsum("ni,nj->nij", a, absM).reshape(n, -1)
    out -= np.einsum("ni,nj->nij", absM, b).reshape(n, -1)
    return out


def _pair_coefficients(sample: PathSample, tau_min: Array, tau_max: Array,
                       beta_floor: float) -> tuple[Array, Array, Array, Array, Array]:
    """``(α, β, tiny, u0, |M|)``: G_ij = α_ij + β_ij ṡ² for every pair (``(n, nv*nv)``),
    and the floor on |β| below which a pair is speed-independent to working precision
    (1e-14 of the sample's own scale, or ``beta_floor``)."""
    sigma, tau_hi, tau_lo = _signed_terms(sample, tau_min, tau_max)
    absM = np.abs(sample.M)
    u0 = sigma * (tau_hi - sample.g)
    l0 = sigma * (tau_lo - sample.g)
    u1 = -sigma * sample.C
    tiny = np.maximum(1e-14 * (np.abs(u1).max(axis=1, keepdims=True)
                               * absM.max(axis=1, keepdims=True) + 1e-300), beta_floor)
    return _pair_form(u0, absM, l0), _pair_form(u1, absM, u1), tiny, u0, absM


def torque_sq_bounds(sample: PathSample, tau_min: Array, tau_max: Array,
                     beta_floor: float = 0.0) -> tuple[Array, Array]:
    """Closed-form ṡ² bounds from constant torque limits.

    Returns ``(upper, lower)``: ``upper`` has shape ``(n, nv*nv)``, one candidate
    ṡ² ≤ −α_ij/β_ij per pair with β_ij < 0 (``inf`` otherwise), so that
    ``upper.min(axis=1)`` is y_hi; ``lower`` has shape ``(n,)``, y_lo ≥ 0. Where
    some pair cannot be met at any speed (β_ij = 0 and α_ij < 0) ``lower`` is ``inf``.
    A pair with |β_ij| below 1e-14 of the sample's own scale, or below ``beta_floor``
    (see :data:`BETA_FLOOR_RTOL`), is speed-independent.
    """
    alpha, beta, tiny, u0, absM = _pair_coefficients(sample, tau_min, tau_max, beta_floor)
    neg = beta < -tiny
    pos = beta > tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.divide(alpha, beta)
    np.negative(root, out=root)
    upper = np.where(neg, root, np.inf)
    lower = np.maximum(np.where(pos, root, 0.0).max(axis=1), 0.0)
    alpha_tol = 1e-12 * (np.abs(u0).max(axis=1, keepdims=True) * absM.max(axis=1, keepdims=True))
    flat_bad = (alpha < -alpha_tol) & ~(neg | pos)
    lower = np.where(flat_bad.any(axis=1), np.inf, lower)
    return upper, lower


def torque_pair_candidates(sample: PathSample, d_sample: DynamicsSlope | None,
                           rows: NDArray[np.intp], i: NDArray[np.intp], j: NDArray[np.intp],
                           tau_min: Array, tau_max: Array) -> tuple[Array, Array | None]:
    """The pair candidates −α_ij/β_ij of :func:`torque_sq_bounds` (column ``i * nv + j``)
    and their s-derivatives at the sample rows ``rows``, one pair per entry, from the
    s-derivatives of M, C, g in ``d_sample`` (None: values only). The sign pattern σ
    is held fixed, as it is on either side of a zero-inertia point; ``nan`` where
    β_ij = 0."""
    M = sample.M
    mi, mj = M[rows, i], M[rows, j]
    si, sj = np.where(mi >= 0.0, 1.0, -1.0), np.where(mj >= 0.0, 1.0, -1.0)
    ami, amj = si * mi, sj * mj  # |M_i|, |M_j|
    u0 = si * (np.where(si > 0, tau_max[i], tau_min[i]) - sample.g[rows, i])
    l0 = sj * (np.where(sj > 0, tau_min[j], tau_max[j]) - sample.g[rows, j])
    ui, uj = -si * sample.C[rows, i], -sj * sample.C[rows, j]
    alpha = u0 * amj - l0 * ami
    beta = ui * amj - uj * ami
    flat = beta == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.where(flat, np.nan, -alpha / beta)
    if d_sample is None:
        return value, None
    dM = d_sample.M
    dami, damj = si * dM[rows, i], sj * dM[rows, j]
    du0, dl0 = -si * d_sample.g[rows, i], -sj * d_sample.g[rows, j]
    dui, duj = -si * d_sample.C[rows, i], -sj * d_sample.C[rows, j]
    d_alpha = du0 * amj + u0 * damj - dl0 * ami - l0 * dami
    d_beta = dui * amj + ui * damj - duj * ami - uj * dami
    with np.errstate(divide="ignore", invalid="ignore"):
        return value, np.where(flat, np.nan, (alpha * d_beta - d_alpha * beta) / (beta * beta))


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


def torque_sd_limit_bisect(sample: PathSample, torque: TorqueLimit, sd_guess: Array,
                           *, scan: int = 32, iterations: int = 64) -> Array:
    """Largest ṡ, from rest, at which every G_ij ≥ 0, for state-dependent limits.

    Scans ``[0, sd_hi]`` at ``scan`` points (``sd_hi`` grows from ``sd_guess`` until
    infeasible) to bracket the first loss of feasibility, then bisects ``iterations``
    times (relative accuracy about 2⁻⁶⁴ of the bracket). Returns ``nan`` where even
    ṡ = 0 is infeasible and ``inf`` where no finite ṡ up to 1e6 is infeasible.
    """
    n = len(sample)

    def feasible(sd: Array) -> Array:
        return pair_margins(sample, sd, torque).min(axis=(1, 2)) >= 0.0

    hi = np.maximum(np.asarray(sd_guess, dtype=float), 1e-3)
    hi = np.where(np.isfinite(hi), hi, 1.0)
    for _ in range(80):
        ok = feasible(hi)
        if not ok.any() or np.all(hi[ok] >= 1e6):
            break
        hi = np.where(ok & (hi < 1e6), hi * 2.0, hi)
    unbounded = feasible(hi)
    fracs = np.linspace(0.0, 1.0, scan + 1)
    grid = hi[:, None] * fracs[None, :]
    okgrid = np.stack([feasible(grid[:, k]) for k in range(scan + 1)], axis=1)
    at_rest = okgrid[:, 0]
    first_bad = np.argmax(~okgrid, axis=1)
    first_bad = np.where(okgrid.all(axis=1), scan, first_bad)
    lo = grid[np.arange(n), np.maximum(first_bad - 1, 0)]
    up = grid[np.arange(n), first_bad]
    for _ in range(iterations):
        mid = 0.5 * (lo + up)
        ok = feasible(mid)
        lo = np.where(ok, mid, lo)
        up = np.where(ok, up, mid)
    out = np.where(unbounded & okgrid.all(axis=1), np.inf, lo)
    return np.where(at_rest, out, np.nan)


def accel_candidates_point(M: list[float], C: list[float], g: list[float], y: float,
                           tau_min: list[float], tau_max: list[float]
                           ) -> tuple[list[float], list[float]]:
    """Per-joint ``(D_i, A_i)`` of eqs. (2)–(3) at one state with constant limits, in
    plain Python (the integrators' hot path), with y = ṡ². Both are affine in y, so
    any y is accepted (y < 0 continues them smoothly past the line ṡ = 0).
    Zero-inertia joints (:data:`ZERO_INERTIA_RTOL`) give ``(-inf, inf)``."""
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
    sig = [1.0 if m >= 0 else -1.0 for m in M]
    absm = [abs(m) for m in M]
    u0 = [s_ * ((hi if s_ > 0 else lo) - gg) for s_, hi, lo, gg in zip(sig, tau_max, tau_min, g)]
    l0 = [s_ * ((lo if s_ > 0 else hi) - gg) for s_, hi, lo, gg in zip(sig, tau_max, tau_min, g)]
    u1 = [-s_ * c for s_, c in zip(sig, C)]
    scale = max(abs(x) for x in u1) * max(absm) + 1e-300
    tiny = max(1e-14 * scale, beta_floor)
    alpha_tol = 1e-12 * max(abs(x) for x in u0) * max(absm)
    y_hi, y_lo = math.inf, 0.0
    for i in range(n):
        if absm[i] * (u0[i] - l0[i]) < -alpha_tol:  # the diagonal pair (τ_max < τ_min)
            y_lo = math.inf
        for j in range(i + 1, n):
            beta = u1[i] * absm[j] - u1[j] * absm[i]
            a_ij = u0[i] * absm[j] - l0[j] * absm[i]
            a_ji = u0[j] * absm[i] - l0[i] * absm[j]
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
