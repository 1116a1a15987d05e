"""Tolerances of the trajectory integrators (eqs. (12)–(14))."""

from __future__ import annotations

from dataclasses import dataclass

from .._util.validation import EXPLICIT_METHODS, MAX_MAGNITUDE, TOL_MAX, as_choice, as_scalar


@dataclass(frozen=True)
class IntegrationOptions:
    """Tolerances of the trajectory integrator.

    ``rtol``/``atol`` apply to y = ṡ² (defaults 1e-10 / 1e-10: boundary values
    accurate to about 1e-9 relative); ``method`` is any explicit
    :func:`scipy.integrate.solve_ivp` method; ``max_step`` bounds the step in s.
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    method: str = "DOP853"
    max_step: float = 0.05

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "max_step"):  # the bounds of a problem file's solver.*
            hi = TOL_MAX if name != "max_step" else None
            object.__setattr__(self, name, as_scalar(getattr(self, name), f"options.{name}",
                                                     positive=True, max_abs=MAX_MAGNITUDE,
                                                     hi=hi))
        as_choice(self.method, "options.method", EXPLICIT_METHODS)
