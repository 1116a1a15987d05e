"""A path reparameterised by its joint-space arc length: :class:`ArcLengthPath`.

A path that comes to rest (q' = 0 at a clamped end, or at a via-point where it goes on
in the same direction) breaks Assumption 1 in its own parameter, though not as a
curve: by arc length, ‖q'‖ is the path's length L everywhere. With ℓ(σ) = ∫ ‖q'_old‖
from the start of the span and s = ℓ / L,

    q(s) = q_old(σ(s)),   q'(s) = L T,   q''(s) = L² κ,

T = q'_old / ‖q'_old‖ the unit tangent and κ = (q''_old − T (T · q''_old)) / ‖q'_old‖²
the curvature vector, both at σ(s), the inverse of ℓ / L.

ℓ is integrated by Gauss–Legendre quadrature on panels that tile each smooth piece of
the span (between breakpoints and stops), halved until the rule and its halves agree
to :data:`ARC_RTOL` of L; σ(s) is found by Newton's method safeguarded by bisection in
the panel holding s. Next to a stop σ*, q'_old is taken from its Taylor form
q'_old(σ*) + τ (q''_old(σ*) + q''_old(σ)) / 2 (τ = σ − σ*, exact for a cubic), whose
relative error does not grow as q'_old → 0, and T at σ* itself is its one-sided limit.

Where the curve ends at a stop with q'''_old not parallel to q''_old (a clamped end in
more than one joint, in general), its curvature is unbounded: κ grows as
|s − s*|^(-1/2). No regular C² parameterisation exists there (a regular C² curve has
bounded curvature); q'' is exact at every s ≠ s* and 0 at s* itself, where every
motion along it is at rest (q̈ = q' s̈ + q'' ṡ² with ṡ = 0 there).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..._util.validation import as_vector
from ...errors import AssumptionError, InvalidInputError
from .base import Array, Path

__all__ = ["ARC_RTOL", "ArcLengthPath"]

#: the quadrature error allowed on a panel, relative to the path's length
ARC_RTOL = 1e-15
#: Gauss–Legendre nodes per panel
GL_NODES = 16
_GL_X, _GL_W = np.polynomial.legendre.leggauss(GL_NODES)
#: closer than this fraction of the span to a stop, q'_old is taken from its Taylor form
TAYLOR_SPAN = 1e-5
_MAX_HALVINGS = 60
_EPS = float(np.finfo(float).eps)


class ArcLengthPath(Path):
    """``path`` on ``span`` = (a, b), reparameterised by joint-space arc length.

    Parameters
    ----------
    path
        Any :class:`~kinoreach.model.path.Path`.
    span
        The part (a, b) of ``path``'s parameter taken, 0 ≤ a < b ≤ 1 (the whole path
        by default); the new s runs over it from 0 to 1.
    stops
        Values of the old parameter inside the span where q'_old = 0 (the path comes
        to rest and goes on): they are breakpoints of the quadrature and of the new
        path. The span's ends are treated as stops where ‖q'_old‖ is small.

    Attributes
    ----------
    base, span
        The path and span reparameterised.
    length
        L, the joint-space length of the span (the new ‖q'‖ everywhere).
    stops
        The old parameters of the stops inside the span.

    Raises
    ------
    InvalidInputError
        ``path`` is not a Path, or ``span`` is not inside [0, 1] with a < b.
    AssumptionError
        The span has no length: the path does not move.
    """

    def __init__(self, path: Path, span: ArrayLike = (0.0, 1.0), *,
                 stops: ArrayLike = ()) -> None:
        if not isinstance(path, Path):
            raise InvalidInputError(f"path: expected a kinoreach Path, got {type(path).__name__}",
                                    field="path")
        a, b = (float(v) for v in as_vector(span, "span", 2))
        if not 0.0 <= a < b <= 1.0:
            raise InvalidInputError(f"span: expected 0 <= a < b <= 1, got ({a}, {b})",
                                    field="span")
        st = np.empty(0) if np.size(stops) == 0 else as_vector(stops, "stops")
        self.base = path
        self.nv = path.nv
        self.span = (a, b)
        self.stops = np.unique(st[(st > a) & (st < b)])
        bps = np.asarray(path.breakpoints(), dtype=float)
        edges = np.unique(np.concatenate([[a, b], bps[(bps > a) & (bps < b)], self.stops]))
        self._sig, self._cum = _panels(path, edges)
        self.length = float(self._cum[-1])
        scale = float(np.abs(path.q(np.array([a, b]))).max()) + 1.0
        if not self.length > 1e3 * _EPS * scale:
            raise AssumptionError(
                f"path: Assumption 1 fails for {type(path).__name__}, its length on s in "
                f"[{a:.7g}, {b:.7g}] is {self.length:.3g} (the path does not move)", field="path")
        self._edge_s = np.interp(edges, self._sig, self._cum) / self.length
        self._anchor = self._anchors(path, a, b)

    # ------------------------------------------------------------- the map s -> σ
    def sigma(self, s: ArrayLike) -> Array:
        """The old parameter σ of the new ``s`` (clipped to [0, 1])."""
        arr = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        return self._sigma(arr * self.length)

    def arc_fraction(self, sigma: ArrayLike) -> Array:
        """The new s of old parameters ``sigma`` in the span (ℓ(σ) / L)."""
        x = np.clip(np.atleast_1d(np.asarray(sigma, dtype=float)), *self.span)
        k = np.clip(np.searchsorted(self._sig, x, "right") - 1, 0, self._sig.size - 2)
        return (self._cum[k] + _integral(self.base, self._sig[k], x)) / self.length

    def _sigma(self, ell: Array) -> Array:
        sig, cum = self._sig, self._cum
        k = np.clip(np.searchsorted(cum, ell, "right") - 1, 0, sig.size - 2)
        lo, hi = sig[k].copy(), sig[k + 1].copy()
        target = ell - cum[k]
        width = cum[k + 1] - cum[k]
        x = lo + np.clip(target / np.where(width > 0, width, 1.0), 0.0, 1.0) * (hi - lo)
        tol = 8.0 * _EPS * self.length
        todo = np.arange(ell.size)
        for _ in range(_MAX_HALVINGS + 10):
            if not todo.size:
                break
            xi, l0 = x[todo], sig[k[todo]]
            f = _integral(self.base, l0, xi) - target[todo]
            fp = np.linalg.norm(self.base._dq(xi), axis=1)
            lo[todo] = np.where(f < 0, xi, lo[todo])
            hi[todo] = np.where(f > 0, xi, hi[todo])
            a_, b_ = lo[todo], hi[todo]
            done = (np.abs(f) <= tol) | (b_ - a_ <= 4.0 * _EPS * np.maximum(np.abs(xi), 1.0))
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = xi - f / fp
            ok = np.isfinite(newton) & (newton > a_) & (newton < b_)
            x[todo] = np.where(done, xi, np.where(ok, newton, 0.5 * (a_ + b_)))
            todo = todo[~done]
        return x

    # ------------------------------------------------------------- the path
    def _anchors(self, path: Path, a: float, b: float) -> tuple[Array, Array, Array, Array]:
        """The candidate stops (the span's ends and the inner stops) with q'_old and
        q''_old there and each one's distance scale for the Taylor form."""
        c = np.concatenate([[a], self.stops, [b]])
        _, d1, d2 = path.evaluate(c)
        # the Taylor form is exact for a cubic: it may not reach across a breakpoint
        bps = np.asarray(path.breakpoints(), dtype=float)
        gap = np.abs(c[:, None] - bps[None, :]).min(axis=1) if bps.size else np.full(c.size, np.inf)
        return c, d1, d2, np.minimum(TAYLOR_SPAN * (b - a), np.where(gap > 0, gap, np.inf))

    def _frame(self, sig: Array) -> tuple[Array, Array, Array]:
        """q_old, the unit tangent T and the curvature vector κ at old parameters."""
        q, d1, d2 = self.base.evaluate(sig)
        c, c1, c2, reach = self._anchor
        j = np.clip(np.searchsorted(c, sig), 0, c.size - 1)
        left = np.clip(j - 1, 0, c.size - 1)
        j = np.where(np.abs(sig - c[left]) < np.abs(sig - c[j]), left, j)
        tau = sig - c[j]
        near = np.abs(tau) < reach[j]
        v = d1.copy()
        if near.any():  # the Taylor form of q' about the stop: no cancellation as q' -> 0
            jn = j[near]
            v[near] = c1[jn] + tau[near, None] * 0.5 * (c2[jn] + d2[near])
        speed = np.linalg.norm(v, axis=1)
        width = self.span[1] - self.span[0]
        at = speed <= 1e-8 * np.linalg.norm(d2, axis=1) * width + 1e-10 * self.length / width
        if at.any():  # at a stop: T's one-sided limit, from the Taylor form just inside
            a, b = self.span
            ja = j[at]
            side = np.where((sig[at] >= b) | ((sig[at] > a) & (tau[at] < 0)), -1.0, 1.0)
            step = side * 1e-3 * reach[ja]
            d2o = self.base._ddq(sig[at] + step)
            v[at] = c1[ja] + step[:, None] * 0.5 * (c2[ja] + d2o)
            speed[at] = np.linalg.norm(v[at], axis=1)
        if not np.all(speed > 0):
            k = int(np.flatnonzero(~(speed > 0))[0])
            raise AssumptionError(
                f"path: Assumption 1 fails for {type(self.base).__name__}, q' and q'' are 0 "
                f"at s = {sig[k]:.7g}: no direction of motion there", field="path")
        t = v / speed[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            kappa = (d2 - t * np.einsum("ij,ij->i", t, d2)[:, None]) / (speed * speed)[:, None]
        kappa[at] = 0.0  # unbounded at a cusp-like stop, where every motion is at rest
        return q, t, kappa

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        s = np.asarray(s, dtype=float)
        inside = np.clip(s, 0.0, 1.0)
        q, t, kappa = self._frame(self._sigma(inside * self.length))
        dq = self.length * t
        ddq = self.length * self.length * kappa
        out = s != inside
        if out.any():  # beyond an end: the second-order Taylor polynomial there
            d = (s - inside)[out, None]
            q[out] = q[out] + d * dq[out] + 0.5 * d * d * ddq[out]
            dq[out] = dq[out] + d * ddq[out]
        return q, dq, ddq

    def breakpoints(self) -> Array:
        inner = self._edge_s[1:-1]
        return inner[(inner > 0.0) & (inner < 1.0)].copy()

    def _min_speed(self, samples: int) -> tuple[float, float]:
        s = np.linspace(0.0, 1.0, samples)
        norms = np.linalg.norm(self._dq(s), axis=1)
        i = int(np.argmin(norms))
        return float(s[i]), float(norms[i])


def _speed(path: Path, x: Array) -> Array:
    return np.asarray(np.linalg.norm(path._dq(x), axis=1))


def _integral(path: Path, lo: Array, hi: Array) -> Array:
    """∫ ‖q'‖ from ``lo`` to ``hi`` (arrays of one shape), Gauss–Legendre."""
    lo, hi = np.broadcast_arrays(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
    half = 0.5 * (hi - lo)
    x = (lo + half)[:, None] + half[:, None] * _GL_X[None, :]
    vals = _speed(path, x.ravel()).reshape(x.shape)
    return np.asarray(half * (vals @ _GL_W))


def _panels(path: Path, edges: Array) -> tuple[Array, Array]:
    """Panel ends σ (covering ``edges``) and the cumulative arc length at each, every
    panel halved until its rule and its halves' agree to :data:`ARC_RTOL` of L."""
    lo = np.concatenate([np.linspace(a, b, 9)[:-1] for a, b in zip(edges[:-1], edges[1:])])
    hi = np.concatenate([lo[1:], edges[-1:]])
    done_lo: list[Array] = []
    done_val: list[Array] = []
    total = float(_integral(path, lo, hi).sum())
    for _ in range(_MAX_HALVINGS):
        mid = 0.5 * (lo + hi)
        whole = _integral(path, lo, hi)
        halves = _integral(path, lo, mid) + _integral(path, mid, hi)
        good = np.abs(whole - halves) <= ARC_RTOL * max(total, 1e-300)
        good |= hi - lo <= 4.0 * _EPS * np.maximum(np.abs(hi), 1.0)
        done_lo.append(lo[good])
        done_val.append(halves[good])
        lo, hi = np.concatenate([lo[~good], mid[~good]]), np.concatenate([mid[~good], hi[~good]])
        if not lo.size:
            break
    else:  # the last ones as they are: their error is at the rounding of σ
        done_lo.append(lo)
        done_val.append(_integral(path, lo, hi))
    starts = np.concatenate(done_lo)
    vals = np.concatenate(done_val)
    order = np.argsort(starts, kind="stable")
    sig = np.concatenate([starts[order], edges[-1:]])
    cum = np.concatenate([[0.0], np.cumsum(vals[order])])
    return sig, cum
