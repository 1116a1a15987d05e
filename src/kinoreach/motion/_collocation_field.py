"""The right-hand side of the closed loop in s for the collocation
(:mod:`kinoreach.motion._collocation`): F(s, y) = 2 (D + λ (A − D)) with y = ṡ², its
derivative in y and the mode (active rows, λ clipped) at stage points, from the
rows' coefficients D_i = aD + bD y, A_i = aA + bA y (affine in y for constant
torque limits), evaluated once per stage and reused by every Newton sweep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import IntegrationError
from ..model.dynamics import _horner
from ..tolerances import ZERO_INERTIA_RTOL
from ..xset.blend import blend_field
from ..xset.candidates import affine_coefficients, inertia_scale
from . import _native

Array = NDArray[np.float64]

#: fewer points per panel than this on average: evaluate them by gathering
SCATTERED = 16


@dataclass
class _Rows:
    """Per-stage data on a grid: the rows' D_i = aD + bD y, A_i = aA + bA y (K, n): a
    contiguous line of stages per row, so gathers and reductions run along n) and the
    controller's inner boundaries (n,)."""

    aD: Array
    bD: Array
    aA: Array
    bA: Array
    zu: Array
    zl: Array

    def fields(self) -> tuple[Array, ...]:
        return self.aD, self.bD, self.aA, self.bA, self.zu, self.zl

    def slice(self, a: int, b: int) -> _Rows:
        """Stages a … b − 1 (views)."""
        return _Rows(*(x[..., a:b] for x in self.fields()))

    def take(self, idx: NDArray[np.intp]) -> _Rows:
        return _Rows(*(x.take(idx, axis=-1) for x in self.fields()))


class _Field:
    """F(s, y), dF/dy and the mode (active rows, λ clipped) at stage points."""

    def __init__(self, problem, controller, loop, native: bool = False) -> None:
        self.problem = problem
        self.controller = controller
        self.loop = loop
        self.constant = getattr(controller, "level", None) is not None
        #: F, dF/dy and the mode by the compiled engine (closed_loop.hpp), bit for bit
        self.native = native
        #: the cache's native copy, for the rows' coefficients (closed form only)
        self._dyn: _native.NativeDynamics | None = None
        #: the cache's polynomials the rows are made of (M, C, g; and q', q'' for
        #: acceleration rows), for problems whose limits are constant (closed form)
        self._mcg: Array | None = None
        if problem.xset.closed_form:  # with acceleration rows too
            cache = problem.dynamics_cache
            nv = problem.robot.nv
            rows = problem.rows
            self._blocks = len(getattr(rows, "accel", ()))
            self._groups = getattr(rows, "groups", None)
            first = nv if self._blocks else 3 * nv
            self._mcg = np.ascontiguousarray(cache.coef[:, :, first:6 * nv])
            self._tau = (rows.tau_min[:, None], rows.tau_max[:, None])
            if native:
                self._dyn = _native.dynamics(cache)

    def _coefficients(self, s: Array) -> tuple[Array, Array, Array, Array]:
        """``(aD, bD, aA, bA)``: D_i = aD + bD y and A_i = aA + bA y of every row at s."""
        p = self.problem
        cache = p.dynamics_cache
        if self._dyn is not None and cache.covers(s):
            lo, hi = self._tau
            return _native.affine_rows(self._dyn, s, lo[:, 0], hi[:, 0], self._blocks)
        if self._mcg is not None and cache.covers(s):
            # the rows from the cache's polynomials alone (eqs. (2)–(3); acceleration
            # rows: M = q', C = q'', g = 0, as AffineRows.sample stacks them)
            y = _panel_horner(self._mcg, cache, s)
            nv = p.robot.nv
            if self._blocks:
                b = self._blocks
                dq, ddq, M, C, g = (y[k * nv:(k + 1) * nv] for k in range(5))
                M = np.concatenate([M] + [dq] * b)
                C = np.concatenate([C] + [ddq] * b)
                g = np.concatenate([g, np.zeros((nv * b, s.size))])
            else:
                M, C, g = y[:nv], y[nv:2 * nv], y[2 * nv:]
            absM = np.abs(M)
            if self._groups is None:
                scale = absM.max(axis=0, keepdims=True)
            else:  # inertia_scale's groups, in this (K, n) layout
                scale = np.concatenate([np.repeat(absM[a:b_].max(axis=0, keepdims=True),
                                                  b_ - a, axis=0) for a, b_ in self._groups])
            active = absM > ZERO_INERTIA_RTOL * scale
            lo, hi = self._tau
            return affine_coefficients(M, C, g, lo, hi, None if active.all() else active)
        rows = p.rows
        smp = rows.sample(p.sample(s))
        absM = np.abs(smp.M)
        active = absM > ZERO_INERTIA_RTOL * inertia_scale(absM, rows.groups)
        return tuple(np.ascontiguousarray(x.T) for x in affine_coefficients(  # type: ignore[return-value]
            smp.M, smp.C, smp.g, rows.tau_min, rows.tau_max, active))

    def rows(self, s: Array) -> _Rows:
        """Evaluate the rows' coefficients and λ's boundaries at the points ``s``
        (counted as right-hand-side evaluations against the run's budget)."""
        loop = self.loop
        loop.evaluations += s.size
        if loop.evaluations > loop.max_evaluations:
            raise IntegrationError(
                f"max_evaluations: the closed loop needed more than {loop.max_evaluations} "
                f"right-hand-side evaluations (last state s = {float(s[-1])!r}); the run "
                "stalls or the controller chatters")
        D0, bD, A0, bA = self._coefficients(s)
        zero = np.zeros(s.size)
        if self.constant:
            zu = zl = zero
        else:
            zu, zl = self.controller.inner_boundaries(s)
        return _Rows(D0, bD, A0, bA, zu, zl)

    def evaluate(self, r: _Rows, Y: Array) -> tuple[Array, Array, Array, Array, Array]:
        """``(F, dF/dy, mode, D, A)`` at stage values ``Y`` (same shape as r.zu)."""
        if self.native:
            return _native.field(r.aD, r.bD, r.aA, r.bA, r.zu, r.zl, Y,  # type: ignore[return-value]
                                 float(self.controller.level) if self.constant else None)
        K, n = r.aD.shape
        base = np.arange(n)
        Di = r.bD * Y
        Di += r.aD
        row_d = Di.argmax(axis=0)
        Ai = r.bA * Y
        Ai += r.aA
        row_a = Ai.argmin(axis=0)
        D, A = Di[row_d, base], Ai[row_a, base]
        dD, dA = r.bD[row_d, base], r.bA[row_a, base]  # r's fields may be views
        sd = np.sqrt(np.maximum(Y, 0.0))
        if self.constant:
            lam = np.full(Y.size, float(self.controller.level))
            dlam = np.zeros(Y.size)
            clip = np.zeros(Y.size, dtype=np.intp)
        else:
            width = np.minimum(r.zl - r.zu, -1e-12)
            raw = (sd - r.zu) / width
            lam = np.clip(raw, 0.0, 1.0)
            inside = (raw > 0.0) & (raw < 1.0)
            dlam = np.where(inside, 1.0 / width, 0.0)
            clip = np.where(raw <= 0.0, 0, np.where(raw >= 1.0, 2, 1))
        F = 2.0 * blend_field(lam, D, A)
        with np.errstate(divide="ignore", invalid="ignore"):
            J = 2.0 * (dD + lam * (dA - dD)) + np.where(dlam != 0.0, (A - D) * dlam / sd, 0.0)
        mode = clip + 3 * (row_d + K * row_a)
        return F, J, mode, D, A


def _panel_horner(coef: Array, cache, s: Array) -> Array:
    """The cache's panel polynomials ``coef`` (deg+1, panels, m) at sorted ``s``, as
    (m, len(s)), a panel at a time (no per-point gather of coefficients), or by the gathering
    :func:`~kinoreach.model.dynamics._horner` where the points are spread over many panels
    (the switch searches' points); the same operations in the same order either way."""
    starts = cache.starts
    k = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, starts.size - 1)
    cuts = np.flatnonzero(np.diff(k)) + 1
    if SCATTERED * (cuts.size + 1) > s.size:  # few points per panel: gather instead
        return np.ascontiguousarray(_horner(coef, k, (s - cache.centres[k]) / cache.half[k]).T)
    out = np.empty((coef.shape[2], s.size))
    bounds = np.concatenate([[0], cuts, [s.size]])
    for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        j = int(k[a])
        u = (s[a:b] - cache.centres[j]) / cache.half[j]
        acc = np.broadcast_to(coef[0, j][:, None], (coef.shape[2], b - a)).copy()
        for c in coef[1:, j]:
            acc *= u
            acc += c[:, None]
        out[:, a:b] = acc
    return out

