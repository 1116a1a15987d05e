"""Actuation-level controllers λ(x) (eq. (10)) and the Theorem 1 controller.

Theorem 1's proof (docs/paper_map.md, typo 6) drives the state with

    λ(x) = (x2 − Z_u(x1)) / (Z_l(x1) − Z_u(x1)),   clipped to [0, 1],

so λ = 0 (maximum deceleration) on the upper boundary of R_ε and λ = 1 (maximum
acceleration) on the lower boundary; u = D + λ (A − D). The tabulated law and its
band are docs/paper_map.md, departure 13.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.validation import SPACING_MIN, as_int, as_scalar, as_vector
from ..errors import InvalidInputError
from ..tolerances import JUMP_WIDTH
from . import _native

if TYPE_CHECKING:
    from ..xset.problem import Side
    from .view import SetView

Array = NDArray[np.float64]


class Controller(Protocol):
    """Anything that maps states (s, sd) to an actuation level λ ∈ [0, 1]."""

    def __call__(self, s: ArrayLike, sd: ArrayLike) -> Array | float: ...


def _bad_state(s: object, sd: object) -> InvalidInputError:
    """The error for controller arguments that are not matching arrays of numbers."""
    return InvalidInputError(f"sd: expected numbers matching s, got s = {s!r:.60}, "
                             f"sd = {sd!r:.60}", field="sd")


@dataclass(frozen=True)
class ConstantController:
    """λ(x) = const (0: full deceleration, 1: full acceleration); ``lam`` in [0, 1]."""

    lam: float

    @property
    def level(self) -> float:
        """The constant λ (a controller that has one answers with it, others with None)."""
        return self.lam

    def __post_init__(self) -> None:
        lam = as_scalar(self.lam, "lam")
        if not 0.0 <= lam <= 1.0:
            raise InvalidInputError(f"lam: must be in [0, 1], got {lam}", field="lam")
        object.__setattr__(self, "lam", lam)

    def __call__(self, s, sd):
        try:
            if np.ndim(s) == 0 and np.ndim(sd) == 0:
                return float(self.lam)
            return np.full(np.broadcast(np.asarray(s), np.asarray(sd)).shape, float(self.lam))
        except (TypeError, ValueError) as exc:  # ragged lists, shapes that do not broadcast
            raise _bad_state(s, sd) from exc


#: intervals narrower than this are zero-width for the table (1 / h would overflow)
_TINY = float(np.finfo(float).tiny)


def _hermite(s: Array, y: Array, slopes: Array | None) -> Array:
    """Per-interval cubic coefficients (n − 1, 4) of the Hermite interpolant of y at the
    knots s, in t = (x − s_k) / h_k ∈ [0, 1]: y = c0 + t (c1 + t (c2 + t c3)).
    ``slopes`` (n − 1, 2) are dy/ds at each interval's left and right end; None (or a
    non-finite slope, or a zero-width interval) gives the secant: linear interpolation."""
    h = np.diff(s)
    ya, yb = y[:-1], y[1:]
    if slopes is None:
        slopes = np.full((h.size, 2), np.nan)
    ma, mb = _end_slopes(h, ya, yb, slopes[:, 0], slopes[:, 1])
    ha, hb = h * ma, h * mb
    d = yb - ya
    return np.stack([ya, ha, 3.0 * d - 2.0 * ha - hb, -2.0 * d + ha + hb], axis=1)


def _end_slopes(h: Array, ya: Array, yb: Array, ma: Array, mb: Array) -> tuple[Array, Array]:
    """The end slopes the cubic of each interval uses: ``ma``, ``mb``, or the secant
    where either is not finite or the interval has zero width (0 there)."""
    wide = h > _TINY  # narrower: a zero-width interval (its t is always 0)
    secant = np.zeros_like(h)
    np.divide(yb - ya, h, out=secant, where=wide)
    ok = np.isfinite(ma) & np.isfinite(mb) & wide
    return np.where(ok, ma, secant), np.where(ok, mb, secant)


@dataclass(frozen=True)
class ActuationController:
    """The Theorem 1 controller on tabulated boundaries of R_ε.

    Z_u² and Z_l² (smooth in s even where Z_l → 0) are tabulated with their slopes
    d(Z²)/ds (:meth:`~kinoreach.ReachAvoidSet.slope_sq`, exact: 2 s̈ of the flow along
    a trajectory) at every integrator step, every piece end and a grid of ``spacing``
    in s, and interpolated by cubic Hermite pieces (error O(h⁴), largest mid-interval).
    The table is refined until the interpolant is within ``tol`` (relative to the local
    Z_u; default a quarter of ``band_rtol``) of the exact boundaries at every midpoint,
    so a call costs one binary search and two cubics (a few µs for one state, well
    under a µs per state for arrays).
    ``band`` (per knot, interpolated linearly) is twice the midpoint error left next to
    the knot and at least ``band_rtol · Z_u`` there: the law uses Z_u − band and
    Z_l + band, so λ is exactly 0 on (and above) the true upper boundary and exactly 1
    on (and below) the true lower boundary, as Theorem 1 needs, also at the
    off-trajectory stages of an ODE solver that rides the boundary (a band thinner than
    the solver's stage error lets λ chatter above 0 there and the closed loop drift
    across Z_u by about the stage error). Outside [s_min, c] end values are held.

    ``upper_slope`` / ``lower_slope`` (``(len(s) − 1, 2)``: d(Z²)/ds at each interval's
    left and right end) may be None: the table is then interpolated linearly.

    ``tabulated`` tells the closed loop that λ comes from these tables alone (its
    collocation reads them, :meth:`inner_boundaries`); a subclass that changes the
    law must set it False.

    ``engine`` evaluates the table: ``"auto"`` (the compiled engine,
    cpp/include/kinoreach/controller.hpp, where ``kinoreach._core`` imports, else the
    NumPy reference), ``"native"`` or ``"python"`` (the reference). Both give the same
    λ bit for bit (the same operations in the same order).
    """

    tabulated: ClassVar[bool] = True
    level: ClassVar[None] = None

    s: Array
    upper_sq: Array
    lower_sq: Array
    band: Array
    upper_slope: Array | None = None
    lower_slope: Array | None = None
    engine: str = field(default="auto", compare=False)
    #: (n − 1, 10): on each interval the cubics of Z_u² and Z_l² (:func:`_hermite`)
    #: and the band's line, in t = (x − s_k) / h_k
    coefficients: Array = field(init=False, repr=False)
    _columns: Array = field(init=False, repr=False)  # coefficients.T, contiguous
    _inv_h: Array = field(init=False, repr=False)  # 1 / h_k (0 on zero-width intervals)
    _knots: list[float] = field(init=False, repr=False)  # the scalar path's copies
    _inv_h_list: list[float] = field(init=False, repr=False)
    #: the scalar path's rows of ``coefficients``, made on first use (a run in s
    #: evaluates the table on arrays and needs few or none of them)
    _rows: dict[int, list[float]] = field(init=False, repr=False)
    #: the compiled table (controller.hpp), or None for the reference
    _native: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = as_vector(self.s, "controller.s")
        if s.size < 2 or np.any(np.diff(s) < 0):
            raise InvalidInputError(
                f"controller.s: expected at least 2 non-decreasing values, got {s.size} values",
                field="controller.s")
        for name in ("upper_sq", "lower_sq", "band"):
            arr = as_vector(getattr(self, name), f"controller.{name}", s.size)
            if np.any(arr < 0):
                raise InvalidInputError(f"controller.{name}: values must be >= 0", field=f"controller.{name}")
            object.__setattr__(self, name, arr)
        for name in ("upper_slope", "lower_slope"):
            value = getattr(self, name)
            if value is None:
                continue
            try:  # a copy: the table's cubics are built from it once
                arr = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"controller.{name}: expected numbers, got "
                                        f"{value!r:.60}", field=f"controller.{name}") from exc
            if arr.shape != (s.size - 1, 2):
                raise InvalidInputError(f"controller.{name}: expected shape ({s.size - 1}, 2), "
                                        f"got {arr.shape}", field=f"controller.{name}")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "s", s)
        band = self.band
        coef = np.concatenate([_hermite(s, self.upper_sq, self.upper_slope),
                               _hermite(s, self.lower_sq, self.lower_slope),
                               np.stack([band[:-1], np.diff(band)], axis=1)], axis=1)
        h = np.diff(s)
        inv_h = np.zeros_like(h)
        np.divide(1.0, h, out=inv_h, where=h > _TINY)
        for name, value in (("coefficients", coef), ("_columns", np.ascontiguousarray(coef.T)),
                            ("_inv_h", inv_h), ("_knots", s.tolist()),
                            ("_inv_h_list", inv_h.tolist()), ("_rows", {})):
            object.__setattr__(self, name, value)
        native = (_native.controller_table(s, coef, inv_h)
                  if _native.use_native(self.engine) else None)
        object.__setattr__(self, "_native", native)

    def __reduce__(self) -> tuple[Any, ...]:
        # rebuilt from the table's arguments: the compiled table is no Python object
        return (_rebuild, (type(self), self.s, self.upper_sq, self.lower_sq, self.band,
                           self.upper_slope, self.lower_slope, self.engine))

    @classmethod
    def from_set(cls, ras: SetView, spacing: float = 2e-4, tol: float | None = None,
                 max_refinements: int = 12, band_rtol: float = 1e-6,
                 engine: str = "auto") -> ActuationController:
        if not all(callable(getattr(ras, a, None))
                   for a in ("knots", "breaks", "upper", "lower", "slope_sq")):
            raise InvalidInputError(f"ras: expected a kinoreach.ReachAvoidSet, got "
                                    f"{type(ras).__name__}", field="ras")
        spacing = as_scalar(spacing, "spacing", positive=True, lo=SPACING_MIN)
        if tol is not None:
            tol = as_scalar(tol, "tol", positive=True, hi=1.0)
        max_refinements = as_int(max_refinements, "max_refinements", 0, 30)
        band_rtol = as_scalar(band_rtol, "band_rtol", positive=True, hi=1e-2)
        sides: tuple[Side, Side] = ("upper", "lower")

        def values(x: Array) -> list[Array]:
            return [ras.upper(x) ** 2, ras.lower(x) ** 2]

        def slopes(x: Array, direction: str) -> list[Array]:
            return [ras.slope_sq(side, x, direction) for side in sides]

        s = ras.knots(spacing)
        y = values(s)
        # intervals being checked: ends a, b, values and end slopes per side
        a, b = s[:-1], s[1:]
        ya, yb = [v[:-1] for v in y], [v[1:] for v in y]
        # one slope per knot, from its right, but for the right ends of intervals at a
        # break of Z (a jump or kink: the slope from the left differs there)
        ma = slopes(a, "right")
        at_break = np.isin(b, ras.breaks())
        at_break[-1] = True
        left_b = slopes(b[at_break], "left")
        mb = [np.append(v[1:], 0.0) for v in ma]
        for v, w in zip(mb, left_b):
            v[at_break] = w
        done: list[_Accepted] = []
        new_s, new_y = [s], [y]
        for _ in range(max_refinements + 1):
            narrow = (b - a) <= 2.5 * JUMP_WIDTH  # such pairs bracket a jump: linear there
            if narrow.any():
                nan = np.full(int(narrow.sum()), np.nan)
                done.append((a[narrow], b[narrow], [nan, nan], [nan, nan], np.zeros(nan.size)))
            keep = ~narrow
            a, b = a[keep], b[keep]
            ya, yb, ma, mb = ([v[keep] for v in x] for x in (ya, yb, ma, mb))
            if a.size == 0:
                break
            mid = 0.5 * (a + b)
            h = b - a
            exact = values(mid)
            e = np.zeros(a.size)
            for j in range(2):
                sa, sb = _end_slopes(h, ya[j], yb[j], ma[j], mb[j])
                guess = 0.5 * (ya[j] + yb[j]) + 0.125 * h * (sa - sb)  # the cubic at t = 1/2
                with np.errstate(invalid="ignore"):
                    e = np.maximum(e, np.abs(np.sqrt(exact[j]) - np.sqrt(np.maximum(guess, 0.0))))
            e = np.where(np.isfinite(e), e, 0.0)
            zu_mid = np.sqrt(exact[0])
            limit = (0.25 * band_rtol if tol is None else tol) * np.maximum(zu_mid, 1e-12)
            bad = e > limit
            if not bad.any() or _ == max_refinements:  # exhausted: the rest keep their error
                done.append((a, b, ma, mb, e))
                break
            good = ~bad
            done.append((a[good], b[good], [v[good] for v in ma], [v[good] for v in mb], e[good]))
            m = mid[bad]
            ym = [v[bad] for v in exact]
            # a new knot is a generic point (a kink of Z lies on it with probability 0):
            # its one slope serves both intervals it ends
            left = right = slopes(m, "right")
            new_s.append(m)
            new_y.append(ym)
            a = np.concatenate([a[bad], m])
            b = np.concatenate([m, b[bad]])
            ya = [np.concatenate([v[bad], w]) for v, w in zip(ya, ym)]
            yb = [np.concatenate([w, v[bad]]) for v, w in zip(yb, ym)]
            ma = [np.concatenate([v[bad], w]) for v, w in zip(ma, right)]
            mb = [np.concatenate([w, v[bad]]) for v, w in zip(mb, left)]
        s, up, lo, slope_u, slope_l, band = _assemble(new_s, new_y, done, band_rtol)
        return cls(s=s, upper_sq=up, lower_sq=lo, band=band, upper_slope=slope_u,
                   lower_slope=slope_l, engine=engine)

    def _locate(self, x: Array) -> tuple[NDArray[np.intp], Array]:
        """Interval index and t ∈ [0, 1] of each point (end values held outside)."""
        ks = self.s
        k = np.searchsorted(ks, x, side="right") - 1
        np.clip(k, 0, ks.size - 2, out=k)
        t = (x - ks[k]) * self._inv_h[k]
        return k, np.minimum(np.maximum(t, 0.0), 1.0)

    def inner_boundaries(self, s: ArrayLike) -> tuple[Array, Array]:
        """(Z_u − band, Z_l + band) at ``s`` (arrays): the boundaries the law of
        Theorem 1 uses, from the table's cubics and the band interpolated linearly."""
        shape = np.shape(s)
        x = np.atleast_1d(np.asarray(s, dtype=float))
        if self._native is not None:
            zu, zl = self._native.inner(np.ascontiguousarray(x.ravel()))
            return zu.reshape(shape), zl.reshape(shape)
        k, t = self._locate(x.ravel())
        c = self._columns
        zu_sq = c[0][k] + t * (c[1][k] + t * (c[2][k] + t * c[3][k]))
        zl_sq = c[4][k] + t * (c[5][k] + t * (c[6][k] + t * c[7][k]))
        band = c[8][k] + t * c[9][k]
        zu = np.maximum(np.sqrt(np.maximum(zu_sq, 0.0)) - band, 0.0)
        zl = np.sqrt(np.maximum(zl_sq, 0.0)) + band
        return zu.reshape(shape), zl.reshape(shape)

    def _scalar(self, s: float, sd: float) -> float:
        """λ at one state, in Python floats (a NumPy call costs more than the cubics)."""
        ks = self._knots
        k = min(max(bisect_right(ks, s) - 1, 0), len(ks) - 2)
        h_inv = self._inv_h_list[k]
        t = min(max((s - ks[k]) * h_inv, 0.0), 1.0)
        row = self._rows.get(k)
        if row is None:
            row = self._rows[k] = self.coefficients[k].tolist()
        u0, u1, u2, u3, l0, l1, l2, l3, b0, b1 = row
        band = b0 + t * b1
        zu = max(math.sqrt(max(u0 + t * (u1 + t * (u2 + t * u3)), 0.0)) - band, 0.0)
        zl = math.sqrt(max(l0 + t * (l1 + t * (l2 + t * l3)), 0.0)) + band
        lam = (sd - zu) / min(zl - zu, -1e-12)
        return min(max(lam, 0.0), 1.0)

    def __call__(self, s: ArrayLike, sd: ArrayLike) -> Array | float:
        """λ(s, sd) ∈ [0, 1]; a float for scalar input, else an array."""
        native = self._native
        if native is not None:
            if type(s) is float and type(sd) is float:  # the closed loop's call: first
                return native(s, sd)
            return _native_lambda(native, s, sd)
        if isinstance(s, float | int) and isinstance(sd, float | int) and not (
                isinstance(s, bool) or isinstance(sd, bool)):
            if math.isfinite(s) and math.isfinite(sd):
                return self._scalar(float(s), float(sd))
        try:
            zu, zl = self.inner_boundaries(s)
            width = np.minimum(zl - zu, -1e-12)
            lam = np.clip((np.asarray(sd, dtype=float) - zu) / width, 0.0, 1.0)
        except (TypeError, ValueError) as exc:  # not numbers, or shapes that do not broadcast
            raise _bad_state(s, sd) from exc
        if np.ndim(s) == 0 and np.ndim(sd) == 0:
            return float(lam)
        return lam


def _rebuild(cls: type[ActuationController], s: Array, upper_sq: Array, lower_sq: Array,
             band: Array, upper_slope: Array | None, lower_slope: Array | None,
             engine: str) -> ActuationController:
    """An ActuationController (or subclass) from its arguments (unpickling)."""
    return cls(s=s, upper_sq=upper_sq, lower_sq=lower_sq, band=band,
               upper_slope=upper_slope, lower_slope=lower_slope, engine=engine)


#: an accepted interval of the table: ends a, b, end slopes (upper, lower), error
_Accepted = tuple[Array, Array, list[Array], list[Array], Array]


def _assemble(new_s: list[Array], new_y: list[list[Array]], done: list[_Accepted],
              band_rtol: float) -> tuple[Array, Array, Array, Array, Array, Array]:
    """The table of :meth:`ActuationController.from_set` from its knots (in the order
    they were made), the values there and the accepted intervals: ``(s, Z_u², Z_l²,
    slopes of Z_u², slopes of Z_l², band)``."""
    s = np.concatenate(new_s)
    up = np.concatenate([v[0] for v in new_y])
    lo = np.concatenate([v[1] for v in new_y])
    order = np.argsort(s, kind="stable")
    s, up, lo = s[order], up[order], lo[order]
    # every interval of the final table is one of the accepted ones: place their
    # slopes by their left end (duplicate knots give zero-width, linear intervals)
    slope_u = np.full((s.size - 1, 2), np.nan)
    slope_l = np.full((s.size - 1, 2), np.nan)
    err = np.zeros(s.size)
    for ia, ib, left_end, right_end, ie in done:
        k = np.clip(np.searchsorted(s, ia, side="right") - 1, 0, s.size - 2)
        fits = s[k + 1] == ib
        slope_u[k[fits]] = np.stack([left_end[0][fits], right_end[0][fits]], axis=1)
        slope_l[k[fits]] = np.stack([left_end[1][fits], right_end[1][fits]], axis=1)
        # per-knot band: twice the interpolation error left next to it
        for ends in (ia, ib):
            kk = np.clip(np.searchsorted(s, ends), 0, s.size - 1)
            np.maximum.at(err, kk, ie)
    band = np.maximum(2.0 * err, band_rtol * np.sqrt(np.maximum(up, 0.0)))
    return s, up, lo, slope_u, slope_l, band


def _native_lambda(native: Any, s: ArrayLike, sd: ArrayLike) -> Array | float:
    """:meth:`ActuationController.__call__` on the compiled table: numbers one at a
    time (a non-finite one gives what the reference's arrays give), else arrays."""
    if isinstance(s, float | int) and isinstance(sd, float | int) and not (
            isinstance(s, bool) or isinstance(sd, bool)):
        return float(native(float(s), float(sd)))
    try:
        x, v = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(sd, dtype=float))
    except (TypeError, ValueError) as exc:  # not numbers, or shapes that do not broadcast
        raise _bad_state(s, sd) from exc
    lam = native.batch(np.ascontiguousarray(x).ravel(), np.ascontiguousarray(v).ravel())
    if x.ndim == 0:
        return float(lam[0])
    return lam.reshape(x.shape)
