"""Projection of the Lagrangian dynamics onto a path (Section II of the paper;
docs/paper_map.md lists where each quantity is used).

With q = q(s), q̇ = q'(s) ṡ and q̈ = q'(s) s̈ + q''(s) ṡ², the dynamics
M_L(q) q̈ + C_L(q, q̇) q̇ + g_L(q) = τ become

    M(s) s̈ + C(s) ṡ² + g(s) = τ,

    M(s) = M_L(q) q',   C(s) = M_L(q) q'' + C_L(q, q') q',   g(s) = g_L(q).

All three come from Pinocchio's recursive Newton–Euler algorithm:
g = RNEA(q, 0, 0), M = RNEA(q, 0, q') − g, C = RNEA(q, q', q'') − g.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..tolerances import HORNER_BOUND_RTOL
from .path import Path
from .robot import configuration

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PathSample:
    """Path geometry and projected dynamics at the points ``s`` (each ``(n, nv)``)."""

    s: Array
    q: Array
    dq: Array
    ddq: Array
    M: Array
    C: Array
    g: Array

    def __len__(self) -> int:
        return int(self.s.shape[0])

    def take(self, rows: NDArray[np.intp] | slice) -> PathSample:
        """The sample at the rows ``rows`` only (views for a slice)."""
        return PathSample(s=self.s[rows], q=self.q[rows], dq=self.dq[rows], ddq=self.ddq[rows],
                          M=self.M[rows], C=self.C[rows], g=self.g[rows])

    def torques(self, sd: Array, sdd: Array) -> Array:
        """τ = M s̈ + C ṡ² + g at the states (s, ṡ, s̈) of the sample, ``(n, nv)``."""
        return self.M * sdd[:, None] + self.C * (sd * sd)[:, None] + self.g

    def joint_accelerations(self, sd: Array, sdd: Array) -> Array:
        """q̈ = q' s̈ + q'' ṡ² at the states (s, ṡ, s̈) of the sample, ``(n, nv)``."""
        return self.dq * sdd[:, None] + self.ddq * (sd * sd)[:, None]

    @classmethod
    def from_stacked(cls, s: Array, y: Array) -> PathSample:
        """Split rows ``[q, q', q'', M, C, g]`` (``(n, 6 nv)``) into a sample."""
        nv = y.shape[1] // 6
        return cls(s=s, q=y[:, :nv], dq=y[:, nv:2 * nv], ddq=y[:, 2 * nv:3 * nv],
                   M=y[:, 3 * nv:4 * nv], C=y[:, 4 * nv:5 * nv], g=y[:, 5 * nv:])


def project(model: pin.Model, data: pin.Data, path: Path, s: Array) -> PathSample:
    """Evaluate the path and its projected dynamics M(s), C(s), g(s) at ``s``.

    ``q`` stays in joint angles; RNEA gets the configuration (cos θ, sin θ for a
    continuous joint, :meth:`kinoreach.Robot.configuration`).
    """
    q, dq, ddq = path.evaluate(s)
    n, nv = q.shape
    qc = configuration(model, q)
    M = np.empty((n, nv))
    C = np.empty((n, nv))
    g = np.empty((n, nv))
    zero = np.zeros(nv)
    rnea = pin.rnea
    for k in range(n):
        qk = qc[k]
        g[k] = rnea(model, data, qk, zero, zero)
        M[k] = rnea(model, data, qk, zero, dq[k])
        C[k] = rnea(model, data, qk, dq[k], ddq[k])
    M -= g  # RNEA(q, 0, q') − g and RNEA(q, q', q'') − g, in one pass each
    C -= g
    return PathSample(s=s, q=q, dq=dq, ddq=ddq, M=M, C=C, g=g)


@dataclass(frozen=True)
class DynamicsSlope:
    """d/ds of the projected dynamics M, C, g at some points (each ``(n, nv)``)."""

    M: Array
    C: Array
    g: Array

    def take(self, rows: NDArray[np.intp]) -> DynamicsSlope:
        """The slopes at the rows ``rows`` only."""
        return DynamicsSlope(M=self.M[rows], C=self.C[rows], g=self.g[rows])


#: where each panel of a :class:`DynamicsCache` is checked (between its nodes, away
#: from them, in u ∈ [−1, 1])
_CHECKS = np.array([-0.77, 0.41])

#: a cache's panels are halved down to this fraction of its tolerance where halving
#: helps: while the halves' error is below CACHE_GAIN times the panel's (a resolved
#: degree-9 panel gains ~2^10 per halving, one at the rounding noise gains nothing)
CACHE_AIM, CACHE_GAIN = 1e-3, 0.25

#: the rounding noise allowed for in a cache's error measure is at most this (a jump
#: of the path inside a panel leaves an error of its own size, far above it)
CACHE_NOISE_MAX = 1e-6
ROUNDING_NOISE = 4.0  # multiple of eps · |s| · |f'| taken as the noise of f at s
_EPS = float(np.finfo(float).eps)


def _initial_panels(edges: Array, per_unit: int) -> tuple[Array, Array]:
    """Left ends and half-widths of equal panels tiling each piece [edges[i],
    edges[i + 1]], ``per_unit`` per unit of s (at least one per piece)."""
    starts, halves = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        m = max(int(np.ceil(per_unit * (b - a))), 1)
        x = np.linspace(a, b, m + 1)
        starts.append(x[:-1])
        halves.append(np.diff(x) / 2)
    return np.concatenate(starts), np.concatenate(halves)


class DynamicsCache:
    """Piecewise-polynomial interpolant of the path and its projected dynamics along s.

    q, q', q'', M, C and g are sampled with RNEA at the Chebyshev points of panels
    that tile each smooth piece of the path (between its breakpoints, over
    [s_lo, s_hi], slightly wider than [0, 1]; ``panels`` per unit of s to start with)
    and interpolated by a polynomial of degree ``degree`` per panel. The
    interpolation error is *measured*: every panel is evaluated exactly at two extra
    points and compared, and the panels whose error, relative to each quantity's
    largest magnitude, is above ``tol`` (default 1e-10) are halved, and only those,
    until none is (a piece of a chord-knot spline 1.7e-7 long between two
    near-duplicate waypoints needs a few halvings; halving every panel would never
    reach it). Panels are halved further, down to :data:`CACHE_AIM` · ``tol``, while
    halving still reduces their error (by :data:`CACHE_GAIN`): the reach-avoid set
    amplifies the cache's error near zero-inertia points (an error of order 1e-10 can
    move Z_u by order 1e-8 relative); where rounding noise stops
    the gain (on chord-knot splines, ~1e-11), tol is enough.
    ``max_error`` reports what was reached and ``converged`` whether every panel's
    error is below ``tol`` or its rounding noise (:meth:`_errors`): a cache that
    stopped at ``max_panels`` or after ``max_rounds`` halvings above its tolerance (a
    path with a jump, say) must not be used — :class:`kinoreach.Problem` then
    evaluates RNEA directly. Evaluation is a binary search and a Horner scheme, for
    one s or many.
    """

    def __init__(self, model: pin.Model, data: pin.Data, path: Path, *, tol: float = 1e-10,
                 degree: int = 9, panels: int = 16, max_panels: int = 4096,
                 max_rounds: int = 40, s_lo: float = -0.01, s_hi: float = 1.01) -> None:
        self.nv = model.nv
        bps = np.asarray(path.breakpoints(), dtype=float)
        edges = np.concatenate([[s_lo], bps[(bps > s_lo) & (bps < s_hi)], [s_hi]])
        self.degree = degree
        self.n_evaluations = 0
        lo, half = _initial_panels(edges, panels)
        coef, exact = self._fit(model, data, path, lo, half)
        parent = np.full(lo.size, np.inf)  # the error of the panel each one was halved from
        for _ in range(max_rounds):
            err, noise = self._errors(coef, exact, lo, half)
            # halved: panels above tol (or the noise), and panels above CACHE_AIM · tol
            # (and the noise) whose error still falls with halving
            allowed = np.maximum(tol, noise)
            bad = (err > allowed) | ((err > np.maximum(CACHE_AIM * tol, noise))
                                     & (err < CACHE_GAIN * parent))
            n_bad = int(np.count_nonzero(bad))
            if not n_bad or lo.size + n_bad > max_panels:
                break
            new_half = np.repeat(0.5 * half[bad], 2)
            new_lo = np.repeat(lo[bad], 2) + np.tile([0.0, 2.0], n_bad) * new_half
            new_coef, new_exact = self._fit(model, data, path, new_lo, new_half)
            order = np.argsort(np.concatenate([lo[~bad], new_lo]), kind="stable")
            lo = np.concatenate([lo[~bad], new_lo])[order]
            half = np.concatenate([half[~bad], new_half])[order]
            coef = np.concatenate([coef[:, ~bad], new_coef], axis=1)[:, order]
            exact = np.concatenate([exact[~bad], new_exact])[order]
            parent = np.concatenate([parent[~bad], np.repeat(err[bad], 2)])[order]
        else:
            err, noise = self._errors(coef, exact, lo, half)
            allowed = np.maximum(tol, noise)
        self.starts = lo
        self.half = half
        self.centres = lo + half
        self.coef = np.ascontiguousarray(coef)  # (degree + 1, n_panels, 6 nv), highest power first
        self.max_error = float(err.max())
        self.tol = tol
        #: True when the measured error is within ``tol`` (or the rounding noise, see
        #: :meth:`_errors`) on every panel; never use the cache otherwise
        self.converged = bool((err <= allowed).all())
        self.s_lo, self.s_hi = float(edges[0]), float(edges[-1])
        self._panels: Array | None = None
        self._column_panels: dict[tuple[int, ...], Array] = {}
        self._column_coef: dict[tuple[int, ...], Array] = {}
        self._column_lists: dict[int, list[list[float]]] = {}
        self._centres_list: list[float] = []
        self._half_list: list[float] = []
        self._dcoef: Array | None = None
        self._vdcoef: Array | None = None
        self._starts_list: list[float] = []
        self._powers: NDArray[np.intp] = np.empty(0, dtype=np.intp)
        self._last_panel = 0  # where _panel looks first
        self._inertia_bounds: list[float] = []  # inertia_bound per panel, on first use

    def _fit(self, model: pin.Model, data: pin.Data, path: Path, lo: Array, half: Array
             ) -> tuple[Array, Array]:
        """The polynomials of the panels [lo, lo + 2 half] (``(degree + 1, n, 6 nv)``,
        from RNEA at their Chebyshev points) and the exact values at each panel's
        :data:`_CHECKS` (``(n, 2, 6 nv)``)."""
        p = self.degree
        nodes = np.cos(np.pi * (np.arange(p + 1) + 0.5) / (p + 1))  # Chebyshev, 1st kind
        vander = np.vander(nodes, p + 1)  # highest power first
        centre = lo + half
        pts = (centre[:, None] + half[:, None] * nodes[None, :]).ravel()
        chk = (centre[:, None] + half[:, None] * _CHECKS[None, :]).ravel()
        y = _stack(project(model, data, path, pts)).reshape(lo.size, p + 1, -1)
        exact = _stack(project(model, data, path, chk)).reshape(lo.size, _CHECKS.size, -1)
        self.n_evaluations += pts.size + chk.size
        # coefficients per panel: solve V c = y (V is well conditioned at Chebyshev nodes)
        coef = np.linalg.solve(vander, y.transpose(1, 0, 2).reshape(p + 1, -1))
        return coef.reshape(p + 1, lo.size, -1), exact

    def _errors(self, coef: Array, exact: Array, lo: Array, half: Array
                ) -> tuple[Array, Array]:
        """Per panel: the largest interpolation error at its checks, relative to the
        largest magnitude of each quantity (q, q', q'', M, C, g) over all checks, and
        the rounding noise of that measure, ROUNDING_NOISE · eps · |s| · |f'| (f' of
        the panel's polynomial at the checks) in the same units, at most
        :data:`CACHE_NOISE_MAX`. Next to a piece of a chord-knot spline 1.7e-7 long,
        q'' changes so fast that the rounding of s alone moves RNEA's exact values by
        ~4e-10 of the largest |q''|: no interpolant can be checked below that."""
        panels = np.arange(coef.shape[1])
        dcoef = coef[:-1] * np.arange(self.degree, 0, -1, dtype=float)[:, None, None]
        approx, slope = [], []
        for u in _CHECKS:
            uu = np.full(panels.size, u)
            approx.append(_horner(coef, panels, uu))
            slope.append(_horner(dcoef, panels, uu))
        nv = self.nv
        group = np.abs(exact).reshape(-1, 6, nv).max(axis=(0, 2))
        scale = np.repeat(np.maximum(group, 1e-12), nv)
        err = (np.abs(np.stack(approx, axis=1) - exact) / scale).max(axis=(1, 2))
        f_s = (np.abs(np.stack(slope, axis=1)) / scale).max(axis=(1, 2)) / half
        noise = ROUNDING_NOISE * _EPS * (np.abs(lo) + 2.0 * half) * f_s
        return np.asarray(err), np.minimum(noise, CACHE_NOISE_MAX)

    def covers(self, s: Array) -> bool:
        return bool(s.size) and float(s.min()) >= self.s_lo and float(s.max()) <= self.s_hi

    def _panel(self, s: float) -> int:
        """Panel of one s, as a bisection of ``starts`` gives it (clamped to the first
        and last panel), trying the last panel found first: the integrators' calls
        move monotonically in s, mostly within one panel."""
        st = self._starts_list
        if not st:
            st = self._starts_list = self.starts.tolist()
        k = self._last_panel
        if st[k] <= s and (k + 1 == len(st) or s < st[k + 1]):
            return k
        k = min(max(bisect_right(st, s) - 1, 0), len(st) - 1)
        self._last_panel = k
        return k

    def point(self, s: float, columns: tuple[int, ...] | None = None) -> Array:
        """The stacked interpolant at one s, ``(6 nv,)``, or only the given ``columns``
        of it: a panel look-up (see :meth:`_panel`) and one small matrix-vector
        product."""
        if self._panels is None:
            self._panels = np.ascontiguousarray(self.coef.transpose(1, 2, 0))
            self._powers = np.arange(self.degree, -1, -1)
        k = self._panel(s)
        u = (s - self.centres[k]) / self.half[k]
        if columns is None:
            return self._panels[k] @ (u ** self._powers)
        panels = self._column_panels.get(columns)
        if panels is None:
            panels = np.ascontiguousarray(self._panels[:, list(columns)])
            self._column_panels[columns] = panels
        return panels[k] @ (u ** self._powers)

    def point_list(self, s: float, columns: tuple[int, ...]) -> list[float]:
        """:meth:`point` of the given ``columns`` at one s as plain floats (bit for bit:
        Horner's scheme on floats would be ~2x faster for a few columns but rounds
        differently, and closed-loop simulations amplify that ~1e-16 past 1e-9)."""
        return self.point(s, columns).tolist()

    def column_point(self, s: float, column: int) -> float:
        """One column of :meth:`values` at one s as a plain float, bit for bit the
        value :meth:`values` gives (the same panel and Horner's scheme on floats): the
        scalar root finders' function, without the array set-up."""
        if not self._centres_list:
            self._centres_list, self._half_list = self.centres.tolist(), self.half.tolist()
        coef = self._column_lists.get(column)
        if coef is None:
            coef = self._column_lists[column] = self.coef[:, :, column].T.tolist()
        k = self._panel(s)
        u = (s - self._centres_list[k]) / self._half_list[k]
        c = coef[k]
        out = c[0]
        for ck in c[1:]:
            out = out * u + ck
        return out

    def column_values(self, s: Array, columns: tuple[int, ...]) -> Array:
        """The given ``columns`` of :meth:`values` at ``s``, ``(n, len(columns))``, bit
        for bit (each column's Horner scheme is independent of the others)."""
        coef = self._column_coef.get(columns)
        if coef is None:
            coef = self._column_coef[columns] = np.ascontiguousarray(self.coef[:, :, list(columns)])
        return _horner(coef, *self._locate(s))

    def inertia_bound(self, s: float) -> float:
        """An upper bound of max_i |M_i| on the panel of s: the largest sum of the
        absolute coefficients of an M_i polynomial (|u| ≤ 1 on a panel), enlarged by
        :data:`~kinoreach.tolerances.HORNER_BOUND_RTOL` for the rounding of an
        evaluation. Below ZERO_INERTIA_RTOL times it a joint's inertia needs the exact
        test; above it, it is not a zero-inertia joint anywhere on the panel."""
        if not self._inertia_bounds:
            nv = self.nv
            m = np.abs(self.coef[:, :, 3 * nv:4 * nv]).sum(axis=0).max(axis=1)
            self._inertia_bounds = (m * (1.0 + HORNER_BOUND_RTOL)).tolist()
        return self._inertia_bounds[self._panel(s)]

    def _locate(self, s: Array, direction: str = "right") -> tuple[NDArray[np.intp], Array]:
        """Panel of each s and the local coordinate u in [-1, 1] there. An s on the
        boundary of two panels (a path breakpoint, say) is in the panel right of it
        (``direction="right"``) or left of it (``"left"``, u = 1): its one-sided
        values and derivatives."""
        side: Literal["left", "right"] = "left" if direction == "left" else "right"
        k = np.minimum(np.maximum(np.searchsorted(self.starts, s, side=side) - 1, 0),
                       self.starts.size - 1)
        return k, (s - self.centres[k]) / self.half[k]

    def values(self, s: Array, direction: str = "right") -> Array:
        """The stacked interpolant ``[q, q', q'', M, C, g]`` at ``s``, ``(n, 6 nv)``
        (from the panel on the side ``direction`` of a panel boundary)."""
        return _horner(self.coef, *self._locate(s, direction))

    def _derivative_coef(self) -> Array:
        """The panel polynomials of d/ds of M, C, g (degree − 1)."""
        if self._dcoef is None:
            p = self.degree
            powers = np.arange(p, 0, -1, dtype=float)[:, None, None]
            self._dcoef = self.coef[:-1, :, 3 * self.nv:] * powers / self.half[None, :, None]
        return self._dcoef

    def derivatives(self, s: Array, direction: str = "right") -> DynamicsSlope:
        """d/ds of M, C and g at ``s`` (exact derivatives of the panel polynomials; at a
        path breakpoint, where they jump, the one-sided ones of ``direction``)."""
        y = _horner(self._derivative_coef(), *self._locate(s, direction))
        nv = self.nv
        return DynamicsSlope(M=y[:, :nv], C=y[:, nv:2 * nv], g=y[:, 2 * nv:])

    def sample(self, s: Array, direction: str = "right") -> PathSample:
        return PathSample.from_stacked(s, self.values(s, direction))

    def sample_with_derivatives(self, s: Array, direction: str = "right"
                                ) -> tuple[PathSample, DynamicsSlope]:
        """:meth:`sample` and :meth:`derivatives` at ``s`` (one-sided in ``direction``
        at a panel boundary), bit for bit, from one Horner scheme: the derivative
        polynomials, a degree lower, get a leading zero coefficient (0 · u + c = c
        exactly)."""
        if self._vdcoef is None:
            d = self._derivative_coef()
            pad = np.zeros((1, *d.shape[1:]))
            self._vdcoef = np.ascontiguousarray(
                np.concatenate([self.coef, np.concatenate([pad, d])], axis=2))
        y = _horner(self._vdcoef, *self._locate(s, direction))
        nv = self.nv
        d = y[:, 6 * nv:]
        return (PathSample.from_stacked(s, y[:, :6 * nv]),
                DynamicsSlope(M=d[:, :nv], C=d[:, nv:2 * nv], g=d[:, 2 * nv:]))


def _horner(coef: Array, k: NDArray[np.intp], u: Array) -> Array:
    """Evaluate the per-panel polynomials ``coef`` (deg+1, n_panels, m) of the panels
    ``k`` at local ``u`` (both (n,)); one row gather per degree keeps a large one in
    cache, a small one gathers all degrees at once (fewer calls, the same arithmetic)."""
    uu = u[:, None]
    if k.size * coef.shape[2] <= _HORNER_GATHER:
        g = coef.take(k, axis=1)
        out = g[0].copy()
        for c in g[1:]:
            out *= uu
            out += c
        return out
    out = coef[0].take(k, axis=0)
    for c in coef[1:]:
        out *= uu
        out += c.take(k, axis=0)
    return out


#: :func:`_horner` gathers every degree at once up to this many values per degree
_HORNER_GATHER = 20000


def _stack(smp: PathSample) -> Array:
    return np.concatenate([smp.q, smp.dq, smp.ddq, smp.M, smp.C, smp.g], axis=1)


class PathDynamics:
    """The projected dynamics of one robot along one path, as a problem samples them:
    from the :class:`DynamicsCache` where it covers s, else RNEA at every point.

    Parameters
    ----------
    model, data
        The pinocchio model and a data buffer.
    path
        The path.
    cache_tol
        The cache's tolerance (:class:`DynamicsCache`); ``None``: no cache.
    """

    def __init__(self, model: pin.Model, data: pin.Data, path: Path,
                 cache_tol: float | None) -> None:
        self.model, self.data, self.path = model, data, path
        #: number of path points at which the dynamics were evaluated (3 RNEA each)
        self.n_evaluations = 0
        self._tol = cache_tol
        self._cache: DynamicsCache | None = None

    def sample(self, s: Array) -> PathSample:
        """The sample at ``s`` (checked in [0, 1] by the caller)."""
        cache = self.cache
        if cache is not None and cache.covers(s):
            return cache.sample(s)
        return self.rnea(s)

    def rnea(self, s: Array) -> PathSample:
        """The sample at ``s`` from RNEA, never from the cache."""
        self.n_evaluations += s.shape[0]
        return project(self.model, self.data, self.path, s)

    @property
    def cache(self) -> DynamicsCache | None:
        """The cache, built on first use (its RNEA evaluations are counted in
        :attr:`n_evaluations`), or None if disabled or if it missed its tolerance."""
        if self._cache is None and self._tol is not None:
            cache = DynamicsCache(self.model, self.data, self.path, tol=self._tol)
            self.n_evaluations += cache.n_evaluations
            if not cache.converged:  # it missed its tolerance: RNEA at every point instead
                self._tol = None
                return None
            self._cache = cache
        return self._cache
