"""Exact integration of a frozen-row segment of an extreme trajectory (eqs. (10), (12)).

Along a segment of :func:`kinoreach.flow.backward.integrate_backward` the rows attaining
D = max D_i and A = min A_i are frozen (rows kD and kA: a joint's torque, or a joint's
acceleration). With constant limits each candidate of eqs. (2)–(3) is affine in
y = ṡ²,

    D_k = (τ_k − g_k − C_k y) / M_k      (τ_k the bound that makes it the lower one),

so dy/ds = 2u with u = D + λ(A − D) (10) is the *linear* equation

    y'(s) = a(s) y + b(s),
    a = −2 [(1 − λ) C_kD / M_kD + λ C_kA / M_kA],
    b =  2 [(1 − λ) (τ_kD − g_kD) / M_kD + λ (τ_kA − g_kA) / M_kA],

whose coefficients are rational functions of the dynamics cache's panel polynomials
(:class:`~kinoreach.model.dynamics.DynamicsCache`). Its solution is exact up to quadrature:
with A(s) = ∫ a from a panel's right end, y = φ y_right + ψ where φ = e^A and
ψ = e^A ∫ e^−A b. Both integrals are taken on the CHEB_POINTS Chebyshev points of
the second kind of each cache panel (split in SPLIT while needed) with the
antiderivative matrix of the interpolating polynomial: two small matrix products
for all sub-panels of a stretch at once, and the panels chain from right to left in
one pass. A sub-panel is accepted when the last two Chebyshev coefficients of a,
e^−A b, φ and ψ are below ``tol`` times each one's size (the interpolation error of
a resolved function) and the frozen rows keep their inertia (no sign change, |M_k|
above the zero-inertia threshold) at its points. What no sub-panel resolves (next to
a zero-inertia point of a frozen row, within 4^-MAX_SPLITS of a panel) is handed back
to the caller's adaptive integrator for that sub-panel. Close to such a pole no
sub-panel can be resolved to 1e-11: C_k/M_k changes by a relative ~ulp(s)/distance
between neighbouring floats of s, and Chebyshev tails stall at that noise; the
tolerance there is that noise (:func:`_rounding_noise`), which bounds what any
integrator in s can reach.

Exits are looked for at every other Chebyshev point (denser than an adaptive
integrator's steps): y above C_u², below C_l², or a frozen row no longer the active one (the
switch function of the caller), and refined by Brent's method on the dense output,
which is the Chebyshev series of y per sub-panel (:class:`ChebyshevOutput`).
"""

from __future__ import annotations

import math
import weakref
from bisect import bisect_left, bisect_right
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._util.rows import row_all, row_max, row_min
from ..model.dynamics import DynamicsCache, PathSample, _horner
from ..tolerances import ZERO_INERTIA_RTOL
from ..xset.candidates import affine_coefficients
from ..xset.problem import Problem

if TYPE_CHECKING:  # scipy.integrate is imported where it is used (start-up time)
    from scipy.integrate import OdeSolution

Array = NDArray[np.float64]

#: Chebyshev points per sub-panel (a polynomial of degree CHEB_POINTS − 1)
CHEB_POINTS = 25

#: exits and switches are looked for at every CHECK_STRIDE-th point of a sub-panel
#: (13 of 25, both ends included: still several per step of an adaptive integrator)
CHECK_STRIDE = 2

#: an unresolved sub-panel is split in this many, at most MAX_SPLITS times before
#: the segment is handed back (sub-panels down to 4^-6 = 1/4096 of a cache panel)
SPLIT, MAX_SPLITS = 4, 6

#: largest |∫ a ds| over one sub-panel (e^A stays far from overflow)
MAX_EXPONENT = 30.0

#: smallest relative Chebyshev tail asked for (the rounding of the cache's polynomials
#: and of e^A leaves tails of ~1e-15: a tighter rtol would resolve nothing)
TAIL_RTOL_MIN = 1e-13

#: multiple of eps · |s| · |f'| taken as the rounding noise of a coefficient f at a point
ROUNDING_NOISE = 4.0
_EPS = float(np.finfo(float).eps)

#: the rounding-noise allowance is at most this (relative; ~4 eps / distance reaches
#: it ~1e-9 of s from a pole): closer, the sub-panel is handed back to the adaptive
#: integrator. A lower cap hands back many more sub-panels next to poles, each of them
#: then costing the adaptive integrator's small steps
NOISE_RTOL_MAX = 1e-6

#: a state is outside X at a Chebyshev point when y > C_u² (1 + EXIT_RTOL) (or below
#: C_l² by EXIT_RTOL · C_u²), relative to C_u² however small it is; the exit itself is
#: then located at the sign change of y − C_u² nearest to the right (:func:`_refine`)
EXIT_RTOL = 1e-10

#: the frozen rows are no longer the active ones where their margin is below
#: −SWITCH_RTOL |D_kD| (here and in the grid checks of :mod:`kinoreach.flow.backward`):
#: relative to the accelerations alone, as the problem's scale is arbitrary; an
#: absolute floor (1 + |D_kD|) hid every switch among accelerations of ~SWITCH_RTOL
#: (joint acceleration limits of 1e-9 and less), and Z_u rose above the true set
SWITCH_RTOL = 1e-9

#: Brent's tolerance on the s of an exit or switch (the one of :mod:`kinoreach.flow.backward`)
JUMP_XTOL = 1e-14

#: :class:`ChebyshevOutput` evaluates up to this many points one at a time: its
#: scalar recurrence rounds as the array one does, and 16 points take ~75 µs that way
#: against ~100 µs of array set-up (the dense output of a trajectory hands each of
#: its interpolants the few points in its span)
SCALAR_POINTS = 16

#: pieces (cache panels) per stretch integrated at once, first and most (doubling in
#: between): a trajectory that leaves X soon costs a few, a long one few passes.
#: The first cache panel is cut into pieces growing 8-fold from FIRST_WIDTH
#: (relative) at the start, and exits are looked for on the resolved run from the
#: start after each split level: Algorithm 2's trajectories often meet V again at
#: once (next to a zero-inertia point, within 1e-10 of s and less) and start next to a
#: pole of C_k / M_k, where a panel is slow to resolve
FIRST_CHUNK, MAX_CHUNK, FIRST_WIDTH = 4, 128, 1e-9
_GRADES = 8.0 ** np.arange(12) - 1.0  # the pieces' ends are s_hi − FIRST_WIDTH · _GRADES / 7


@cache
def _chebyshev(n: int) -> tuple[Array, Array, Array]:
    """Points x_j = cos(πj/(n−1)) (1 … −1), the matrix taking values at them to the
    antiderivative F with F(1) = 0 at them (exact for the interpolating polynomial),
    and the matrix taking values to Chebyshev coefficients."""
    from numpy.polynomial import chebyshev

    N = n - 1
    x = np.cos(np.pi * np.arange(n) / N)
    t = np.cos(np.outer(np.arange(n), np.arange(n)) * np.pi / N)  # T_k(x_j), symmetric
    tinv = np.linalg.inv(t)
    q = np.column_stack([chebyshev.chebval(x, chebyshev.chebint(tinv[:, i], lbnd=1.0))
                         for i in range(n)]).astype(float)
    return x, q, tinv.astype(float)


class ChebyshevOutput:
    """y on consecutive sub-panels as Chebyshev series: an interpolant of
    :class:`scipy.integrate.OdeSolution` (from ``s_hi`` down to ``s_lo``), called as a
    :class:`scipy.integrate.DenseOutput` is.

    ``lo``, ``hw`` (ascending): left ends and half-widths of the sub-panels;
    ``coef`` ``(m, n)``: the coefficients of y on each, in u = (s − mid) / hw.
    """

    def __init__(self, s_hi: float, s_lo: float, lo: Array, hw: Array, coef: Array) -> None:
        self.t_old, self.t = s_hi, s_lo
        self.t_min, self.t_max = min(s_hi, s_lo), max(s_hi, s_lo)
        self.lo, self.mid, self.coef = lo, lo + hw, coef
        with np.errstate(divide="ignore"):
            self.inv_hw = np.where(hw > 0.0, 1.0 / hw, 0.0)  # a zero-width piece: u = 0
        self._lo_list = lo.tolist()
        self._mid_list: list[float] = []
        self._inv_hw_list: list[float] = []
        self._coef_lists: dict[int, tuple[float, list[float]]] = {}

    def value(self, ts: float) -> float:
        """y at one s as a float (root finding): no array set-up."""
        lo = self._lo_list
        if not self._mid_list:
            self._mid_list, self._inv_hw_list = self.mid.tolist(), self.inv_hw.tolist()
        p = min(max(bisect_right(lo, ts) - 1, 0), len(lo) - 1)
        u = min(max((ts - self._mid_list[p]) * self._inv_hw_list[p], -1.0), 1.0)
        c = self._coef_lists.get(p)
        if c is None:
            row = self.coef[p].tolist()
            c = self._coef_lists[p] = (row[0], row[:0:-1])
        b1 = b2 = 0.0
        for ck in c[1]:  # Clenshaw's recurrence, as for arrays below
            b1, b2 = ck + 2.0 * u * b1 - b2, b1
        return c[0] + u * b1 - b2

    def __call__(self, s: float | Array) -> Array:
        """y at one s (shape (1,)) or at an array of s (shape (1, n))."""
        t = np.asarray(s, dtype=float)
        if t.ndim == 0:  # one s (root finding): no array set-up
            return np.array([self.value(float(t))])
        if t.ndim == 1 and 0 < t.size <= SCALAR_POINTS:  # the same bits, sooner
            return np.array([[self.value(x) for x in t.tolist()]])
        ps = np.minimum(np.maximum(np.searchsorted(self.lo, t, side="right") - 1, 0),
                        self.lo.size - 1)
        uu = np.minimum(np.maximum((t - self.mid[ps]) * self.inv_hw[ps], -1.0), 1.0)
        # Clenshaw's recurrence on the coefficients of each point's sub-panel
        c = self.coef[ps].T
        two_u = 2.0 * uu
        v1 = np.zeros(t.size)
        v2 = np.zeros(t.size)
        for k in range(c.shape[0] - 1, 0, -1):
            nxt = two_u * v1
            nxt += c[k]  # c_k + 2u v1 − v2, as the scalar path rounds it
            nxt -= v2
            v1, v2 = nxt, v1
        return (c[0] + uu * v1 - v2)[None, :]


@dataclass(frozen=True)
class FrozenSegment:
    """What :func:`integrate_frozen` returns, shaped like :func:`scipy.integrate.solve_ivp`'s
    result for the caller: ``t`` (the sub-panel ends, from the start down to the end),
    ``y`` ``(1, len(t))``, ``sol`` (dense output), ``status`` (1: an exit event, 0: the
    end or a hand-back at ``t[-1]``), ``t_events`` (upper, lower, switch) and
    ``nodes`` (the Chebyshev points checked, descending: where zero inertia is checked);
    after a hand-back, ``resume``: where the exact integration may be tried again (the
    left end of the sub-panel it could not resolve), else nan."""

    t: Array
    y: Array
    sol: OdeSolution | None
    status: int
    t_events: list[Array]
    nodes: Array
    resume: float


@dataclass
class _Stretch:
    """Accepted sub-panels, right to left: ends, the points checked, y's coefficients."""

    hi: list[Array]
    lo: list[Array]
    s: list[Array]
    coef: list[Array]


def applies(problem: Problem) -> bool:
    """Whether segments of ``problem`` can be integrated here: constant limits and a
    dynamics cache that met its tolerance (the closed-form strategy of X)."""
    return problem.xset.closed_form and problem.dynamics_cache is not None


@dataclass(frozen=True)
class _Term:
    """One frozen row of u = (1 − λ) D_kD + λ A_kA: its weight, its M, C (and g) among
    the evaluated columns, its group's M columns (the zero-inertia scale) and its
    bounds (``low``: the row gives D, else A)."""

    weight: float
    m: int
    c: int
    g: int | None
    group: slice
    tau_min: float
    tau_max: float
    low: bool


#: the equations built per dynamics cache (of one problem, whose rows and limits do
#: not change), by (λ, kD, kA); kept only while the cache lives
_EQUATIONS: weakref.WeakKeyDictionary[DynamicsCache, dict[tuple[float, int, int], _Equation]] = \
    weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class _Equation:
    """The linear equation of one frozen mode: the cache's panel polynomials of the
    columns it reads (``coef``, (degree + 1, panels, columns)) and its terms."""

    cache: DynamicsCache
    coef: Array
    terms: tuple[_Term, ...]
    #: the cache panels' right ends, and their left ends as floats (for bisection)
    ends: Array
    starts_list: list[float]

    @classmethod
    def of(cls, problem: Problem, lam: float, mode: tuple[int, int]) -> _Equation:
        """The equation of ``mode``, built once per problem, λ and mode (a reach-avoid
        set integrates the same few modes in many segments)."""
        cache_ = problem.dynamics_cache
        assert cache_ is not None
        known = _EQUATIONS.setdefault(cache_, {})
        key = (float(lam), int(mode[0]), int(mode[1]))
        eq = known.get(key)
        if eq is None:
            eq = known[key] = cls._build(problem, cache_, lam, mode)
        return eq

    @classmethod
    def _build(cls, problem: Problem, cache_: DynamicsCache, lam: float,
               mode: tuple[int, int]) -> _Equation:
        nv, rows = problem.robot.nv, problem.rows
        cols: list[int] = []

        def col(c: int) -> int:
            if c not in cols:
                cols.append(c)
            return cols.index(c)

        terms = []
        for weight, k, low in ((1.0 - lam, mode[0], True), (lam, mode[1], False)):
            if weight == 0.0:
                continue
            if k < nv:  # a torque row: M_k, C_k, g_k, scale max_j |M_j|
                base = [col(3 * nv + j) for j in range(nv)]
                m, c, g = base[k], col(4 * nv + k), col(5 * nv + k)
            else:  # an acceleration row: q'_j, q''_j, 0, scale max_i |q'_i|
                j = k % nv
                base = [col(nv + i) for i in range(nv)]
                m, c, g = base[j], col(2 * nv + j), None
            terms.append(_Term(weight, m, c, g, slice(min(base), max(base) + 1),
                               float(rows.tau_min[k]), float(rows.tau_max[k]), low))
        assert all(t.group.stop - t.group.start == nv for t in terms)  # contiguous
        return cls(cache_, np.ascontiguousarray(cache_.coef[:, :, cols]), tuple(terms),
                   cache_.starts + 2.0 * cache_.half, cache_.starts.tolist())

    def coefficients(self, panel: NDArray[np.intp], s: Array
                     ) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
        """``(a, b, b_scale, ok)`` at the nodes ``s`` (m, n) of sub-panels of the cache
        panels ``panel``: ``b_scale`` per sub-panel is the size of the terms that make b
        (Σ 2 w (|τ_k| + |g_k|) / |M_k|, which b may cancel to rounding: a D and an A of
        one row with symmetric limits and g ≡ 0); ``ok`` per sub-panel: the frozen rows
        keep the sign of their inertia and stay above the zero-inertia threshold of
        their group at every node."""
        c_ = self.cache
        k = np.repeat(panel, s.shape[1])
        v = _horner(self.coef, k, (s.ravel() - c_.centres[k]) / c_.half[k])
        a = np.zeros(v.shape[0])
        b = np.zeros(v.shape[0])
        b_size = np.zeros(v.shape[0])
        ok = np.ones(s.shape[0], dtype=bool)
        for term in self.terms:
            m, c = v[:, term.m], v[:, term.c]
            g = v[:, term.g] if term.g is not None else np.zeros(v.shape[0])
            thresh = ZERO_INERTIA_RTOL * row_max(np.abs(v[:, term.group]))
            pos = (m > 0).reshape(s.shape)
            ok &= (pos.all(axis=1) | (~pos).all(axis=1)) \
                & (np.abs(m) > thresh).reshape(s.shape).all(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                # y' = 2u: the row's D_k (or A_k) = a_k + b_k y, weighted by (1 − λ) or λ
                aD, bD, aA, bA = affine_coefficients(m, c, g, term.tau_min, term.tau_max)
                a += 2.0 * term.weight * (bD if term.low else bA)
                b += 2.0 * term.weight * (aD if term.low else aA)
                tau = np.where((m >= 0.0) == term.low, term.tau_min, term.tau_max)
                b_size += 2.0 * term.weight * (np.abs(tau) + np.abs(g)) / np.abs(m)
        a2, b2 = a.reshape(s.shape), b.reshape(s.shape)
        ok &= row_all(np.isfinite(a2)) & row_all(np.isfinite(b2))
        b_scale = np.where(ok, row_max(b_size.reshape(s.shape)), 0.0)
        return a2, b2, b_scale, ok


def _resolved(values: Array, tinv: Array, tol: Array | float, scale: Array | float = 0.0
              ) -> NDArray[np.bool_]:
    """Per row of ``values`` (k, m, n: k functions stacked): the last two Chebyshev
    coefficients of all k are below ``tol`` (per row) times each one's largest
    absolute value, or times its ``scale`` (k, m) where that is larger (a function
    that is rounding noise around 0). The stacked product takes each (m, n) slice
    on its own, as an unstacked one would."""
    coef = values @ tinv.T
    tail = np.abs(coef[..., -2:]).max(axis=-1)
    ok = tail <= tol * np.maximum(np.abs(values).max(axis=-1), scale) + 1e-300
    return np.asarray(ok.all(axis=0))


def _rounding_noise(s: Array, *fs: Array) -> Array:
    """Per row: the relative error of ``f`` at the points ``s`` (m, n) that the rounding
    of s alone causes, ROUNDING_NOISE · eps · |s| · max |f'| / max |f| (f' from
    neighbouring points), the largest of the functions ``fs``. Next to a pole of
    C_k / M_k it is far above 1e-11: no sub-panel, however small, has Chebyshev tails
    below it."""
    s_eps = ROUNDING_NOISE * _EPS * row_max(np.abs(s))
    f = np.stack(fs)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.abs(np.diff(f, axis=-1) / np.diff(s, axis=1)).max(axis=-1)
        noise = s_eps * slope / np.abs(f).max(axis=-1)
    return np.asarray(np.where(np.isfinite(noise), noise, 0.0).max(axis=0))


def _solve(eq: _Equation, lo: Array, hi: Array, panel: NDArray[np.intp], tol: float):
    """The linear equation on the sub-panels [lo, hi] of the cache panels ``panel`` by
    its integrating factor: with A(s) = ∫ a from the right end, φ = e^A and
    ψ = e^A ∫ e^−A b, both from the antiderivative matrix of the Chebyshev points.
    Returns node s, φ and ψ at the nodes (each (m, n)) and which sub-panels are
    resolved (and keep |A| ≤ MAX_EXPONENT)."""
    x, qmat, tinv = _chebyshev(CHEB_POINTS)
    hw = 0.5 * (hi - lo)
    s = (lo + hw)[:, None] + hw[:, None] * x[None, :]
    a, b, b_scale, ok = eq.coefficients(panel, s)
    a = np.where(ok[:, None], a, 0.0)
    b = np.where(ok[:, None], b, 0.0)
    big = hw[:, None] * (a @ qmat.T)  # A at the nodes, 0 at the right end
    ok &= row_max(np.abs(big)) <= MAX_EXPONENT
    big = np.where(ok[:, None], big, 0.0)
    phi = np.exp(big)
    w = b / phi
    psi = phi * (hw[:, None] * (w @ qmat.T))
    # b, e^-A b and psi are measured against the size of b's terms too
    w_scale = b_scale / row_min(phi)
    psi_scale = 2.0 * hw * w_scale * row_max(phi)

    # the tails are asked to be below tol, or below the noise that the rounding of s
    # leaves in a and b (next to a zero-inertia point of a frozen row)
    zero = np.zeros(a.shape[0])
    scales = np.stack([zero, w_scale, zero, psi_scale])

    def resolved(rows: NDArray[np.intp] | slice, tols: Array | float) -> NDArray[np.bool_]:
        return _resolved(np.stack([a[rows], w[rows], phi[rows], psi[rows]]), tinv, tols,
                         scales[:, rows])

    good = ok & resolved(slice(None), tol)
    again = np.flatnonzero(ok & ~good)
    if again.size:
        noise = np.minimum(_rounding_noise(s[again], a[again], b[again]), NOISE_RTOL_MAX)
        more = noise > tol
        if more.any():
            good[again[more]] = resolved(again[more], noise[more])
    return s, phi, psi, good


def _resolve_levels(eq: _Equation, lo: Array, hi: Array, panel: NDArray[np.intp],
                    tol: float):
    """Resolve the cache-panel pieces [lo, hi] (descending), splitting the unresolved
    ones up to MAX_SPLITS times, and yield after each split level the accepted
    sub-panels that now join the run from the right end (every piece right of them is
    accepted): their ends, cache panels, node s, φ and ψ, right to left, with
    ``cut = None``. The caller may stop early (an exit in that run makes the rest
    moot). If a piece stays unresolved, the last yield has no sub-panels and
    ``cut``: the right end of the first such piece, ``resume``: its left end."""
    held: list[tuple[Array, ...]] = []  # accepted pieces left of an unresolved one
    for level in range(MAX_SPLITS + 1):
        s, phi, psi, good = _solve(eq, lo, hi, panel, tol)
        held.append((hi[good], lo[good], panel[good], s[good], phi[good], psi[good]))
        bad = ~good
        front = float(hi[bad].max()) if bad.any() else -math.inf
        pool = tuple(np.concatenate(z) for z in zip(*held))
        ready = pool[1] >= front
        order = np.flatnonzero(ready)[np.argsort(-pool[0][ready])]
        if order.size:
            yield (*(z[order] for z in pool), None, math.nan)
        held = [tuple(z[~ready] for z in pool)]
        if not bad.any():
            return
        lo, hi, panel = lo[bad], hi[bad], panel[bad]
        if level == MAX_SPLITS:  # the unresolved pieces themselves (not split again)
            break
        cuts = lo[:, None] + (hi - lo)[:, None] * (np.arange(SPLIT + 1) / SPLIT)[None, :]
        cuts[:, -1] = hi
        lo, hi = cuts[:, :-1].ravel(), cuts[:, 1:].ravel()
        panel = np.repeat(panel, SPLIT)
        wide = hi > lo  # a piece a few ulps wide splits into empty ones (and >= 1 not)
        lo, hi, panel = lo[wide], hi[wide], panel[wide]
    worst = int(np.argmax(hi))
    empty = np.empty(0)
    yield (empty, empty, np.empty(0, dtype=np.intp), np.empty((0, CHEB_POINTS)),
           np.empty((0, CHEB_POINTS)), np.empty((0, CHEB_POINTS)), float(hi[worst]),
           float(lo[worst]))


def _chain(y_right: float, phi: Array, psi: Array) -> Array:
    """y at the nodes of consecutive sub-panels (right to left): each panel's right
    end is the left end of the one before, y = y_right φ + ψ."""
    out = np.empty(phi.shape[0])
    end_phi, end_psi = phi[:, -1].tolist(), psi[:, -1].tolist()
    y = y_right
    for p in range(phi.shape[0]):
        out[p] = y
        y = y * end_phi[p] + end_psi[p]
    return out[:, None] * phi + psi


def _first_exit(problem: Problem, lam: float, mode: tuple[int, int], y: Array,
                smp: PathSample) -> tuple[int, list[int]] | None:
    """The first point (index into the descending ``smp.s``, > 0) where y is outside X
    or a frozen row is not the active one, and the events found there (0 upper,
    1 lower, 2 switch), or None. y is outside X beyond :data:`EXIT_RTOL` of C_u²."""
    lo_sq, up_sq = problem.bounds_sq_at(smp, check=False)
    # relative to C_u² (an absolute floor let y run 1e-10 above a C_u² of 1e-7)
    tol = EXIT_RTOL * np.where(np.isfinite(up_sq), np.abs(up_sq), 1.0) + 1e-300
    D, A = problem.accel_candidates_at(smp, np.sqrt(np.maximum(y, 0.0)))
    flags = [y > up_sq + tol, y < lo_sq - tol, lost_active(D, A, lam, mode)]
    n = y.size
    first = [int(np.argmax(f[1:])) + 1 if f[1:].any() else n for f in flags]
    j = min(first)
    return None if j == n else (j, [e for e in range(3) if first[e] == j])


def lost_active(D: Array, A: Array, lam: float, mode: tuple[int, int]) -> NDArray[np.bool_]:
    """Where the frozen rows ``mode`` are no longer the active ones, given the per-row
    candidates ``D``, ``A`` (n, K) of n states: the margin of :func:`switch_margin` below
    −:data:`SWITCH_RTOL` |D_kD|."""
    kD, kA = mode
    g = np.full(D.shape[0], np.inf)
    with np.errstate(invalid="ignore"):
        if lam < 1.0 and D.shape[1] > 1:
            others = D.copy()
            others[:, kD] = -np.inf
            g = D[:, kD] - row_max(others)
        if lam > 0.0 and A.shape[1] > 1:
            others = A.copy()
            others[:, kA] = np.inf
            g = np.minimum(g, row_min(others) - A[:, kA])
    ref = np.abs(np.where(np.isfinite(D[:, kD]), D[:, kD], 0.0))
    return ~(g >= -SWITCH_RTOL * ref)


def switch_margin(candidates: tuple[list[float], list[float]], lam: float,
                  mode: tuple[int, int]) -> float:
    """≥ 0 while the frozen rows ``mode`` are the active ones among the per-row
    ``candidates`` (D_i, A_i) of one state (eqs. (2)–(3)): the margin of D_kD over the
    other D_i, and of the other A_i over A_kA."""
    D, A = candidates
    kD, kA = mode
    g = math.inf
    if lam < 1.0:
        g = D[kD] - max(d for i, d in enumerate(D) if i != kD) if len(D) > 1 else 1.0
    if lam > 0.0 and len(A) > 1:
        g = min(g, min(a for i, a in enumerate(A) if i != kA) - A[kA])
    return g if math.isfinite(g) else (1.0 if g > 0 else -1.0)


def _refine(problem: Problem, lam: float, mode: tuple[int, int], event: int,
            dense: ChebyshevOutput, s_nodes: Array, j: int) -> float:
    """The event's root right of node ``j`` of the descending ``s_nodes`` (the event
    holds there, beyond its tolerance) by Brent's method on the dense output: between
    node j and the nearest node to its right where the event function has the other
    sign (it may hold within its tolerance at the nodes between), or ``s_nodes[0]``
    if it holds at all of them."""
    def f(s: float) -> float:
        y = dense.value(s)
        if event == 2:
            return switch_margin(problem.xset.accel_candidates_point(s, y), lam, mode)
        return y - problem.xset.boundary_sq_point("upper" if event == 0 else "lower", s)

    a = float(s_nodes[j])
    fa = f(a)
    for k in range(j - 1, -1, -1):
        b = float(s_nodes[k])
        fb = f(b)
        if fb == 0.0:
            return b
        if fa * fb < 0:
            break
        a, fa = b, fb
    else:
        return float(s_nodes[0])
    from scipy.optimize import brentq  # here: scipy.optimize costs ~0.4 s of start-up
    root = float(brentq(f, a, b, xtol=JUMP_XTOL))
    # at a jump of the boundary (a knot of a chord-knot spline) the root may fall on
    # its outside: keep the inside end of the final bracket
    nudged = min(b, root + 2.0 * JUMP_XTOL)
    return nudged if f(root) * fb < 0 and f(nudged) * fb > 0 else root


def integrate_frozen(problem: Problem, lam: float, mode: tuple[int, int], s_hi: float,
                     s_lo: float, y_hi: float, rtol: float) -> FrozenSegment:
    """Integrate dy/ds = 2u (10) with the rows ``mode`` frozen from (s_hi, y_hi) down to
    ``s_lo``, or to the first exit from X or switch of the active rows, or to the
    first point no sub-panel resolves (see the module docstring).

    ``rtol`` bounds the Chebyshev tails (a tenth of it, relative, and at least
    :data:`TAIL_RTOL_MIN`); needs :func:`applies`.
    """
    eq = _Equation.of(problem, lam, mode)
    cache_ = eq.cache
    tol = max(0.1 * rtol, TAIL_RTOL_MIN)
    starts, ends = cache_.starts, eq.ends
    last = starts.size - 1
    k_hi = min(max(bisect_left(eq.starts_list, s_hi) - 1, 0), last)
    k_lo = min(max(bisect_right(eq.starts_list, s_lo) - 1, 0), last)
    panels = np.arange(k_hi, k_lo - 1, -1)
    p_lo = np.maximum(starts[panels], s_lo)
    p_hi = np.minimum(ends[panels], s_hi)
    use = p_hi > p_lo
    panels, p_lo, p_hi = panels[use], p_lo[use], p_hi[use]
    # the first cache panel in pieces growing 8-fold from FIRST_WIDTH at the start
    graded = 0
    if panels.size:
        edges = s_hi - FIRST_WIDTH * max(1.0, abs(s_hi)) * _GRADES / 7.0
        edges = np.append(edges[edges > p_lo[0]], p_lo[0])
        graded = edges.size - 2  # pieces more than the panel
        panels = np.concatenate([np.full(edges.size - 1, panels[0]), panels[1:]])
        p_lo = np.concatenate([edges[1:], p_lo[1:]])
        p_hi = np.concatenate([edges[:-1], p_hi[1:]])
    acc = _Stretch([], [], [], [])
    x, _, tinv = _chebyshev(CHEB_POINTS)
    y_right, start, size = float(y_hi), 0, graded + FIRST_CHUNK
    status, events, s_end = 0, [np.empty(0), np.empty(0), np.empty(0)], float(s_lo)
    resume = math.nan
    done = False
    while start < panels.size and not done:
        sl = slice(start, start + size)
        size = 2 * FIRST_CHUNK if start == 0 else min(2 * size, MAX_CHUNK)
        start = sl.stop
        for hi, lo, pan, s, phi, psi, cut, res in _resolve_levels(
                eq, p_lo[sl], p_hi[sl], panels[sl], tol):
            if cut is not None:  # handed back at cut
                s_end, resume, done = cut, res, True
                break
            y = _chain(y_right, phi, psi)
            # exits are looked for at every CHECK_STRIDE-th point (both ends included)
            checked = s[:, ::CHECK_STRIDE]
            flat_s, flat_y = checked.ravel(), y[:, ::CHECK_STRIDE].ravel()
            kk = np.repeat(pan, checked.shape[1])
            smp = PathSample.from_stacked(flat_s, _horner(
                cache_.coef, kk, (flat_s - cache_.centres[kk]) / cache_.half[kk]))
            hit = _first_exit(problem, lam, mode, flat_y, smp)
            acc.hi.append(hi)
            acc.lo.append(lo)
            acc.s.append(checked)
            acc.coef.append(y @ tinv.T)
            if hit is not None:  # the first of the events flagged at node j (going left)
                j, flagged = hit
                dense = _dense(acc, s_hi, float(lo[-1]))
                roots = [_refine(problem, lam, mode, e, dense, flat_s, j) for e in flagged]
                s_end = max(roots)
                status = 1
                events[flagged[roots.index(s_end)]] = np.array([s_end])
                done = True
                break
            y_right = float(y[-1, -1])
    if not acc.hi:  # handed back at the start: nothing resolved
        return _empty(s_hi, y_hi, resume)
    if not s_end < s_hi:  # an event at the start (a tangency): the caller's integrator
        return _empty(s_hi, y_hi, math.nan)
    dense = _dense(acc, s_hi, s_end)
    t = np.concatenate([[s_hi], np.maximum(dense.lo, s_end)])
    if t[-1] != s_end:
        t = np.append(t, s_end)
    t = np.unique(t)[::-1]
    yv = dense(t)
    nodes = np.concatenate([z.ravel() for z in acc.s])
    from scipy.integrate import OdeSolution

    return FrozenSegment(t=t, y=yv, sol=OdeSolution(np.array([s_hi, s_end]), [dense]),
                         status=status, t_events=events,
                         nodes=np.unique(nodes[nodes >= s_end])[::-1],
                         resume=resume if status == 0 and s_end > s_lo else math.nan)


def _dense(acc: _Stretch, s_hi: float, s_lo: float) -> ChebyshevOutput:
    """The dense output on [s_lo, s_hi] of the sub-panels accepted so far."""
    his, los = np.concatenate(acc.hi), np.concatenate(acc.lo)
    keep = his > s_lo
    order = np.argsort(los[keep])
    his, los = his[keep][order], los[keep][order]
    return ChebyshevOutput(s_hi, s_lo, los, 0.5 * (his - los),
                           np.concatenate(acc.coef)[keep][order])


def _empty(s_hi: float, y_hi: float, resume: float) -> FrozenSegment:
    """No progress: the caller's integrator takes over at ``s_hi``."""
    return FrozenSegment(t=np.array([s_hi]), y=np.array([[y_hi]]), sol=None,
                         status=0, t_events=[np.empty(0)] * 3, nodes=np.array([s_hi]),
                         resume=resume)
