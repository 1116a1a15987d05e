"""Backward extreme trajectories T_b(x0, λ) (eqs. (12)–(14)) in one native call.

:func:`backward_extreme` is the native counterpart of
:func:`kinoreach.flow.backward.integrate_backward` for problems whose constraint set is
evaluated in closed form (``problem.xset.closed_form``: constant torque limits, joint
acceleration rows, a certified dynamics cache) with no state limits other than joint
velocity limits: the same trajectory (end reason, end point, ṡ(s) to the integration
tolerance), integrated by cpp/src/extreme.cpp with DOP853 and its dense output, the
GIL released, Ctrl-C answered within a few hundred steps.

The engine sits below the problem's layer, so a problem is read by its attributes only
(``xset.closed_form``, ``dynamics_cache``, ``rows``, ``beta_floor``, ``limits``,
``table()``), and the result is a :class:`NativeExtreme`: the fields and methods of
:class:`kinoreach.flow.extreme.ExtremeTrajectory` (``solution`` is a dense output
called as :class:`scipy.integrate.OdeSolution` is), so that class can be built from it.
What is prepared once per problem (the cache's polynomials, the rows, the β floor,
the boundary table's grid) is kept in a :class:`NativeSet` for as long as the problem
lives, never on the problem itself.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import IntegrationError, InvalidInputError
from . import _array, _call, available, load_dynamics, native
from .sets import row_layout_supported

Array = NDArray[np.float64]
EndReason = Literal["upper", "lower", "start", "stop"]

__all__ = ["DenseOutput", "NativeExtreme", "NativeSet", "NativeStalled", "backward_extreme",
           "native_set", "refusal", "supports", "y_scale"]

#: the defaults of kinoreach.flow.options.IntegrationOptions (rtol, atol, max_step)
DEFAULT_RTOL, DEFAULT_ATOL, DEFAULT_MAX_STEP = 1e-10, 1e-10, 0.05

#: most integrator steps of one trajectory (an IntegrationError beyond): the UR5 paper
#: line takes 5–40, a 50-waypoint UR10 spline a few hundred
MAX_STEPS = 200000

#: the state limit the native engine evaluates itself (by qualified name: the engine
#: sits below kinoreach.model and does not import it)
_VELOCITY_LIMIT = ("kinoreach.model.limits", "JointVelocityLimit")


class _Options(Protocol):
    @property
    def rtol(self) -> float: ...
    @property
    def atol(self) -> float: ...
    @property
    def max_step(self) -> float: ...


def _unsupported(problem: Any) -> str | None:
    """Why ``problem`` cannot run natively, or None."""
    xset = getattr(problem, "xset", None)
    if not getattr(xset, "closed_form", False):
        return "its constraint set is not in closed form (non-constant torque limits or " \
               "no certified dynamics cache)"
    if getattr(problem, "dynamics_cache", None) is None:
        return "it has no dynamics cache"
    if not row_layout_supported(getattr(problem, "rows", None)):
        return "its rows of eq. (1) are not nv torque rows and joint acceleration blocks"
    for lim in getattr(problem, "limits", ()):
        kind = (type(lim).__module__, type(lim).__qualname__)
        if kind != _VELOCITY_LIMIT:
            return f"its state limit {type(lim).__name__} is evaluated in Python"
    return None


class NativeStalled(IntegrationError):
    """The native step size underflowed on a segment (a stall at a singularity of the
    path dynamics, or a frozen-row segment the adaptive steps cannot pass).

    The reference integrates a frozen segment exactly per cache panel
    (:mod:`kinoreach.flow._exact`), so it can pass where the native DOP853 steps stall:
    a caller that has the reference may run it instead (the only native failure that
    is a documented limit rather than a failure; it is an
    :class:`~kinoreach.errors.IntegrationError` for every other caller)."""


def refusal(problem: Any, s0: float, s_stop: float, method: str = "DOP853") -> str | None:
    """Why :func:`backward_extreme` would refuse T_b from ``s0`` down to ``s_stop`` on
    ``problem`` for a documented limit of the native engine (not built, a problem it
    does not support, another integration ``method``, a point outside the range of the
    dynamics cache, where the reference extrapolates), or None."""
    if not available():
        return "kinoreach._core is not built (reinstall with `pip install .`)"
    if method != "DOP853":
        return f"its integrator is DOP853, got options.method = {method!r}"
    why = _unsupported(problem)
    if why is not None:
        return f"the problem is not supported: {why}"
    cache = problem.dynamics_cache
    lo, hi = max(0.0, float(cache.s_lo)), min(1.0, float(cache.s_hi))
    for name, v in (("s0", s0), ("s_stop", s_stop)):
        if not lo <= v <= hi:
            return f"{name} = {v!r} is outside the dynamics cache's range [{lo!r}, {hi!r}]"
    return None


def supports(problem: Any) -> bool:
    """Whether :func:`backward_extreme` runs ``problem`` natively (closed-form X, state
    limits at most joint velocity limits)."""
    return _unsupported(problem) is None


class NativeSet:
    """What :func:`backward_extreme` reads of one problem, prepared once: the native
    X (cache, rows, β floor, joint velocity limits) and the boundary table's grid."""

    def __init__(self, problem: Any) -> None:
        why = _unsupported(problem)
        if why is not None:
            raise InvalidInputError(f"problem: the native engine cannot integrate it: {why}",
                                    field="problem")
        core = native()
        rows = problem.rows
        v_max = [np.asarray(lim.v_max, dtype=float) for lim in problem.limits]
        v = np.minimum.reduce(v_max) if v_max else np.empty(0)
        self.dynamics = load_dynamics(problem.dynamics_cache)
        self.handle = _call(core.ClosedFormSet, self.dynamics.handle,
                            _array(rows.tau_min, "tau_min"), _array(rows.tau_max, "tau_max"),
                            int(rows.n_blocks), float(problem.beta_floor), _array(v, "v_max"))
        #: the points of the problem's boundary table (X is checked there too) and C_l²,
        #: C_u² there (read from the table, not recomputed per trajectory)
        grid, lo_sq, up_sq = problem.table().envelopes()
        self.grid: Array = np.ascontiguousarray(grid, dtype=float)
        self.lo_sq: Array = np.ascontiguousarray(lo_sq, dtype=float)
        self.up_sq: Array = np.ascontiguousarray(up_sq, dtype=float)
        #: the scale of y = ṡ² on this problem (see :func:`y_scale`)
        self.y_scale: float = y_scale(self.up_sq)


def y_scale(up_sq: Array) -> float:
    """The scale of y = ṡ² on a problem: the largest finite C_u² of its boundary table,
    at most 1 (1 where none is finite and positive).

    The absolute tolerance of the native integrator is ``atol`` times this scale. The
    reference integrates most segments exactly per cache panel (accurate to ``rtol``
    relative however small y is); DOP853's error control is absolute where
    rtol·|y| < atol, so on a problem whose whole X lies below y = atol / rtol (small
    limits: C_u² ~ 1e-12) an unscaled ``atol`` would let errors of the size of the
    set itself pass. Scaled, the native trajectories of a problem whose limits are
    scaled by a are those of the original scaled by a, as the reference's are."""
    fin = up_sq[np.isfinite(up_sq) & (up_sq > 0.0)]
    return float(min(1.0, fin.max())) if fin.size else 1.0


_SETS: weakref.WeakKeyDictionary[Any, NativeSet] = weakref.WeakKeyDictionary()


def native_set(problem: Any) -> NativeSet:
    """The :class:`NativeSet` of ``problem``, built on first use and kept while the
    problem lives."""
    known = _SETS.get(problem)
    if known is None:
        known = _SETS[problem] = NativeSet(problem)
    return known


class DenseOutput:
    """y = ṡ² along a native trajectory: the DOP853 dense output of each step, called as
    :class:`scipy.integrate.OdeSolution` is (a float gives shape ``(1,)``, an array of
    n points shape ``(1, n)``). ``ends`` (descending): the step points; step k spans
    ``[ends[k + 1], ends[k]]``."""

    def __init__(self, ends: Array, s_old: Array, h: Array, y_old: Array, F: Array) -> None:
        self.ends, self.s_old, self.h, self.y_old, self.F = ends, s_old, h, y_old, F
        self.t_min, self.t_max = float(ends[-1]), float(ends[0])

    def __call__(self, s: float | ArrayLike) -> Array:
        t = np.asarray(s, dtype=float)
        if t.ndim > 1:
            raise InvalidInputError(f"s: expected a float or a 1-d array, got {t.ndim} "
                                    "dimensions", field="s")
        pts = np.ascontiguousarray(t.reshape(-1))
        if not pts.size:
            return np.empty((1, 0))
        y = _call(native().dense_eval, self.ends, self.s_old, self.h, self.y_old, self.F, pts)
        return y if t.ndim == 0 else y[None, :]


@dataclass(frozen=True)
class NativeExtreme:
    """A backward extreme trajectory from the native engine: the fields of
    :class:`kinoreach.flow.extreme.ExtremeTrajectory` (``lam`` … ``s_steps``), then the
    integrator's values at its steps and its cost."""

    lam: float
    s_start: float
    s_end: float
    sd_start: float
    sd_end: float
    end: EndReason
    solution: DenseOutput = field(repr=False)
    s_steps: Array = field(repr=False)
    #: y = ṡ² and dy/ds = 2u at ``s_steps``
    y_steps: Array = field(repr=False)
    dy_steps: Array = field(repr=False)
    #: right-hand side evaluations and frozen-row segments of the integration
    n_rhs: int = 0
    n_segments: int = 0

    def fields(self) -> dict[str, Any]:
        """The keyword arguments of an ExtremeTrajectory with this trajectory."""
        return {"lam": self.lam, "s_start": self.s_start, "s_end": self.s_end,
                "sd_start": self.sd_start, "sd_end": self.sd_end, "end": self.end,
                "solution": self.solution, "s_steps": self.s_steps}


def _scalar(x: object, name: str) -> float:
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected a number, got {x!r:.80}", field=name) \
            from None
    return v


def backward_extreme(problem: Any, s0: float, sd0: float, lam: float, s_stop: float = 0.0,
                     options: _Options | None = None, tangents: ArrayLike | None = None,
                     max_steps: int = MAX_STEPS) -> NativeExtreme:
    """Integrate T_b((s0, sd0), λ) towards smaller s until it leaves X or s = s_stop,
    natively (the semantics of :func:`kinoreach.flow.backward.integrate_backward`).

    Parameters
    ----------
    problem
        A :class:`kinoreach.Problem` that :func:`supports` accepts.
    s0, sd0
        The start: 0 <= s_stop < s0 <= 1, sd0 >= 0.
    lam
        λ in [0, 1] of u = D + λ(A − D) (10).
    s_stop
        Where the trajectory ends at the latest (``end="start"`` for 0, ``"stop"``
        otherwise).
    options
        ``rtol``, ``atol`` (on y = ṡ², times the problem's :func:`y_scale`) and
        ``max_step`` as
        :class:`kinoreach.flow.options.IntegrationOptions` holds them (its ``method`` is
        not read: the native integrator is DOP853); None for their defaults.
    tangents
        s-values where X is checked exactly (roots of S and kinks of Definition 5, as
        for the reference).
    max_steps
        Most integrator steps (an :class:`~kinoreach.errors.IntegrationError` beyond).

    Raises
    ------
    InvalidInputError
        A start, λ, s_stop or option out of range (``field`` names it), or a problem the
        native engine cannot integrate (``field="problem"``).
    NativeStalled
        The step size underflowed (a stall at a singularity of the path dynamics).
    IntegrationError
        The trajectory exceeds its step or switch budget.
    KeyboardInterrupt
        Ctrl-C during the call.
    """
    xs = native_set(problem)
    core = native()
    s0_, sd0_, lam_, stop_ = (_scalar(v, n) for v, n in
                              ((s0, "s0"), (sd0, "sd0"), (lam, "lam"), (s_stop, "s_stop")))
    rtol = _scalar(getattr(options, "rtol", DEFAULT_RTOL), "options.rtol")
    atol = _scalar(getattr(options, "atol", DEFAULT_ATOL), "options.atol") * xs.y_scale
    max_step = _scalar(getattr(options, "max_step", DEFAULT_MAX_STEP), "options.max_step")
    tan = _array(np.empty(0) if tangents is None else tangents, "tangents").reshape(-1)
    try:
        r = _call(core.backward_extreme, xs.handle, s0_, sd0_, lam_, stop_, rtol, atol,
                  max_step, int(max_steps), xs.grid, tan, xs.lo_sq, xs.up_sq)
    except core.Stalled as exc:  # before its base class, core.IntegrationError
        raise NativeStalled(str(exc)) from None
    except core.IntegrationError as exc:
        raise IntegrationError(str(exc)) from None
    ends = r["s"]
    if ends.size == r["s_old"].size:  # left X at once: s_steps is [s0], the dense output
        ends = np.append(ends, r["s_old"][-1] + r["h"][-1])  # spans a step of ~1e-9
    solution = DenseOutput(ends, r["s_old"], r["h"], r["y_old"], r["F"])
    return NativeExtreme(lam=lam_, s_start=s0_, s_end=float(r["s_end"]), sd_start=sd0_,
                         sd_end=math.sqrt(max(float(r["y_end"]), 0.0)), end=r["end"],
                         solution=solution, s_steps=r["s"], y_steps=r["y"], dy_steps=r["dy"],
                         n_rhs=int(r["n_rhs"]), n_segments=int(r["n_segments"]))
