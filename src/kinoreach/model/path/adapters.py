"""Paths from elsewhere: a SciPy spline, a toppra path, or three callables on a domain
[a, b], mapped to s ∈ [0, 1] (:func:`path_from`, :class:`MappedPath`)."""

from __future__ import annotations

from collections.abc import Callable
from math import factorial
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..._util.validation import MAX_MAGNITUDE, as_bool, as_int, as_scalar, as_vector
from ...errors import InvalidInputError
from ...tolerances import PATH_C2_RTOL, PATH_DERIVATIVE_RTOL
from .base import Array, Path

if TYPE_CHECKING:  # scipy.interpolate (~45 ms) is imported where splines are made
    from scipy.interpolate import BSpline, PPoly


class MappedPath(Path):
    """A path given on a user domain x ∈ [a, b], mapped to s = (x − a) / (b − a).

    Made by :func:`path_from`. With ``scale = b − a``, x = a + scale · s, so

        q'(s) = scale · dq/dx,   q''(s) = scale² · d²q/dx²,

    and a state (s, ṡ, s̈) of kinoreach is (x, ẋ, ẍ) = (a + scale s, scale ṡ,
    scale s̈) in the user's parameter: :meth:`to_user` and :meth:`from_user` convert.
    Times are seconds in both. Breakpoints of the source become :meth:`breakpoints`.

    Attributes
    ----------
    domain
        ``(a, b)``.
    scale
        ``b − a``.
    source
        What the path was made from (e.g. ``"scipy CubicSpline"``).
    """

    def __init__(self, q: Callable[[Array], Array], dq: Callable[[Array], Array],
                 ddq: Callable[[Array], Array], domain: tuple[float, float], nv: int, *,
                 breakpoints: ArrayLike = (), source: str = "callables",
                 taylor_outside: bool = False) -> None:
        for name, f in (("q", q), ("dq", dq), ("ddq", ddq)):
            if not callable(f):
                raise InvalidInputError(f"path.{name}: expected a callable, got {f!r:.60}",
                                        field=f"path.{name}")
        domain = _check_domain(domain)
        nv = as_int(nv, "path.nv", 1, 1000)
        breakpoints = np.empty(0) if isinstance(breakpoints, (tuple, list)) and not breakpoints \
            else as_vector(breakpoints, "path.breakpoints")
        if not isinstance(source, str):
            raise InvalidInputError(f"path.source: expected a string, got {source!r:.60}",
                                    field="path.source")
        taylor_outside = as_bool(taylor_outside, "path.taylor_outside")
        self._f = (q, dq, ddq)
        self.domain = (float(domain[0]), float(domain[1]))
        self.scale = self.domain[1] - self.domain[0]
        self.nv = int(nv)
        self.source = source
        x = np.unique(np.asarray(breakpoints, dtype=float))
        s = (x - self.domain[0]) / self.scale
        self._breakpoints = s[(s > 0.0) & (s < 1.0)]
        self._taylor = taylor_outside

    def _user(self, x: Array) -> tuple[Array, Array, Array]:
        """q, dq/dx, d²q/dx² at user parameters ``x``, each ``(n, nv)``."""
        out = tuple(np.asarray(f(x), dtype=float).reshape(x.shape[0], self.nv) for f in self._f)
        return out  # type: ignore[return-value]

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        a, b = self.domain
        x = a + self.scale * s
        if not self._taylor:
            q, d1, d2 = self._user(x)
        else:
            # callables may not be defined outside [a, b]: continue them by their
            # second-order Taylor polynomial at the nearest end (C² across it)
            xc = np.clip(x, a, b)
            q, d1, d2 = self._user(xc)
            h = (x - xc)[:, None]
            q = q + h * d1 + 0.5 * h * h * d2
            d1 = d1 + h * d2
        return q, d1 * self.scale, d2 * (self.scale * self.scale)

    def breakpoints(self) -> Array:
        return self._breakpoints.copy()

    def to_user(self, s: ArrayLike, sd: ArrayLike | None = None,
                sdd: ArrayLike | None = None) -> tuple[Array, ...]:
        """``(x, ẋ, ẍ)`` in the user's parameter from kinoreach's ``(s, ṡ, s̈)``:
        x = a + scale s, ẋ = scale ṡ, ẍ = scale s̈ (only the ones given are returned)."""
        a = self.domain[0]
        out = [a + self.scale * np.asarray(s, dtype=float)]
        out += [self.scale * np.asarray(v, dtype=float) for v in (sd, sdd) if v is not None]
        return tuple(out)

    def from_user(self, x: ArrayLike, xd: ArrayLike | None = None,
                  xdd: ArrayLike | None = None) -> tuple[Array, ...]:
        """``(s, ṡ, s̈)`` from the user's ``(x, ẋ, ẍ)``: the inverse of :meth:`to_user`
        (e.g. a target speed window given in the user's units)."""
        a = self.domain[0]
        out = [(np.asarray(x, dtype=float) - a) / self.scale]
        out += [np.asarray(v, dtype=float) / self.scale for v in (xd, xdd) if v is not None]
        return tuple(out)


def _check_domain(domain: object) -> tuple[float, float]:
    """``domain`` as ``(a, b)``, two finite numbers with a < b."""
    if not isinstance(domain, (tuple, list, np.ndarray)) or len(domain) != 2:
        raise InvalidInputError(f"path.domain: expected (a, b), got {domain!r:.60}",
                                field="path.domain")
    a, b = (as_scalar(v, "path.domain", max_abs=MAX_MAGNITUDE) for v in domain)
    if not a < b:
        raise InvalidInputError(f"path.domain: expected a < b, got ({a:g}, {b:g})",
                                field="path.domain")
    return a, b


def path_from(obj: Any, domain: tuple[float, float] | None = None, *,
              check: bool = True) -> MappedPath:
    """A kinoreach path from another library's path object or from three callables.

    Parameters
    ----------
    obj
        One of

        * a SciPy :class:`~scipy.interpolate.PPoly` (:class:`~scipy.interpolate.CubicSpline`,
          ...) or :class:`~scipy.interpolate.BSpline` with values ``(nv,)`` per point;
          it must be twice continuously differentiable (checked: q, q' and q'' may not
          jump at a breakpoint; a BSpline's knot multiplicities must leave it C²);
        * a toppra path (``toppra.SplineInterpolator`` or any
          ``toppra.interpolator.AbstractGeometricPath``, evaluated as ``path(x, order)``);
        * a tuple ``(q, dq, ddq)`` of vectorised callables, ``f(x) -> (n, nv)`` for
          ``x`` of shape ``(n,)``, which needs ``domain``; the derivatives are checked
          against central differences of q and dq unless ``check=False``.
    domain
        ``(a, b)`` of the user's parameter mapped to s ∈ [0, 1]; defaults to the
        object's own interval (its breakpoints' or knots' span, toppra's
        ``path_interval``).

    Returns
    -------
    MappedPath
        With ``domain``, ``scale = b − a``, :meth:`~MappedPath.to_user` /
        :meth:`~MappedPath.from_user` (ẋ = scale · ṡ), and the source's breakpoints
        in (0, 1) as known kinks.

    Raises
    ------
    InvalidInputError
        ``path``: an unsupported object, a path that is not C², a bad domain, or
        derivatives that do not match q.
    """
    from scipy.interpolate import BSpline, PPoly

    if isinstance(obj, BSpline):
        return _from_bspline(obj, domain)
    if isinstance(obj, PPoly):
        return _from_ppoly(obj, domain, f"scipy {type(obj).__name__}")
    if any(c.__module__.split(".")[0] == "toppra" for c in type(obj).__mro__):
        return _from_toppra(obj, domain)
    if isinstance(obj, (tuple, list)) and len(obj) == 3 and all(callable(f) for f in obj):
        if domain is None:
            raise InvalidInputError(
                "path.domain: three callables (q, dq, ddq) need domain=(a, b)",
                field="path.domain")
        a, b = _domain(domain, None)
        probe = np.asarray(obj[0](np.array([a, b])), dtype=float)
        nv = probe.shape[1] if probe.ndim == 2 else 1
        path = MappedPath(obj[0], obj[1], obj[2], (a, b), nv, source="callables",
                          taylor_outside=True)
        if check:
            _check_derivatives(path)
        return path
    raise InvalidInputError(
        f"path: cannot make a path from {type(obj).__name__}; expected a scipy PPoly / "
        "CubicSpline / BSpline, a toppra path, or callables (q, dq, ddq) with domain=(a, b)",
        field="path")


def _domain(domain: tuple[float, float] | None, own: tuple[float, float] | None) -> tuple[float, float]:
    """The validated ``(a, b)``: ``domain`` if given (inside ``own`` if known), else ``own``."""
    if domain is None:
        assert own is not None
        domain = own
    try:
        a, b = (as_scalar(v, "path.domain") for v in domain)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"path.domain: expected (a, b), got {domain!r}",
                                field="path.domain") from exc
    if not b > a:
        raise InvalidInputError(f"path.domain: expected a < b, got ({a:g}, {b:g})",
                                field="path.domain")
    if own is not None and (a < own[0] or b > own[1]):
        raise InvalidInputError(
            f"path.domain: ({a:g}, {b:g}) is outside the object's interval "
            f"({own[0]:g}, {own[1]:g})", field="path.domain")
    return a, b


def _from_ppoly(pp: PPoly, domain: tuple[float, float] | None, source: str) -> MappedPath:
    from scipy.interpolate import PPoly

    c = np.asarray(pp.c, dtype=float)
    if c.ndim not in (2, 3):
        raise InvalidInputError(f"path: {source} values must be vectors, got c.shape {c.shape}",
                                field="path")
    if c.ndim == 2:
        c = c[:, :, None]
    x = np.asarray(pp.x, dtype=float)
    _check_c2_ppoly(c, x, source)
    poly = PPoly(c, x, extrapolate=True)  # the cache samples slightly beyond the ends
    d1, d2 = poly.derivative(1), poly.derivative(2)
    a, b = _domain(domain, (float(x[0]), float(x[-1])))
    return MappedPath(poly, d1, d2, (a, b), c.shape[2], breakpoints=x[1:-1], source=source)


def _check_c2_ppoly(c: Array, x: Array, source: str) -> None:
    """Raise unless q, q', q'' are continuous at the interior breakpoints of the
    piecewise polynomial with coefficients ``c`` (highest power first) on ``x``."""
    k = c.shape[0] - 1
    h = np.diff(x)[:-1]  # widths of the pieces left of each interior breakpoint
    for d in range(3):
        if d > k:
            break
        # d-th derivative of the left piece at its right end, of the right piece at 0
        powers = np.arange(k - d, -1, -1)
        coeff = np.array([factorial(p + d) / factorial(p) for p in powers])
        left = np.einsum("p,pmj,pm->mj", coeff, c[: k + 1 - d, :-1], h[None, :] ** powers[:, None])
        right = factorial(d) * c[k - d, 1:]
        scale = max(np.abs(left).max(initial=0.0), np.abs(right).max(initial=0.0), 1e-300)
        jump = np.abs(left - right) / scale
        if jump.size and jump.max() > PATH_C2_RTOL:
            m, j = np.unravel_index(int(np.argmax(jump)), jump.shape)
            what = ("q", "dq", "ddq")[d]
            raise InvalidInputError(
                f"path: {source} is not twice continuously differentiable: {what} of "
                f"column {j} jumps by {abs(left[m, j] - right[m, j]):.3g} at the breakpoint "
                f"x = {x[m + 1]:.6g}; kinoreach needs a C2 path (e.g. a cubic spline)",
                field="path")


def _from_bspline(spl: BSpline, domain: tuple[float, float] | None) -> MappedPath:
    from scipy.interpolate import BSpline

    t, k = np.asarray(spl.t, dtype=float), int(spl.k)
    c = np.asarray(spl.c, dtype=float)
    if c.ndim not in (1, 2):
        raise InvalidInputError(f"path: BSpline values must be vectors, got c.shape {c.shape}",
                                field="path")
    n = t.size - k - 1
    lo, hi = float(t[k]), float(t[n])
    inner, counts = np.unique(t[k + 1:n], return_counts=True)
    inner_mask = (inner > lo) & (inner < hi)
    inner, counts = inner[inner_mask], counts[inner_mask]
    # at a knot of multiplicity m a degree-k B-spline is C^(k - m)
    if np.any(k - counts < 2):
        i = int(np.argmax(k - counts < 2))
        raise InvalidInputError(
            f"path: the BSpline (degree {k}) is only C{max(k - counts[i], -1)} at its knot "
            f"x = {inner[i]:.6g} (multiplicity {counts[i]}); kinoreach needs a C2 path "
            "(degree >= 3 with simple interior knots)", field="path")
    spl = BSpline(t, c, k, extrapolate=True)
    nv = 1 if c.ndim == 1 else c.shape[1]
    a, b = _domain(domain, (lo, hi))
    return MappedPath(spl, spl.derivative(1), spl.derivative(2), (a, b), nv,
                      breakpoints=inner, source=f"scipy BSpline (degree {k})")


def _from_toppra(path: Any, domain: tuple[float, float] | None) -> MappedPath:
    from scipy.interpolate import PPoly
    from toppra.interpolator import AbstractGeometricPath, SplineInterpolator

    if isinstance(path, SplineInterpolator) and isinstance(getattr(path, "cspl", None), PPoly):
        return _from_ppoly(path.cspl, domain, "toppra SplineInterpolator")
    if not isinstance(path, AbstractGeometricPath):
        raise InvalidInputError(
            f"path: {type(path).__name__} is not a toppra AbstractGeometricPath", field="path")
    own = tuple(float(v) for v in np.asarray(path.path_interval, dtype=float))
    a, b = _domain(domain, own)  # type: ignore[arg-type]
    try:
        bps = np.asarray(path.waypoints[0], dtype=float)
    except (AttributeError, NotImplementedError, TypeError, IndexError):
        bps = np.empty(0)

    def order(i: int) -> Callable[[Array], Array]:
        def f(x: Array) -> Array:
            return np.asarray(path(x, i), dtype=float)
        return f

    mapped = MappedPath(order(0), order(1), order(2), (a, b), int(path.dof),
                        breakpoints=bps[1:-1] if bps.ndim == 1 else (),
                        source=f"toppra {type(path).__name__}", taylor_outside=True)
    _check_derivatives(mapped)
    return mapped


def _check_derivatives(path: MappedPath, samples: int = 101) -> None:
    """Raise unless dq and ddq of ``path`` match central differences of q and dq."""
    h = 1e-5
    s = np.linspace(2 * h, 1.0 - 2 * h, samples)  # inside the domain: no extrapolation
    q, dq, ddq = path.evaluate(s)
    if q.shape != (samples, path.nv) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))
                                             and np.all(np.isfinite(ddq))):
        raise InvalidInputError(
            f"path: {path.source} must return finite arrays of shape (n, {path.nv}) on the "
            f"domain {path.domain}", field="path")
    qp, dqp, _ = path.evaluate(s + h)
    qm, dqm, _ = path.evaluate(s - h)
    for name, exact, approx in (("dq", dq, (qp - qm) / (2 * h)), ("ddq", ddq, (dqp - dqm) / (2 * h))):
        err = np.abs(exact - approx).max() / (np.abs(exact).max() + 1.0)
        if err > PATH_DERIVATIVE_RTOL:
            raise InvalidInputError(
                f"path: {name} of {path.source} does not match the derivative of "
                f"{'q' if name == 'dq' else 'dq'} (relative difference {err:.3g}); pass the "
                "derivatives with respect to the same parameter x", field="path")
