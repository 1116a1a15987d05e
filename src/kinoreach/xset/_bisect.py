"""Feasible speeds by bisection, for state-dependent torque limits.

Where the bounds of eq. (1) depend on the state (a torque–speed curve, a user
callable), the pair margins G_ij (:mod:`~kinoreach.xset.candidates`) are no longer
affine in ṡ², and the ends of X(s) are found by scanning ṡ and bisecting the first
change of feasibility: :func:`torque_sd_limit_bisect` from rest,
:func:`torque_sd_band_bisect` where ṡ = 0 itself is infeasible (C_l > 0).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..model.dynamics import PathSample
from ..model.limits import TorqueLimit
from .rows import signed_terms

__all__ = ["pair_margins", "torque_sd_band_bisect", "torque_sd_limit_bisect"]

Array = NDArray[np.float64]


def _upper_lower(sample: PathSample, sd: Array, torque: TorqueLimit
                 ) -> tuple[Array, Array, Array]:
    """``(U, L, |M|)`` of :mod:`~kinoreach.xset.candidates` at the states ``(sample.s, sd)``."""
    tau_min, tau_max = torque.bounds(sample.q, sample.dq * sd[:, None])
    sigma, tau_hi, tau_lo = signed_terms(sample, tau_min, tau_max)
    rest = sample.g + sample.C * (sd * sd)[:, None]
    return sigma * (tau_hi - rest), sigma * (tau_lo - rest), np.abs(sample.M)



def pair_margins(sample: PathSample, sd: Array, torque: TorqueLimit) -> Array:
    """``G_ij`` of :mod:`~kinoreach.xset.candidates` at ``(s, sd)``, shape ``(n, nv, nv)``."""
    U, L, absM = _upper_lower(sample, np.asarray(sd, dtype=float), torque)
    return U[:, :, None] * absM[:, None, :] - L[:, None, :] * absM[:, :, None]



def torque_sd_limit_bisect(sample: PathSample, torque: TorqueLimit, sd_guess: Array,
                           *, scan: int = 32, iterations: int = 64) -> Array:
    """Largest ṡ, from rest, at which every G_ij ≥ 0, for state-dependent limits.

    Scans ``[0, sd_hi]`` at ``scan`` points (``sd_hi`` grows from ``sd_guess`` until
    infeasible) to bracket the first loss of feasibility, then bisects ``iterations``
    times (relative accuracy about 2⁻⁶⁴ of the bracket). Returns ``nan`` where even
    ṡ = 0 is infeasible and ``inf`` where no finite ṡ up to 1e6 is infeasible.
    """
    n = len(sample)

    def feasible(sd: Array) -> NDArray[np.bool_]:
        return np.asarray(pair_margins(sample, sd, torque).min(axis=(1, 2)) >= 0.0, dtype=bool)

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


#: speeds scanned by :func:`torque_sd_band_bisect`: geometric from 1e-6 to 1e6 (steps
#: of 1.4 %), so a band of feasible ṡ narrower than that is not seen
_BAND_GRID = np.geomspace(1e-6, 1e6, 2000)
#: states per vectorised evaluation of that scan (bounds its memory)
_BAND_CHUNK = 200_000


def torque_sd_band_bisect(sample: PathSample, torque: TorqueLimit, *, iterations: int = 64
                          ) -> tuple[Array, Array]:
    """``(sd_lo, sd_hi)``: the band of feasible ṡ (every G_ij ≥ 0) where ṡ = 0 is
    infeasible, for state-dependent limits (C_l > 0, eq. (7)).

    The speeds of ``_BAND_GRID`` are scanned for the first feasible one and, above it,
    the first infeasible one; each change is bisected ``iterations`` times (as
    :func:`torque_sd_limit_bisect` does for the upper end) and the feasible end kept.
    Returns ``nan`` for both where no scanned speed is feasible, ``sd_hi = inf`` where
    every scanned speed above ``sd_lo`` is.
    """
    n = len(sample)
    grid = _BAND_GRID

    def feasible(smp: PathSample, sd: Array) -> Array:
        return pair_margins(smp, sd, torque).min(axis=(1, 2)) >= 0.0

    # the scan, vectorised over (row, speed) in chunks of about _BAND_CHUNK states
    ok = np.empty((n, grid.size), dtype=bool)
    per = max(1, _BAND_CHUNK // grid.size)
    for a in range(0, n, per):
        r = np.arange(a, min(a + per, n))
        flat = sample.take(np.repeat(r, grid.size))
        ok[r] = feasible(flat, np.tile(grid, r.size)).reshape(r.size, grid.size)
    found = ok.any(axis=1)
    k0 = np.argmax(ok, axis=1)
    after = ~ok & (np.arange(grid.size)[None, :] > k0[:, None])
    closed = after.any(axis=1)
    k1 = np.where(closed, np.argmax(after, axis=1), grid.size - 1)
    # both ends bisected together: rows 0..n-1 the lower end, n..2n-1 the upper
    both = sample.take(np.concatenate([np.arange(n), np.arange(n)]))
    bad = np.concatenate([np.where(k0 > 0, grid[np.maximum(k0 - 1, 0)], 0.0), grid[k1]])
    good = np.concatenate([grid[k0], grid[np.maximum(k1 - 1, 0)]])
    for _ in range(iterations):
        mid = 0.5 * (bad + good)
        fm = feasible(both, mid)
        good = np.where(fm, mid, good)
        bad = np.where(fm, bad, mid)
    sd_lo, sd_hi = good[:n], np.where(closed, good[n:], np.inf)
    return np.where(found, sd_lo, np.nan), np.where(found, sd_hi, np.nan)

