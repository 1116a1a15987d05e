"""Small input checks shared by the public constructors and functions.

Every check raises :class:`~kinoreach.errors.InvalidInputError` whose message starts
with the argument's name and shows the value; bools and strings are never numbers.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

_T = TypeVar("_T")

#: largest magnitude of a limit, torque, speed, ... given to the library (the same
#: bound as a problem file's numbers, :data:`kinoreach.io.problem_file.MAX_MAGNITUDE`):
#: far above any real arm, far below overflow when the path dynamics square and divide
#: them (torque limits of 1e300 overflow to inf and the sweep never ends)
MAX_MAGNITUDE = 1e9
#: smallest ε of Algorithm 2 (the same bound as a problem file's ``solver.eps``,
#: :data:`kinoreach.io.problem_file.EPS_MIN`): below the integrator's resolution in ṡ
#: (about rtol·ṡ + atol ≈ 1e-9 at the default tolerances) the offset trajectory is the
#: boundary itself and the sweep makes no progress
EPS_MIN = 1e-9
#: range of ``n_scan`` (as a problem file's ``solver.n_scan``): below 64 the scan grid
#: misses kinks; above 1e5 the boundary tables cost hundreds of MB
N_SCAN_MIN, N_SCAN_MAX = 64, 100_000
#: largest solver.rtol and solver.atol (and IntegrationOptions'): the boundaries of
#: R_ε are certified only while the integration error, about rtol·ṡ² + atol in ṡ²,
#: stays below the ε offset of Algorithm 2 and the check points' margins; at 1e-6 it
#: is already the size of the finest ε users ask for
TOL_MAX = 1e-6
#: smallest ``spacing`` of :meth:`ReachAvoidSet.knots` / ``controller`` / ``polylines``:
#: 1e6 grid points on [0, 1] (the defaults are 2e-3 and 2e-4); a smaller spacing only
#: costs memory and time
SPACING_MIN = 1e-6

#: integrator methods of :func:`scipy.integrate.solve_ivp` that are explicit
EXPLICIT_METHODS = ("RK23", "RK45", "DOP853")


def _show(value: Any) -> str:
    """A short repr of ``value`` for messages."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def is_number(value: Any) -> bool:
    """True for a real number (Python, NumPy scalar or 0-d array); False for bools and
    strings."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def _numeric_array(value: Any, field: str, what: str) -> NDArray[np.float64]:
    """``value`` as a float array; refuses bools, strings, None and ragged lists."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{field}: expected {what}, got {_show(value)}", field=field) from exc
    kind = raw.dtype.kind
    if kind == "O":
        if not all(is_number(v) for v in raw.flat):
            raise InvalidInputError(f"{field}: expected {what}, got {_show(value)}", field=field)
    elif kind not in "iuf":
        raise InvalidInputError(f"{field}: expected {what}, got {_show(value)}", field=field)
    try:
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"{field}: expected {what}, got {_show(value)}", field=field) from exc


def _refuse_bools(value: Any, field: str, what: str) -> None:
    """Refuse a list (of lists) that mixes bools in with numbers (NumPy makes them 0/1)."""
    if isinstance(value, (list, tuple)):
        for v in value:
            if isinstance(v, (bool, np.bool_, str, bytes)):
                raise InvalidInputError(f"{field}: expected {what}, got {_show(value)}",
                                        field=field)
            _refuse_bools(v, field, what)


def as_vector(value: ArrayLike, field: str, size: int | None = None, *,
              max_abs: float | None = None, finite: bool = True) -> NDArray[np.float64]:
    """Return ``value`` as a 1-D float array, or raise naming ``field``.

    Values must be finite (``finite=False``: not NaN; ±inf allowed) and, with
    ``max_abs``, finite values must have magnitude at most ``max_abs``.
    """
    _refuse_bools(value, field, "a list of numbers")
    arr = _numeric_array(value, field, "a list of numbers")
    if arr.ndim != 1:
        raise InvalidInputError(f"{field}: expected a 1-D array, got shape {arr.shape}", field=field)
    if size is not None and arr.shape[0] != size:
        raise InvalidInputError(f"{field}: expected {size} values, got {arr.shape[0]}", field=field)
    if np.any(np.isnan(arr)) or (finite and not np.all(np.isfinite(arr))):
        raise InvalidInputError(f"{field}: values must be {'finite' if finite else 'numbers'}, "
                                f"got {arr.tolist()}", field=field)
    if max_abs is not None:
        big = np.isfinite(arr) & (np.abs(arr) > max_abs)
        if np.any(big):
            raise InvalidInputError(
                f"{field}: magnitude must be <= {max_abs:g}, got {float(arr[big][0]):g}", field=field)
    return arr


def as_s_array(s: ArrayLike, field: str = "s", *, unit: bool = False
               ) -> tuple[NDArray[np.float64], bool]:
    """Return ``(s as a 1-D array, was_scalar)``; reject NaN and non-numbers, and with
    ``unit`` values outside [0, 1] (the path parameter's range)."""
    _refuse_bools(s, field, "numbers")
    if isinstance(s, (bool, np.bool_)):
        raise InvalidInputError(f"{field}: expected numbers, got {s!r}", field=field)
    arr = _numeric_array(s, field, "numbers")
    scalar = arr.ndim == 0
    arr = np.atleast_1d(arr)
    if arr.ndim != 1:
        raise InvalidInputError(f"{field}: expected a scalar or 1-D array, got shape {arr.shape}",
                                field=field)
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)][:3].tolist()
        raise InvalidInputError(f"{field}: values must be finite, got {bad}", field=field)
    if unit and arr.size and (arr.min() < 0.0 or arr.max() > 1.0):
        bad = arr[(arr < 0.0) | (arr > 1.0)][:3].tolist()
        raise InvalidInputError(f"{field}: must be in [0, 1] (the path parameter), got {bad}",
                                field=field)
    return arr, scalar


def as_unit_s(s: ArrayLike, field: str = "s") -> NDArray[np.float64]:
    """``s`` as a 1-D array of path parameters in [0, 1] (see :func:`as_s_array`)."""
    return as_s_array(s, field, unit=True)[0]


def as_states(s: ArrayLike, sd: ArrayLike, *, unit: bool = True
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(s, sd)`` as 1-D arrays broadcast together; raises naming ``sd`` when the
    shapes do not broadcast (``unit``: s in [0, 1])."""
    s_arr = as_s_array(s, "s", unit=unit)[0]
    sd_arr = as_s_array(sd, "sd")[0]
    try:
        s_b, sd_b = np.broadcast_arrays(s_arr, sd_arr)
    except ValueError as exc:
        raise InvalidInputError(
            f"sd: {sd_arr.shape[0]} values do not match the {s_arr.shape[0]} values of s",
            field="sd") from exc
    return s_b, sd_b


def as_scalar(value: float, field: str, *, positive: bool = False, nonnegative: bool = False,
              lo: float | None = None, hi: float | None = None,
              max_abs: float | None = None) -> float:
    """Return ``value`` as a finite float, optionally required positive / non-negative /
    in ``[lo, hi]`` / of magnitude at most ``max_abs``. Bools and strings are refused."""
    if not is_number(value):
        raise InvalidInputError(f"{field}: expected a number, got {_show(value)}", field=field)
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"{field}: expected a number, got {_show(value)}", field=field) from exc
    if not np.isfinite(out):
        raise InvalidInputError(f"{field}: must be finite, got {value!r}", field=field)
    if positive and out <= 0:
        raise InvalidInputError(f"{field}: must be > 0, got {out}", field=field)
    if nonnegative and out < 0:
        raise InvalidInputError(f"{field}: must be >= 0, got {out}", field=field)
    if lo is not None and out < lo:
        raise InvalidInputError(f"{field}: must be >= {lo:g}, got {out:g}", field=field)
    if hi is not None and out > hi:
        raise InvalidInputError(f"{field}: must be <= {hi:g}, got {out:g}", field=field)
    if max_abs is not None and abs(out) > max_abs:
        raise InvalidInputError(f"{field}: magnitude must be <= {max_abs:g}, got {out:g}",
                                field=field)
    return out


def as_int(value: Any, field: str, lo: int | None = None, hi: int | None = None) -> int:
    """Return ``value`` as an int in ``[lo, hi]``; floats, bools and strings are refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral,)):
        raise InvalidInputError(f"{field}: expected an integer, got {_show(value)}", field=field)
    out = int(value)
    if (lo is not None and out < lo) or (hi is not None and out > hi):
        rng = (f"[{lo}, {hi}]" if lo is not None and hi is not None
               else f">= {lo}" if lo is not None else f"<= {hi}")
        raise InvalidInputError(f"{field}: must be in {rng}, got {out}", field=field)
    return out


def as_choice(value: Any, field: str, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise InvalidInputError(
            f"{field}: must be one of {', '.join(map(repr, choices))}, got {_show(value)}",
            field=field)
    return value


def as_bool(value: Any, field: str) -> bool:
    """Return ``value`` if it is a bool (Python or NumPy)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(f"{field}: expected True or False, got {_show(value)}", field=field)
    return bool(value)


def as_instance(value: _T, field: str, cls: type | tuple[type, ...], what: str) -> _T:
    """Return ``value`` if it is an instance of ``cls`` (``what`` names it in the message)."""
    if not isinstance(value, cls):
        raise InvalidInputError(f"{field}: expected {what}, got {type(value).__name__} "
                                f"{_show(value)}", field=field)
    return value
