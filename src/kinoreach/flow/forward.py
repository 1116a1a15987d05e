"""The forward flow (11), ẋ1 = x2, ẋ2 = u(x), integrated forward: the one home of its
integration by an adaptive Runge-Kutta method.

Two independent variables, as the callers need them:

- ``independent="time"``: the state (s, ṡ) in t, ds/dt = ṡ, dṡ/dt = u(s, ṡ) (the
  closed loop, :func:`kinoreach.simulate`);
- ``independent="s"``: the state y = ṡ² in s, dy/ds = 2 u(s, y) (from (11):
  d(ṡ²)/ds = 2 s̈), which runs to a given s exactly and resolves y → 0 at rest (the
  forward extreme trajectories of :mod:`kinoreach.motion.profiles`, the closed loop's
  last stretch).

``u`` is given by the caller: a trajectory's λ through eq. (10) or a controller's
λ(x) (:mod:`kinoreach.xset.blend`). The backward flow T_b of the set's boundary is
:mod:`kinoreach.flow.backward`; the closed loop's vectorised collocation in s is its
own integrator (:mod:`kinoreach.motion._collocation`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

__all__ = ["ForwardRun", "integrate_forward", "terminal_event"]

Array = NDArray[np.float64]
Independent = Literal["s", "time"]
#: an event function g(independent, state) of :func:`scipy.integrate.solve_ivp`
Event = Callable[[float, Array], float]


def terminal_event(fn: Event, direction: float) -> Event:
    """``fn`` as a terminal event of :func:`integrate_forward` that fires where it
    crosses 0 in ``direction`` (+1 rising, −1 falling)."""
    fn.terminal = True  # type: ignore[attr-defined]
    fn.direction = direction  # type: ignore[attr-defined]
    return fn


@dataclass(frozen=True)
class ForwardRun:
    """A forward integration: ``sol``, the :func:`scipy.integrate.solve_ivp` result with
    dense output (``sol.sol``, ``sol.t``, ``sol.y``, ``sol.t_events``); ``reason``, how it
    ended: ``"end"`` (the end of the span), ``"event"`` (a terminal event, the first one
    listed of those that fired: ``event``) or ``"failed"`` (the step size control
    failed: ``sol.message``)."""

    sol: Any
    reason: str
    event: int | None = None

    @property
    def end(self) -> float:
        """The independent variable where the run ended."""
        return float(self.sol.t[-1])


def integrate_forward(accel: Callable[[float, float], float], x0: float | ArrayLike,
                      span: tuple[float, float], *, independent: Independent = "s",
                      events: Sequence[Event] = (), rtol: float, atol: float,
                      method: str = "DOP853", max_step: float = math.inf) -> ForwardRun:
    """Integrate the forward flow (11) from ``x0`` over ``span`` with dense output.

    Parameters
    ----------
    accel
        u = s̈ at a state: ``accel(s, y)`` with y = ṡ² for ``independent="s"``,
        ``accel(s, sd)`` for ``"time"`` (the state as the integrator has it, e.g. a
        trial stage with ṡ slightly below 0; the caller clips what it must). It may
        raise, or return ``nan`` to have the integrator reject the step.
    x0
        y0 = ṡ0² (``"s"``) or (s0, ṡ0) (``"time"``).
    span
        (s0, s_stop) or (t0, t_max).
    independent
        ``"s"`` or ``"time"`` (module docstring).
    events
        Event functions g(independent, state) (:func:`terminal_event`).
    rtol, atol, method, max_step
        Of :func:`scipy.integrate.solve_ivp` (an explicit method: RK23, RK45, DOP853).

    Returns
    -------
    ForwardRun
        The solution and how it ended.
    """
    from scipy.integrate import solve_ivp  # not loaded by what never integrates

    def in_s(s: float, y: Array) -> Array:
        return np.array([2.0 * accel(s, y[0])])

    def in_time(t: float, x: Array) -> Array:
        return np.array([x[1], accel(x[0], x[1])])

    rhs: Callable[[float, Array], Array]
    y0: Any
    if independent == "s":
        rhs, y0 = in_s, [x0]
    elif independent == "time":
        rhs, y0 = in_time, x0
    else:
        raise InvalidInputError(f"independent: expected 's' or 'time', got {independent!r}",
                                field="independent")
    sol = solve_ivp(rhs, span, y0, method=method, rtol=rtol, atol=atol, max_step=max_step,
                    events=list(events) or None, dense_output=True)
    if sol.status < 0:
        return ForwardRun(sol, "failed")
    if sol.status == 1:
        fired = [k for k, te in enumerate(sol.t_events) if te.size]
        return ForwardRun(sol, "event", fired[0])
    return ForwardRun(sol, "end")
