"""The compiled engine's controller and closed-loop kernels (cpp/include/kinoreach/
controller.hpp and closed_loop.hpp), reached through the seam of :mod:`kinoreach.engine`
(its rules hold: arrays in and out, preconditions raised as InvalidInputError).

The motion layer chooses its engine as :class:`~kinoreach.flow.options.IntegrationOptions`
does: ``"auto"`` (the native engine where ``kinoreach._core`` imports, else the
reference), ``"native"`` (or an error naming the field) and ``"python"`` (the NumPy
reference, kept as the definition the differential tests hold the native engine to).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._util.validation import as_choice
from ..engine import NativeDynamics, _array, _call, available, choose, load_dynamics, native

Array = NDArray[np.float64]

#: the values of an ``engine`` argument of the motion layer
ENGINE_CHOICES = ("auto", "native", "python")

#: each dynamics cache's native copy, made once (a cache is immutable)
_DYNAMICS: weakref.WeakKeyDictionary[Any, NativeDynamics] = weakref.WeakKeyDictionary()


def use_native(choice: object, field: str = "engine") -> bool:
    """Whether ``choice`` (one of :data:`ENGINE_CHOICES`) runs the native engine.

    Raises
    ------
    InvalidInputError
        ``choice`` is not a choice, or ``"native"`` is asked for and not built
        (named ``field``).
    """
    name = as_choice(choice, field, ENGINE_CHOICES)
    if name == "python":
        return False
    if name == "auto":
        return available()
    if not available():
        choose("native")  # raises, naming the engine
    return True


def controller_table(knots: Array, coefficients: Array, inv_h: Array) -> Any:
    """The native table of an ActuationController (validated and copied once)."""
    core = native()
    return _call(core.ControllerTable, _array(knots, "controller.s"),
                 _array(coefficients, "controller.coefficients"),
                 _array(inv_h, "controller.inv_h"))


def dynamics(cache: Any) -> NativeDynamics:
    """The native copy of a dynamics cache, made on first use."""
    dyn = _DYNAMICS.get(cache)
    if dyn is None:
        dyn = _DYNAMICS[cache] = load_dynamics(cache)
    return dyn


def affine_rows(dyn: NativeDynamics, s: Array, tau_min: Array, tau_max: Array,
                n_blocks: int) -> tuple[Array, Array, Array, Array]:
    """``(aD, bD, aA, bA)``, each (K, n), of constant rows at ``s`` in the cache's range
    (:func:`kinoreach.xset.rows.affine_coefficients` of the cache's rows, bit for bit)."""
    return _call(native().collocation_rows, dyn.handle, _array(s, "s"),
                 _array(tau_min, "tau_min"), _array(tau_max, "tau_max"), int(n_blocks))


def field(aD: Array, bD: Array, aA: Array, bA: Array, zu: Array, zl: Array, Y: Array,
          level: float | None) -> tuple[Array, Array, NDArray[np.int64], Array, Array]:
    """``(F, dF/dy, mode, D, A)`` of the closed loop in s at stage values ``Y``
    (:meth:`kinoreach.motion._collocation_field._Field.evaluate`, bit for bit); the
    coefficient arrays (K, n) may be slices of a larger grid's rows."""
    return _call(native().collocation_field, aD, bD, aA, bA, _array(zu, "rows.zu"),
                 _array(zl, "rows.zl"), _array(Y, "Y"), level is not None,
                 0.0 if level is None else float(level))


def newton(rows: Any, h: Array, y0: float, guess: Array, level: float | None, sweeps: int,
           min_span: int, rtol: float) -> tuple[int, Array, Array, Array, NDArray[np.int64],
                                                 Array, Array]:
    """The Newton solve of the Gauss collocation on a grid of widths ``h``
    (:func:`kinoreach.motion._collocation._newton`, bit for bit): ``(done, y, Y, F,
    mode, D, A)``, ``done`` intervals converged; ``rows`` the stages' coefficients."""
    return _call(native().collocation_newton, rows.aD, rows.bD, rows.aA, rows.bA,
                 _array(rows.zu, "rows.zu"), _array(rows.zl, "rows.zl"), _array(h, "h"),
                 float(y0), _array(guess, "guess"), level is not None,
                 0.0 if level is None else float(level), int(sweeps), int(min_span),
                 float(rtol))
