"""How X is evaluated: a strategy chosen once per problem.

:class:`Numeric` works for any torque limits: candidate columns at path samples and
one-sided differences for slopes. :class:`ClosedForm` is the strategy for constant
torque limits with a dynamics cache: per-joint D_i / A_i and the pair bounds in plain
Python at one s (the integrators' hot path), exact slopes of the pair candidates from
the cache's derivatives, and the zero-inertia relabelling of pairs. Where the cache
does not cover the points asked for, it does what :class:`Numeric` does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._util.roots import illinois
from ..model.dynamics import DynamicsCache, DynamicsSlope, PathSample, _horner
from ..model.limits import ConstantTorqueLimit
from ..tolerances import KINK_XTOL, SLOPE_SPREAD_RTOL, SLOPE_STEP, ZERO_INERTIA_RTOL
from .candidates import (
    BoundaryColumns,
    Candidates,
    Side,
    accel_candidates,
    accel_candidates_point,
    active,
    envelope,
    envelope_slope,
    one_sided_difference,
    tied,
    torque_lower_slopes,
    torque_pair_candidates,
    torque_sq_bounds_point,
)

if TYPE_CHECKING:
    from .table import BoundaryTable

Array = NDArray[np.float64]
Sampler = Callable[[Array], PathSample]


def _step(direction: str) -> float:
    """The signed step of a one-sided difference (:data:`SLOPE_STEP`)."""
    return SLOPE_STEP if direction == "right" else -SLOPE_STEP


def _steps(s: Array, direction: str, breakpoints: Array) -> Array:
    """Per point, the signed step of a one-sided difference: :data:`SLOPE_STEP`, or a quarter
    the distance to the next path breakpoint on that side if nearer (a difference
    across a knot mixes two pieces: a slope of -6.3e5 where the piece's is +7.6e3)."""
    h = np.full(s.shape, SLOPE_STEP)
    if breakpoints.size:
        if direction == "right":
            k = np.searchsorted(breakpoints, s, side="right")
            gap = np.where(k < breakpoints.size, breakpoints[np.minimum(k, breakpoints.size - 1)]
                           - s, np.inf)
        else:
            k = np.searchsorted(breakpoints, s, side="left") - 1
            gap = np.where(k >= 0, s - breakpoints[np.maximum(k, 0)], np.inf)
        h = np.where(gap > 0, np.minimum(h, 0.25 * gap), h)  # s + 2h stays short of it
    return h if direction == "right" else -h


class Numeric:
    """X for any torque limits, from candidate columns at path samples.

    Parameters
    ----------
    candidates
        The problem's :class:`~kinoreach.xset.candidates.Candidates`.
    sample
        ``sample(s)``: the path sample at an array of s (cache or RNEA).
    breakpoints
        The path's breakpoints: a one-sided difference stays on one side of them.
    """

    #: X(s) is not known in closed form: no exact segments, no screens by the rows
    closed_form: bool = False

    def __init__(self, candidates: Candidates, sample: Sampler,
                 breakpoints: Array | None = None) -> None:
        self.candidates = candidates
        self.layout = candidates.layout
        self.sample = sample
        self.breakpoints = np.sort(np.asarray(breakpoints if breakpoints is not None else [],
                                              dtype=float))
        self._last_point: PathSample | None = None
        self._last_bounds: tuple[float, float, float] | None = None

    # ---------------------------------------------------------- one state at a time
    def sample_point(self, s: float) -> PathSample:
        """The sample at one s, remembering the last point (the integrators ask for
        the same s in the right-hand side and in the event functions)."""
        cached = self._last_point
        if cached is not None and cached.s[0] == s:
            return cached
        smp = self.sample(np.array([float(s)]))
        self._last_point = smp
        return smp

    def one_sided_sample(self, s: Array, direction: str) -> PathSample:
        """The sample at ``s`` as the limit from the right or left (``direction``) at a
        path breakpoint, where the dynamics cache's panels meet; RNEA here (the path
        and its first two derivatives are continuous there: one value)."""
        return self.sample(s)

    def inertia(self, s: Array) -> Array:
        """M(s) of the path dynamics at ``s``, ``(n, nv)`` (the sample's ``M``)."""
        return self.sample(s).M

    def inertia_point(self, s: float, joint: int) -> float:
        """M_joint(s) at one s (the function of the root finders of zero inertia)."""
        return float(self.sample_point(s).M[0, joint])

    def accel_candidates_point(self, s: float, y: float) -> tuple[list[float], list[float]]:
        """Per-joint ``(D_i, A_i)`` at one state (s, ṡ² = y), so that D = max D_i and
        A = min A_i (eqs. (2)–(3)); ``(-inf, inf)`` for zero-inertia joints (y ≥ 0)."""
        smp = self.sample_point(s)
        rows = self.candidates.rows
        D, A = accel_candidates(rows.sample(smp), np.array([math.sqrt(max(y, 0.0))]), rows)
        return D[0].tolist(), A[0].tolist()

    def joint_accel_point(self, s: float, y: float, joint: int) -> tuple[float, float]:
        """``(D_i, A_i)`` of one joint at (s, ṡ² = y) (a frozen joint of the integrators)."""
        D, A = self.accel_candidates_point(s, y)
        return D[joint], A[joint]

    def accel_point(self, s: float, sd: float) -> tuple[float, float]:
        """``(D, A)`` at one state (see :meth:`accel_candidates_point`)."""
        D, A = self.accel_candidates_point(s, sd * sd)
        return max(D), min(A)

    def boundary_sq_point(self, side: Side, s: float) -> float:
        """C_u(s)² or C_l(s)² at one s (both are remembered for the last s)."""
        last = self._last_bounds
        if last is None or last[0] != s:
            last = (s, *self.bounds_sq_point(s))
            self._last_bounds = last
        return last[2] if side == "upper" else last[1]

    def bounds_sq_point(self, s: float) -> tuple[float, float]:
        """``(C_l², C_u²)`` at one s."""
        cols = self.candidates.columns(self.sample_point(s))
        return float(cols.lower[0].max()), float(cols.upper[0].min())

    # ------------------------------------------------------------------- slopes
    def boundary_with_slope(self, side: Side, s: Array, direction: str = "right"
                            ) -> tuple[PathSample, Array, Array]:
        """``(sample at s, C(s), one-sided dC/ds)`` for C_u (``side="upper"``) or C_l.

        Every candidate tied at the minimum (upper) or maximum (lower) is differentiated
        by one-sided differences and the right (or left) derivative of the min/max is
        taken, so the result is the correct one-sided slope at a kink too, and at a
        path breakpoint whose neighbouring pieces are longer than 2 SLOPE_STEP.
        """
        h = _steps(s, direction, self.breakpoints)
        n = s.shape[0]
        smp_all = self.sample(np.concatenate([s, s + h, s + 2 * h]))
        cols = self.candidates.side(side, smp_all)
        c0, c1, c2 = (np.sqrt(np.maximum(cols[k * n:(k + 1) * n], 0)) for k in range(3))
        with np.errstate(invalid="ignore"):
            slopes = one_sided_difference(c0, c1, c2, h[:, None])
        env, tied_ = tied(c0, side)
        _, out = envelope_slope(tied_, slopes, side, direction)
        # no tied candidate continues (candidates are relabelled where some M_i
        # changes sign, the envelope stays smooth): differentiate the envelope
        with np.errstate(invalid="ignore"):
            env_slope = one_sided_difference(env, envelope(c1, side), envelope(c2, side), h)
        out = np.where(np.isfinite(out), out, env_slope)
        return smp_all.take(slice(0, n)), env, np.where(np.isfinite(env), out, 0.0)

    def table_slopes(self, side: Side, table: BoundaryTable) -> tuple[PathSample, Array, Array]:
        """:meth:`boundary_with_slope` (right slopes) at the points of ``table``."""
        return self.boundary_with_slope(side, table.sample.s)

    # ------------------------------------------------------------ known candidates
    def knows_candidate(self, side: Side, s: Array, k: NDArray[np.intp]) -> bool:
        """Whether :meth:`candidate_with_slope` has a closed form for the columns ``k``
        at ``s`` (else it differentiates numerically)."""
        return False

    def candidate_with_slope(self, side: Side, s: Array, k: NDArray[np.intp],
                             direction: str = "right") -> tuple[PathSample, Array, Array]:
        """``(sample, C_k(s), one-sided dC_k/ds)`` of the candidate columns ``k`` (one
        per point): the boundary on a smooth piece whose active candidate is known;
        the slope from the right (``direction="right"``) or the left."""
        h = _steps(s, direction, self.breakpoints)
        n = s.shape[0]
        smp_all = self.sample(np.concatenate([s, s + h, s + 2 * h]))
        cols = self.candidates.side(side, smp_all)
        c0, c1, c2 = (np.sqrt(np.maximum(cols[j * n + np.arange(n), k], 0.0)) for j in range(3))
        with np.errstate(invalid="ignore"):
            slope = one_sided_difference(c0, c1, c2, h)
        return smp_all.take(slice(0, n)), c0, np.where(np.isfinite(slope), slope, 0.0)

    def known_candidate_with_slope(self, side: Side, s: Array, k: NDArray[np.intp],
                                   direction: str = "right"
                                   ) -> tuple[PathSample, Array, Array]:
        """:meth:`candidate_with_slope` where :meth:`knows_candidate` holds (not checked
        again)."""
        return self.candidate_with_slope(side, s, k, direction)

    def pair_difference(self, side: Side, s: Array, ka: NDArray[np.intp],
                        kb: NDArray[np.intp]) -> Array:
        """Candidate ``ka`` minus candidate ``kb`` of C_u² (or C_l²) at ``s``, one pair
        per point (whose sign change is a kink)."""
        c = self.candidates.side(side, self.sample(s))
        r = np.arange(s.size)
        with np.errstate(invalid="ignore"):
            return c[r, ka] - c[r, kb]

    def shared_zero_inertia(self, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                            kb: NDArray[np.intp]) -> Array:
        """Where the active torque pairs ``ka`` → ``kb`` of C_u switch in [a, b] because
        a joint they share loses its inertia (see :meth:`ClosedForm.shared_zero_inertia`);
        ``nan`` where no such zero is found. Without the cache's closed forms none is
        looked for: the kink search bisects those switches instead."""
        return np.full(a.size, np.nan)


class ClosedForm(Numeric):
    """X for constant torque limits with a dynamics cache (see the module docstring).

    Parameters
    ----------
    candidates, sample
        As for :class:`Numeric`.
    cache
        Returns the problem's :class:`~kinoreach.model.dynamics.DynamicsCache` (built on
        first use).
    beta_floor
        Returns the problem's floor on |β_ij|.
    """

    #: every row is affine in ṡ² with constant bounds and the dynamics cache met its
    #: tolerance: X(s) is an interval of ṡ² in closed form, and a segment with fixed
    #: active rows is a linear equation in ṡ² (kinoreach.flow._exact)
    closed_form: bool = True

    def __init__(self, candidates: Candidates, sample: Sampler,
                 cache: Callable[[], DynamicsCache], beta_floor: Callable[[], float]) -> None:
        super().__init__(candidates, sample)
        tl = candidates.torque
        assert isinstance(tl, ConstantTorqueLimit)
        self.torque: ConstantTorqueLimit = tl
        self._cache = cache
        self._built: DynamicsCache | None = None
        self._beta_floor = beta_floor
        self._tau_lists = (tl.tau_min.tolist(), tl.tau_max.tolist())
        nv = self.layout.nv
        self.rows = candidates.rows
        self._mcg_columns = tuple(range(3 * nv, 6 * nv))  # [M, C, g] in the cache's rows
        self._mcg_joint = [(3 * nv + j, 4 * nv + j, 5 * nv + j) for j in range(nv)]  # M_j, C_j, g_j
        self._m_columns = tuple(range(3 * nv, 4 * nv))  # every M_i
        self._d3: np.ndarray | None = None

    @property
    def cache(self) -> DynamicsCache:
        """The dynamics cache (built by the problem on first use, then kept here)."""
        if self._built is None:
            self._built = self._cache()
        return self._built

    def _covers(self, *s: Array) -> bool:
        return self.cache.covers(np.concatenate(s))

    def _row_sample(self, smp: PathSample, d_smp: DynamicsSlope, direction: str = "right"
                    ) -> tuple[PathSample, DynamicsSlope]:
        """The rows of :class:`~kinoreach.xset.rows.AffineRows` at a cached sample
        and their s-derivatives (q‴ from the cache's polynomials, one-sided in
        ``direction`` at a path breakpoint, as ``d_smp`` is)."""
        if not self.rows.accel:
            return smp, d_smp
        return self.rows.sample(smp), self.rows.slope(smp, d_smp,
                                                      self._dddq(smp.s, direction))

    def _dddq(self, s: Array, direction: str = "right") -> Array:
        """q‴(s): the exact derivative of the cache's panel polynomials of q'' (from
        the panel on the side ``direction`` of a panel boundary)."""
        cache, nv = self.cache, self.layout.nv
        if self._d3 is None:
            powers = np.arange(cache.degree, 0, -1, dtype=float)[:, None, None]
            self._d3 = cache.coef[:-1, :, 2 * nv:3 * nv] * powers / cache.half[None, :, None]
        return _horner(self._d3, *cache._locate(s, direction))

    def one_sided_sample(self, s: Array, direction: str) -> PathSample:
        """From the cache's panel on the side ``direction`` of a path breakpoint (the
        two panels' interpolants differ there by their interpolation errors)."""
        if not self._covers(s):
            return super().one_sided_sample(s, direction)
        return self.cache.sample(s, direction)

    # ---------------------------------------------------------- one state at a time
    def inertia(self, s: Array) -> Array:
        cache = self.cache
        if not cache.covers(s):
            return super().inertia(s)
        return cache.column_values(s, self._m_columns)

    def inertia_point(self, s: float, joint: int) -> float:
        cache = self._built or self.cache
        if not cache.s_lo <= s <= cache.s_hi:
            return super().inertia_point(s, joint)
        return cache.column_point(s, self._m_columns[joint])

    def accel_candidates_point(self, s: float, y: float) -> tuple[list[float], list[float]]:
        """As :meth:`Numeric.accel_candidates_point`, in plain Python on the cached
        dynamics (any y, continued affinely below 0)."""
        cache = self._built or self.cache  # the hot path: no property call once built
        if not cache.s_lo <= s <= cache.s_hi:
            return super().accel_candidates_point(s, y)
        mcg = cache.point_list(s, self._mcg_columns)  # the values joint_accel_point uses
        nv = self.layout.nv
        return accel_candidates_point(mcg[:nv], mcg[nv:2 * nv], mcg[2 * nv:], y,
                                      *self._tau_lists)

    def joint_accel_point(self, s: float, y: float, joint: int) -> tuple[float, float]:
        """As :meth:`Numeric.joint_accel_point`: D_i and A_i of eqs. (2)–(3) from the
        joint's M, C, g in plain floats (the frozen right-hand side of the integrators).
        The zero-inertia test |M_i| ≤ ZERO_INERTIA_RTOL · max_j |M_j(s)| needs every
        M_j only where |M_i| is below that tolerance times the panel's bound of
        max_j |M_j| (:meth:`~kinoreach.model.dynamics.DynamicsCache.inertia_bound`)."""
        cache = self._built or self.cache
        if not cache.s_lo <= s <= cache.s_hi:
            return super().joint_accel_point(s, y, joint)
        m, c, g = cache.point_list(s, self._mcg_joint[joint])
        am = abs(m)
        if am <= ZERO_INERTIA_RTOL * cache.inertia_bound(s):
            M = cache.point_list(s, self._m_columns)
            if am <= ZERO_INERTIA_RTOL * max(abs(v) for v in M):
                return -math.inf, math.inf
        rest = g + c * y
        lo, hi = self._tau_lists[0][joint], self._tau_lists[1][joint]
        if m > 0:
            return (lo - rest) / m, (hi - rest) / m
        return (hi - rest) / m, (lo - rest) / m

    def bounds_sq_point(self, s: float) -> tuple[float, float]:
        cache = self._built or self.cache
        if not cache.s_lo <= s <= cache.s_hi:
            return super().bounds_sq_point(s)
        y = cache.point(s)
        nv = self.layout.nv
        lo, up = torque_sq_bounds_point(y[3 * nv:4 * nv].tolist(), y[4 * nv:5 * nv].tolist(),
                                        y[5 * nv:].tolist(), *self._tau_lists,
                                        self._beta_floor())
        if self.candidates.limits:
            return self._state_limits_point(s, y, lo, up)
        return lo, up

    def _state_limits_point(self, s: float, y: Array, lo: float, up: float
                            ) -> tuple[float, float]:
        """``(C_l², C_u²)`` at one s: ``(lo, up)`` of the rows and the state limits'
        candidates on the cached values ``y`` there."""
        smp = PathSample.from_stacked(np.array([s]), y[None, :])
        model, data = self.candidates.model, self.candidates.data
        for lim in self.candidates.limits:
            u = lim.upper_sq(model, data, smp)
            if u.size:
                up = min(up, float(u.min()))
            low = lim.lower_sq(model, data, smp)
            if low.size:
                lo = max(lo, float(low.max()))
        return lo, up

    # ------------------------------------------------------------------- slopes
    def boundary_with_slope(self, side: Side, s: Array, direction: str = "right"
                            ) -> tuple[PathSample, Array, Array]:
        """As :meth:`Numeric.boundary_with_slope`, from the derivatives of the dynamics
        cache: exact slopes of the tied torque candidates, one-sided differences for
        tied state-limit columns. At a path breakpoint, where the derivatives of the
        path dynamics jump, they are those of the cache's panel on the side
        ``direction`` (the one-sided slope of C there)."""
        if not self._covers(s, s + 2 * _step(direction)):
            return super().boundary_with_slope(side, s, direction)
        smp, d_smp = self.cache.sample_with_derivatives(s, direction)
        return _analytic_slopes(self, side, s, direction, smp, d_smp,
                                self.candidates.columns(smp))

    def table_slopes(self, side: Side, table: BoundaryTable) -> tuple[PathSample, Array, Array]:
        s = table.sample.s
        if not self._covers(s, s + 2 * SLOPE_STEP):
            return super().table_slopes(side, table)
        if table.derivatives is None:
            table.derivatives = self.cache.derivatives(s)
        return _analytic_slopes(self, side, s, "right", table.sample, table.derivatives,
                                table.columns)

    # ------------------------------------------------------------ known candidates
    def knows_candidate(self, side: Side, s: Array, k: NDArray[np.intp]) -> bool:
        """True where ``k`` are torque pairs of C_u, or the column "rest" (C_l = 0) of
        C_l, and the cache covers ``s``."""
        if not self._covers(s) or k.min() < 0:
            return False
        return bool(k.max() <= 0) if side == "lower" else bool(self.layout.is_pair(side, k).all())

    def candidate_with_slope(self, side: Side, s: Array, k: NDArray[np.intp],
                             direction: str = "right") -> tuple[PathSample, Array, Array]:
        if not self.knows_candidate(side, s, k):
            return super().candidate_with_slope(side, s, k, direction)
        return self.known_candidate_with_slope(side, s, k, direction)

    def known_candidate_with_slope(self, side: Side, s: Array, k: NDArray[np.intp],
                                   direction: str = "right"
                                   ) -> tuple[PathSample, Array, Array]:
        if side == "lower":
            return self.cache.sample(s, direction), np.zeros(s.size), np.zeros(s.size)
        smp, d_smp = self.cache.sample_with_derivatives(s, direction)
        i, j = self.layout.pair_joints(k)
        r_smp, r_d = self._row_sample(smp, d_smp, direction)
        y, dy = torque_pair_candidates(r_smp, r_d, np.arange(s.size), i, j,
                                       self.rows.tau_min, self.rows.tau_max)
        assert dy is not None  # derivatives were given
        c = np.sqrt(np.maximum(y, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            return smp, c, np.where(c > 0, dy / (2.0 * c), 0.0)

    def pair_difference(self, side: Side, s: Array, ka: NDArray[np.intp],
                        kb: NDArray[np.intp]) -> Array:
        pairs = self.layout.is_pair(side, ka).all() and self.layout.is_pair(side, kb).all()
        if not (pairs and self._covers(s)):
            return super().pair_difference(side, s, ka, kb)
        smp = self.rows.sample(self.cache.sample(s))
        r = np.arange(s.size)
        tl = self.rows
        return (torque_pair_candidates(smp, None, r, *self.layout.pair_joints(ka), tl.tau_min,
                                       tl.tau_max)[0]
                - torque_pair_candidates(smp, None, r, *self.layout.pair_joints(kb), tl.tau_min,
                                         tl.tau_max)[0])

    def shared_zero_inertia(self, side: Side, a: Array, b: Array, ka: NDArray[np.intp],
                            kb: NDArray[np.intp]) -> Array:
        """Where the torque pairs ``ka`` → ``kb`` of C_u switch because a joint m they
        share has M_m = 0 in [a, b] (all pairs with m meet the zero-inertia state
        constraint there): that zero of M_m, to :data:`KINK_XTOL`; nan where this is
        not the case."""
        if side != "upper" or not self._covers(a, b):
            return super().shared_zero_inertia(side, a, b, ka, kb)
        out = np.full(a.size, np.nan)
        cache = self.cache
        rows = self.rows
        Ma, Mb = rows.sample(cache.sample(a)).M, rows.sample(cache.sample(b)).M
        joint = np.full(a.size, -1)
        pair_a, pair_b = self.layout.is_pair(side, ka), self.layout.is_pair(side, kb)
        ia, ja = self.layout.pair_joints(ka)
        ib, jb = self.layout.pair_joints(kb)
        for k in range(a.size):
            if not (pair_a[k] and pair_b[k]):
                continue
            for m in sorted({int(ia[k]), int(ja[k])} & {int(ib[k]), int(jb[k])}):
                if Ma[k, m] * Mb[k, m] < 0:
                    joint[k] = m
                    break
        on = np.flatnonzero(joint >= 0)
        if on.size:
            m_on = joint[on]
            out[on] = illinois(lambda x, i: rows.sample(cache.sample(x)).M[np.arange(x.size),
                                                                            m_on[i]],
                               a[on], b[on], Ma[on, m_on], Mb[on, m_on], xtol=KINK_XTOL)
        return out


def _analytic_slopes(cf: ClosedForm, side: Side, s: Array, direction: str, smp: PathSample,
                     d_smp: DynamicsSlope, cols: BoundaryColumns
                     ) -> tuple[PathSample, Array, Array]:
    """``(smp, C, one-sided dC/ds)`` of :meth:`ClosedForm.boundary_with_slope` from the
    candidate columns ``cols`` at ``smp`` and the derivatives ``d_smp`` of the dynamics
    there: exact slopes of the tied torque candidates, one-sided differences for tied
    state-limit columns, and the envelope's one-sided slope from them."""
    h = _step(direction)
    cache, layout, cand = cf.cache, cf.layout, cf.candidates
    c_sq = cols.side(side)
    c0 = np.sqrt(np.maximum(c_sq, 0.0))
    env, tied_ = tied(c0, side)
    rows, ks = np.nonzero(tied_)
    d_sq = np.zeros(rows.size)
    tl = cf.rows
    torque = layout.is_torque(side, ks)
    r_smp, r_d = cf._row_sample(smp, d_smp, direction)
    if side == "upper":
        i, j = layout.pair_joints(ks[torque])
        d_sq[torque] = torque_pair_candidates(r_smp, r_d, rows[torque], i, j,
                                              tl.tau_min, tl.tau_max)[1]
    else:  # columns "rest" and "torque"; slope 0 where no pair raises y_lo above 0
        low = (ks == 1) & (c_sq[rows, 1] > 0.0)
        if low.any():
            r = rows[low]
            d_sq[low] = torque_lower_slopes(r_smp.take(r), r_d.take(r), tl.tau_min,
                                            tl.tau_max, cf._beta_floor())
    extra = ~torque
    if extra.any():  # state limits: one-sided differences of their columns
        r, k = rows[extra], ks[extra] - layout.limit_start(side)
        c1 = cand.limit_columns(side, cache.sample(s[r] + h))[np.arange(r.size), k]
        c2 = cand.limit_columns(side, cache.sample(s[r] + 2 * h))[np.arange(r.size), k]
        d_sq[extra] = one_sided_difference(c_sq[r, ks[extra]], c1, c2, h)
    c_t = c0[rows, ks]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope_t = np.where(c_t > 0, d_sq / (2.0 * c_t), 0.0)
    # one-sided slope of the envelope: the min (right of a min, left of a max) or
    # the max of its tied candidates' slopes, over the finite ones only
    use = np.isfinite(slope_t)
    r_u, k_u, sl_u = rows[use], ks[use], slope_t[use]
    lo, hi = np.full(s.size, np.inf), np.full(s.size, -np.inf)
    np.minimum.at(lo, r_u, sl_u)
    np.maximum.at(hi, r_u, sl_u)
    out = lo if (side == "upper") == (direction == "right") else hi
    # several candidates meet here with different slopes (a kink or a relabelling)
    count = np.bincount(r_u, minlength=s.size)
    with np.errstate(invalid="ignore"):
        multi = np.flatnonzero((count > 1)
                               & (hi - lo > SLOPE_SPREAD_RTOL * (1.0 + np.abs(out))))
    if multi.size:
        # where some M_i changes sign a tied candidate may stop existing next to
        # s: keep the one active at s + h
        at = np.searchsorted(multi, r_u)
        sel = (at < multi.size) & (multi[np.minimum(at, multi.size - 1)] == r_u)
        dense = np.full((multi.size, c0.shape[1]), np.nan)
        dense[at[sel], k_u[sel]] = sl_u[sel]
        k_next = active(cand.side(side, cache.sample(s[multi] + h)), side)
        pick = dense[np.arange(multi.size), k_next]
        ok = np.isfinite(pick)
        out[multi[ok]] = pick[ok]
        bad = multi[~ok]
        if bad.size:  # fall back to differences of the envelope
            e1 = cand.envelope(side, cache.sample(s[bad] + h))
            e2 = cand.envelope(side, cache.sample(s[bad] + 2 * h))
            out[bad] = one_sided_difference(env[bad], e1, e2, h)
    out = np.where(np.isfinite(out) & np.isfinite(env), out, 0.0)
    return smp, env, out


class ClosedFormRows(ClosedForm):
    """:class:`ClosedForm` with joint acceleration rows beside the torque rows
    (:class:`~kinoreach.xset.rows.AffineRows`): the point evaluations of the
    integrators take q' and q'' from the cache too. A class of its own so that
    :class:`ClosedForm`'s hot path is untouched by them.
    """

    def __init__(self, candidates: Candidates, sample: Sampler,
                 cache: Callable[[], DynamicsCache], beta_floor: Callable[[], float]) -> None:
        super().__init__(candidates, sample, cache, beta_floor)
        nv, rows = self.layout.nv, self.rows
        self._mcg_columns += tuple(range(nv, 3 * nv))  # then [q', q'']
        self._accel_columns = [(nv + j, 2 * nv + j, *range(nv, 2 * nv)) for j in range(nv)]
        self._accel_lists = [(a.a_min.tolist(), a.a_max.tolist()) for a in rows.accel]
        self._row_lists = (rows.tau_min.tolist(), rows.tau_max.tolist())

    def accel_candidates_point(self, s: float, y: float) -> tuple[list[float], list[float]]:
        """Per-row ``(D_i, A_i)``: the torque rows, then each acceleration block, each
        group with its own zero-inertia scale."""
        cache = self._built or self.cache
        if not cache.s_lo <= s <= cache.s_hi:
            return Numeric.accel_candidates_point(self, s, y)
        mcg = cache.point(s, self._mcg_columns).tolist()
        nv = self.layout.nv
        D, A = accel_candidates_point(mcg[:nv], mcg[nv:2 * nv], mcg[2 * nv:3 * nv], y,
                                      *self._tau_lists)
        dq, ddq, zero = mcg[3 * nv:4 * nv], mcg[4 * nv:], [0.0] * nv
        for a_min, a_max in self._accel_lists:  # q̈ = q' s̈ + q'' ṡ² ∈ [a_min, a_max]
            Da, Aa = accel_candidates_point(dq, ddq, zero, y, a_min, a_max)
            D += Da
            A += Aa
        return D, A

    def joint_accel_point(self, s: float, y: float, joint: int) -> tuple[float, float]:
        nv = self.layout.nv
        cache = self._built or self.cache
        if not cache.s_lo <= s <= cache.s_hi:
            return super().joint_accel_point(s, y, joint)
        if joint < nv:  # a torque row, from the values accel_candidates_point reads
            D, A = self.accel_candidates_point(s, y)
            return D[joint], A[joint]
        block, j = divmod(joint - nv, nv)  # an acceleration row
        m, c, *dq = cache.point(s, self._accel_columns[j]).tolist()
        a_min, a_max = self._accel_lists[block]
        D, A = accel_candidates_point([m], [c], [0.0], y, [a_min[j]], [a_max[j]],
                                      ZERO_INERTIA_RTOL * max(abs(v) for v in dq))
        return D[0], A[0]

    def bounds_sq_point(self, s: float) -> tuple[float, float]:
        cache = self._built or self.cache
        if not cache.s_lo <= s <= cache.s_hi:
            return Numeric.bounds_sq_point(self, s)
        y = cache.point(s)
        nv, b = self.layout.nv, self.rows.n_blocks
        # the pairs of the torque rows and b blocks of acceleration rows (q', q'', 0)
        lo, up = torque_sq_bounds_point(
            y[3 * nv:4 * nv].tolist() + y[nv:2 * nv].tolist() * b,
            y[4 * nv:5 * nv].tolist() + y[2 * nv:3 * nv].tolist() * b,
            y[5 * nv:].tolist() + [0.0] * (nv * b), *self._row_lists, self._beta_floor())
        if self.candidates.limits:
            return self._state_limits_point(s, y, lo, up)
        return lo, up
