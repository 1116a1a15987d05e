"""The candidate columns of X natively, for whole reach-avoid sets (cpp/bind_sets.cpp).

:class:`NativeColumns` evaluates, on many points in one call, what the boundary table,
the kink search and the classification of V^u / V^l read of a closed-form constraint
set (``xset.closed_form``: constant torque limits, joint acceleration rows, a certified
dynamics cache; state limits at most joint velocity limits): the candidate columns of
C_u² and C_l² (eq. (7)), their active candidate, the difference of two pair candidates
and the inertia of a row. The values are those of
:meth:`kinoreach.xset.candidates.Candidates.columns` and
:meth:`kinoreach.xset.closed_form.ClosedForm.pair_difference` bit for bit (the same
operations in the same order), so the sets computed with them are the reference's.

Which engine a computation uses is scoped: :func:`scope` (``"auto"``, ``"native"``,
``"python"``, as :attr:`kinoreach.flow.options.IntegrationOptions.engine`) holds for the
code run inside it in the same thread or task (a :class:`contextvars.ContextVar`);
:func:`columns_for` gives the kernels where that scope allows them, None where the
reference is to run. The engine sits below the problem's layer: an evaluator is read
by its attributes only (``closed_form``, ``cache``, ``candidates``).
"""

from __future__ import annotations

import contextlib
import weakref
from collections.abc import Iterator
from contextvars import ContextVar
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import IntegrationError, InvalidInputError
from . import NativeDynamics, _array, _call, available, load_dynamics, native

Array = NDArray[np.float64]
Index = NDArray[np.intp]

__all__ = ["NativeColumns", "columns_for", "row_layout_supported", "scope"]

#: the state limit the native engine evaluates itself (by qualified name: the engine
#: sits below kinoreach.model and does not import it)
_VELOCITY_LIMIT = ("kinoreach.model.limits", "JointVelocityLimit")

#: the step of the boundary's one-sided differences (kinoreach.tolerances.SLOPE_STEP, as
#: cpp/include/kinoreach/tolerances.hpp holds it)
_SLOPE_STEP = 1e-6

_SCOPE: ContextVar[str] = ContextVar("kinoreach_engine_scope", default="auto")


@contextlib.contextmanager
def scope(engine: str) -> Iterator[None]:
    """Run the block with ``engine`` (``"auto"``, ``"native"`` or ``"python"``) as the
    engine of the set kernels (:func:`columns_for`)."""
    token = _SCOPE.set(engine)
    try:
        yield
    finally:
        _SCOPE.reset(token)


def row_layout_supported(rows: Any) -> bool:
    """Whether the rows of eq. (1) (:class:`kinoreach.xset.rows.AffineRows`) have the
    layout the native kernels read: nv torque rows, then ``n_blocks`` blocks of nv joint
    acceleration rows (cpp/include/kinoreach/candidates.hpp); any other block of rows
    runs the reference."""
    nv, blocks = getattr(rows, "nv", None), getattr(rows, "n_blocks", None)
    return nv is not None and blocks is not None \
        and getattr(rows, "n_rows", None) == nv * (1 + blocks) \
        and len(getattr(rows, "accel", ())) == blocks


def _supported(xset: Any) -> bool:
    if not getattr(xset, "closed_form", False):
        return False
    cand = getattr(xset, "candidates", None)
    rows = getattr(cand, "rows", None)
    if rows is None or not getattr(rows, "is_constant", False) or \
            getattr(rows, "tau_min", None) is None or not row_layout_supported(rows):
        return False
    return all((type(lim).__module__, type(lim).__qualname__) == _VELOCITY_LIMIT
               for lim in getattr(cand, "limits", ()))


class NativeColumns:
    """The candidate columns of one closed-form X in the native engine (built once
    per evaluator by :func:`columns_for`; read-only afterwards, so threads share it).

    ``dynamics`` and ``xset_handle`` are the native cache and ``ClosedFormSet``
    (joint velocity limits: the tightest per joint), shared with
    :class:`kinoreach.engine.extreme.NativeSet`.
    """

    def __init__(self, xset: Any) -> None:
        core = native()
        cand = xset.candidates
        rows = cand.rows
        cache = xset.cache
        # the β floor of eq. (7) as the reference's columns read it
        beta_floor = float(cand._beta_floor())
        v_blocks = [np.asarray(lim.v_max, dtype=float) for lim in cand.limits]
        v_min = np.minimum.reduce(v_blocks) if v_blocks else np.empty(0)
        self.dynamics: NativeDynamics = load_dynamics(cache)
        self.xset_handle = _call(core.ClosedFormSet, self.dynamics.handle,
                                 _array(rows.tau_min, "tau_min"), _array(rows.tau_max, "tau_max"),
                                 int(rows.n_blocks), beta_floor, _array(v_min, "v_max"))
        self.beta_floor = beta_floor
        self.handle = _call(core.SetColumns, self.xset_handle,
                            _array(np.concatenate(v_blocks) if v_blocks else np.empty(0),
                                   "v_blocks"))
        self.s_lo, self.s_hi = float(cache.s_lo), float(cache.s_hi)
        self.n_upper: int = self.handle.n_upper

    def covers(self, s: Array) -> bool:
        """Whether every point of ``s`` is inside the cache's range (the reference
        extrapolates beyond it, the native engine does not)."""
        return bool(s.size) and float(s.min()) >= self.s_lo and float(s.max()) <= self.s_hi

    def table(self, s: Array) -> dict[str, Array]:
        """The boundary table at ``s``: ``values`` (the stacked cache values
        ``[q, q', q'', M, C, g]``), ``upper``,
        ``lower`` (the candidate columns), ``lo_sq``, ``up_sq`` (C_l², C_u²),
        ``active_upper``, ``active_lower``."""
        out: dict[str, Array] = _call(self.handle.table, _array(s, "s"))
        for key in ("active_upper", "active_lower"):
            out[key] = out[key].astype(np.intp, copy=False)
        return out

    def columns(self, s: Array, side: str) -> Array:
        """The candidate columns of ``side`` (``"upper"``, ``"lower"``) at ``s``."""
        return _call(self.handle.columns, _array(s, "s"), side)

    def active(self, s: Array, side: str) -> Index:
        """The index of the active candidate of ``side`` at ``s`` (argmin of the upper
        columns, argmax of the lower ones)."""
        return _call(self.handle.active, _array(s, "s"), side).astype(np.intp, copy=False)

    def pair_difference(self, s: Array, ka: Index, kb: Index) -> Array:
        """Pair candidate ``ka`` minus pair candidate ``kb`` at each ``s``."""
        return _call(self.handle.pair_difference, _array(s, "s"), _index(ka, s.size, "ka"),
                     _index(kb, s.size, "kb"))

    def row_inertia(self, s: Array, rows: Index) -> Array:
        """M of row ``rows[i]`` (q' for an acceleration row) at ``s[i]``."""
        return _call(self.handle.row_inertia, _array(s, "s"), _index(rows, s.size, "rows"))


    def condition_known(self, s: Array, cand: Index, side: str, direction: str) -> Array:
        """S of condition (21) at the boundary points of ``side`` at ``s`` whose active
        candidate ``cand`` is known (torque pairs of C_u, the column "rest" of C_l), the
        slopes one-sided in ``direction`` (cpp/include/kinoreach/condition.hpp)."""
        return _call(self.handle.condition_known, _array(s, "s"),
                     _index(cand, s.size, "cand"), side, direction)

    def bounds_sq(self, s: Array, direction: str = "right") -> tuple[Array, Array]:
        """``(C_l², C_u²)`` at ``s`` (from the cache's panel on the side ``direction``
        of a panel boundary), as :meth:`kinoreach.xset.candidates.Candidates.bounds_sq`
        gives them; unchecked (the caller checks X is not empty)."""
        lo, up = _call(self.handle.bounds_sq, _array(s, "s"), direction)
        return lo, up

    def covers_slopes(self, s: Array, direction: str = "right") -> bool:
        """Whether the slopes at ``s`` can be taken natively: ``s`` and the points
        ``s ± 2 SLOPE_STEP`` of their one-sided differences in the cache's range."""
        step = _SLOPE_STEP if direction == "right" else -_SLOPE_STEP
        return self.covers(s) and self.covers(s + 2.0 * step)

    def boundary_slopes(self, s: Array, side: str, direction: str = "right"
                        ) -> tuple[Array, Array]:
        """``(C, one-sided dC/ds)`` of ``side`` at ``s``, as
        :meth:`kinoreach.xset.closed_form.ClosedForm.boundary_with_slope` gives them
        (cpp/include/kinoreach/slopes.hpp)."""
        c, m = _call(self.handle.boundary_slopes, _array(s, "s"), side, direction)
        return c, m

    def condition_s(self, s: Array, side: str, direction: str = "right") -> Array:
        """S of condition (21) at the boundary points of ``side`` at ``s``
        (:func:`kinoreach.reachavoid.condition.condition_s`)."""
        return _call(self.handle.condition_s, _array(s, "s"), side, direction)

    def condition_curve(self, s: Array, x2: Array, m: Array, side: str) -> Array:
        """S with the curve ``x2`` of slope ``m`` in place of the boundary of ``side``
        at ``s`` (−inf where ``x2`` is not finite)."""
        return _call(self.handle.condition_curve, _array(s, "s"), _array(x2, "x2"),
                     _array(m, "m"), side)

    def zero_rows(self, s: Array) -> NDArray[np.bool_]:
        """Which rows have zero inertia at each ``s`` (``(n, K)``)."""
        return _call(self.handle.zero_rows, _array(s, "s")).view(np.bool_)


    # ------------------------------------------------------------- root finding
    # kinoreach._util.roots.illinois on the functions above, natively: the same
    # iteration on the same values, so the same roots bit for bit

    def pair_difference_roots(self, a: Array, b: Array, fa: Array, fb: Array, ka: Index,
                              kb: Index, xtol: float) -> Array:
        """Where pair candidate ``ka`` crosses ``kb`` in each bracket ``[a, b]``."""
        return self._roots(self.handle.pair_difference_roots, a, b, fa, fb,
                           _index(ka, a.size, "ka"), _index(kb, a.size, "kb"), float(xtol))

    def row_inertia_roots(self, a: Array, b: Array, fa: Array, fb: Array, rows: Index,
                          xtol: float) -> Array:
        """The zero of M of row ``rows[k]`` in each bracket."""
        return self._roots(self.handle.row_inertia_roots, a, b, fa, fb,
                           _index(rows, a.size, "rows"), float(xtol))

    def condition_roots(self, a: Array, b: Array, fa: Array, fb: Array, cand: Index,
                        side: str, big: float, xtol: float) -> Array:
        """The roots of S (:meth:`condition_known`, slopes from the right, clipped to
        ±10 ``big``) in each bracket."""
        return self._roots(self.handle.condition_roots, a, b, fa, fb,
                           _index(cand, a.size, "cand"), side, float(big), float(xtol))

    def _roots(self, fn: Any, a: Array, b: Array, fa: Array, fb: Array, *rest: Any) -> Array:
        core = native()
        try:
            return _call(fn, _array(a, "a"), _array(b, "b"), _array(fa, "fa"),
                         _array(fb, "fb"), *rest)
        except core.IntegrationError as exc:
            raise IntegrationError(str(exc)) from None


def _index(k: Index, n: int, field: str) -> NDArray[np.int64]:
    """``k`` as one C-ordered int64 index per point (a scalar is repeated)."""
    if np.ndim(k) > 1:
        raise InvalidInputError(f"{field}: expected one index per point, got shape "
                                f"{np.shape(k)}", field=field)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(k, dtype=np.int64), (n,)))


_COLUMNS: weakref.WeakKeyDictionary[Any, NativeColumns] = weakref.WeakKeyDictionary()


def columns_for(xset: Any) -> NativeColumns | None:
    """The native columns of ``xset`` (built on first use and kept while it lives), or
    None where the reference runs: the scope is ``"python"``, the engine is not built,
    or ``xset`` is not a closed-form set with at most joint velocity limits."""
    if _SCOPE.get() == "python" or not available() or not _supported(xset):
        return None
    known = _COLUMNS.get(xset)
    if known is None:
        known = _COLUMNS[xset] = NativeColumns(xset)
    return known
