"""The seam between kinoreach and its compiled engine (``kinoreach._core``, cpp/).

The contract:

1. Two engines exist: ``"native"``, the C++ kernels built at ``pip install``, and
   ``"python"``, the NumPy code of kinoreach itself, kept as the reference.
   :func:`choose` names the one to use; ``None`` means ``"native"`` when
   ``kinoreach._core`` imports and ``"python"`` otherwise. Asking for ``"native"``
   where it cannot import raises, rather than quietly running the other engine.
2. The native engine is reached only through this module. Its functions take and
   return NumPy arrays (float64, C order; inputs are converted), never kinoreach
   objects: a dynamics cache enters as its arrays (:func:`load_dynamics`, which reads
   ``coef``, ``starts``, ``half``, ``centres``, ``s_lo`` and ``s_hi`` off any object
   that has them).
3. Every precondition (dimensions, sizes, finiteness, ordering, ranges) is checked
   before any computation; a violation raises
   :class:`~kinoreach.errors.InvalidInputError` whose ``field`` names the argument
   (``"s"``, ``"sd"``, ``"tau_min"``, ``"cache.starts"``, ...) and whose message
   names the value. The native code never aborts the interpreter.
4. The native results equal the reference's: the same formulas with the same
   operations in the same order (the build forbids fused multiply-adds), so the
   differential tests of tests/engine hold them to rounding (in practice bit for bit).
   Points are evaluated in the cache's range [s_lo, s_hi] only; the reference
   extrapolates its end panels beyond it, the native engine refuses.
5. Long native calls release the GIL, so threads (Dask workers) compute side by side.
6. The tolerances the kernels use are those of :mod:`kinoreach.tolerances`
   (``_core`` exposes its copies; the tests compare them).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType
from typing import Any, Literal, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

Array = NDArray[np.float64]
EngineName = Literal["native", "python"]
Side = Literal["right", "left"]
ENGINES: tuple[EngineName, ...] = ("native", "python")

__all__ = ["ENGINES", "NativeDynamics", "accel_bounds", "accel_candidates", "available",
           "choose", "joint_velocity_sq", "load_dynamics", "native", "torque_sq_envelope"]

_T = TypeVar("_T")


def _import_core() -> ModuleType | None:
    # imported by name: the module is compiled, and a source checkout run with
    # PYTHONPATH=src has none (then the reference engine is the default)
    try:
        return importlib.import_module("kinoreach._core")
    except ImportError:
        return None


_CORE = _import_core()


def available() -> bool:
    """Whether the native engine (``kinoreach._core``) is importable."""
    return _CORE is not None


def choose(engine: str | None = None) -> EngineName:
    """The engine to use: ``engine`` itself (``"native"`` or ``"python"``) or, for
    ``None``, ``"native"`` when it is available, else ``"python"`` (rule 1).

    Raises
    ------
    InvalidInputError
        ``engine`` is neither name, or ``"native"`` is asked for and not built.
    """
    if engine is None:
        return "native" if _CORE is not None else "python"
    if engine not in ENGINES:
        raise InvalidInputError(f"engine: expected 'native' or 'python', got {engine!r}",
                                field="engine")
    if engine == "native" and _CORE is None:
        raise InvalidInputError("engine: 'native' is not available (kinoreach._core did not "
                                "import: reinstall with `pip install .`)", field="engine")
    return "native" if engine == "native" else "python"


def native() -> ModuleType:
    """The compiled module itself (raises as :func:`choose` does when it is missing)."""
    choose("native")
    assert _CORE is not None
    return _CORE


def _call(fn: Callable[..., _T], *args: Any) -> _T:
    """Call a native function, its InvalidInput raised as InvalidInputError (rule 3)."""
    core = native()
    try:
        return fn(*args)
    except core.InvalidInput as exc:
        message, field = exc.args
        raise InvalidInputError(message, field=field) from None


def _array(x: ArrayLike, field: str) -> Array:
    """``x`` as a C-ordered float64 array (a copy only where needed)."""
    try:
        return np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{field}: expected numbers, got {x!r:.80}", field=field) \
            from exc


class CacheArrays(Protocol):
    """What :func:`load_dynamics` reads (a :class:`kinoreach.dynamics.DynamicsCache`)."""

    coef: Array
    starts: Array
    half: Array
    centres: Array
    s_lo: float
    s_hi: float


class NativeDynamics:
    """A dynamics cache loaded into the native engine (validated once, copied once).

    ``values`` and ``derivatives`` are those of
    :class:`kinoreach.dynamics.DynamicsCache` (the same panels, the same Horner
    scheme), for ``s`` inside ``[s_lo, s_hi]``.
    """

    def __init__(self, handle: Any) -> None:
        self.handle = handle
        self.nv: int = handle.nv
        self.s_lo: float = handle.s_lo
        self.s_hi: float = handle.s_hi

    def values(self, s: ArrayLike, side: Side = "right") -> Array:
        """``[q, q', q'', M, C, g]`` at ``s``, ``(n, 6 nv)``."""
        return _call(self.handle.values, _array(s, "s"), side)

    def derivatives(self, s: ArrayLike, side: Side = "right") -> Array:
        """d/ds of ``[M, C, g]`` at ``s``, ``(n, 3 nv)``."""
        return _call(self.handle.derivatives, _array(s, "s"), side)


def load_dynamics(cache: CacheArrays) -> NativeDynamics:
    """The native copy of a dynamics cache (rule 2)."""
    core = native()
    return NativeDynamics(_call(core.PathDynamics, _array(cache.coef, "cache.coef"),
                                _array(cache.starts, "cache.starts"),
                                _array(cache.half, "cache.half"),
                                _array(cache.centres, "cache.centres"),
                                float(cache.s_lo), float(cache.s_hi)))


def accel_bounds(dyn: NativeDynamics, s: ArrayLike, sd: ArrayLike, tau_min: ArrayLike,
                 tau_max: ArrayLike, n_blocks: int = 0, side: Side = "right"
                 ) -> tuple[Array, Array]:
    """``(D, A)`` at the states ``(s, sd)`` for constant limits of the rows (eqs. (2)–(4)):
    ``tau_min``/``tau_max`` hold the torque limits and then ``n_blocks`` joint
    acceleration blocks (:class:`kinoreach.xset.candidates.AffineRows`)."""
    return _call(native().accel_bounds, dyn.handle, _array(s, "s"), _array(sd, "sd"),
                 _array(tau_min, "tau_min"), _array(tau_max, "tau_max"), int(n_blocks), side)


def accel_candidates(dyn: NativeDynamics, s: ArrayLike, sd: ArrayLike, tau_min: ArrayLike,
                     tau_max: ArrayLike, n_blocks: int = 0, side: Side = "right"
                     ) -> tuple[Array, Array]:
    """Per-row ``(D_i, A_i)``, each ``(n, K)``, at the states ``(s, sd)`` (eqs. (2)–(3));
    ``(-inf, inf)`` for zero-inertia rows."""
    return _call(native().accel_candidates, dyn.handle, _array(s, "s"), _array(sd, "sd"),
                 _array(tau_min, "tau_min"), _array(tau_max, "tau_max"), int(n_blocks), side)


def torque_sq_envelope(dyn: NativeDynamics, s: ArrayLike, tau_min: ArrayLike,
                       tau_max: ArrayLike, n_blocks: int = 0, beta_floor: float = 0.0,
                       side: Side = "right") -> tuple[Array, Array]:
    """``(y_lo, y_hi)``: C_l² and C_u² of the constant rows alone at ``s`` (eq. (7)),
    as :func:`kinoreach.xset.candidates.torque_sq_envelope` gives them."""
    return _call(native().torque_sq_envelope, dyn.handle, _array(s, "s"),
                 _array(tau_min, "tau_min"), _array(tau_max, "tau_max"), int(n_blocks),
                 float(beta_floor), side)


def joint_velocity_sq(dyn: NativeDynamics, s: ArrayLike, v_max: ArrayLike,
                      side: Side = "right") -> Array:
    """The joint velocity candidates ṡ² ≤ (v_i / |q'_i|)², ``(n, nv)`` (inf where
    q'_i = 0)."""
    return _call(native().joint_velocity_sq, dyn.handle, _array(s, "s"),
                 _array(v_max, "v_max"), side)
