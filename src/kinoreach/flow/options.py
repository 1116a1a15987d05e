"""Tolerances of the trajectory integrators (eqs. (12)–(14)) and the engine that runs them."""

from __future__ import annotations

from dataclasses import dataclass

from .._util.validation import EXPLICIT_METHODS, MAX_MAGNITUDE, TOL_MAX, as_choice, as_scalar

#: the values of :attr:`IntegrationOptions.engine`
ENGINE_CHOICES = ("auto", "native", "python")


@dataclass(frozen=True)
class IntegrationOptions:
    """Tolerances of the trajectory integrator, and which engine integrates.

    ``rtol``/``atol`` apply to y = ṡ² (defaults 1e-10 / 1e-10: boundary values
    accurate to about 1e-9 relative); ``method`` is any explicit
    :func:`scipy.integrate.solve_ivp` method; ``max_step`` bounds the step in s.

    ``engine`` chooses who integrates an extreme trajectory:

    * ``"auto"`` (the default): the compiled engine (``kinoreach._core``) where it is
      built, supports the problem (constant torque limits, joint acceleration rows,
      a certified dynamics cache, state limits at most joint velocity limits) and
      ``method`` is ``"DOP853"``; the NumPy reference otherwise, and for the starts the
      compiled engine documents as outside its range (see
      :func:`kinoreach.flow.backward.integrate_backward`).
    * ``"native"``: the compiled engine, or an
      :class:`~kinoreach.errors.InvalidInputError` (``field="options.engine"``) where
      it is not built or does not support the problem.
    * ``"python"``: the NumPy reference (``scipy.integrate.solve_ivp`` with ``method``).
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    method: str = "DOP853"
    max_step: float = 0.05
    engine: str = "auto"

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "max_step"):  # the bounds of a problem file's solver.*
            hi = TOL_MAX if name != "max_step" else None
            object.__setattr__(self, name, as_scalar(getattr(self, name), f"options.{name}",
                                                     positive=True, max_abs=MAX_MAGNITUDE,
                                                     hi=hi))
        as_choice(self.method, "options.method", EXPLICIT_METHODS)
        as_choice(self.engine, "options.engine", ENGINE_CHOICES)
