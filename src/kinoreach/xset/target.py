"""The target interval X_T of the reach-avoid problem (eq. (16))."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .._util.validation import MAX_MAGNITUDE, as_scalar
from ..errors import InfeasibleError, InvalidInputError

if TYPE_CHECKING:
    from .problem import Problem


@dataclass(frozen=True)
class Target:
    """The target interval X_T = {x1 = s, sd_min ≤ x2 ≤ sd_max} (eq. (16))."""

    s: float
    sd_min: float
    sd_max: float

    def __post_init__(self) -> None:
        s = as_scalar(self.s, "target.s")
        lo = as_scalar(self.sd_min, "target.sd_min", nonnegative=True, max_abs=MAX_MAGNITUDE)
        hi = as_scalar(self.sd_max, "target.sd_max", nonnegative=True, max_abs=MAX_MAGNITUDE)
        if not 0.0 < s <= 1.0:
            raise InvalidInputError(f"target.s: must be in (0, 1], got {s}", field="target.s")
        if lo > hi:
            raise InvalidInputError(f"target.sd_min: {lo} is greater than target.sd_max {hi}",
                                    field="target.sd_min")
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "sd_min", lo)
        object.__setattr__(self, "sd_max", hi)

    def check_inside(self, problem: Problem) -> None:
        """Raise :class:`InfeasibleError` unless X_T ⊂ X."""
        from .problem import Problem

        if not isinstance(problem, Problem):
            raise InvalidInputError(
                f"problem: expected a kinoreach.Problem, got {type(problem).__name__}",
                field="problem")
        c_l, c_u = problem.constraint_bounds([self.s])
        if self.sd_max > c_u[0] * (1 + 1e-12):
            raise InfeasibleError(
                f"target.sd_max: {self.sd_max} is above the velocity limit C_u({self.s}) = "
                f"{c_u[0]:.9g}; the target is outside X")
        if self.sd_min < c_l[0] * (1 - 1e-12):
            raise InfeasibleError(
                f"target.sd_min: {self.sd_min} is below the lower limit C_l({self.s}) = "
                f"{c_l[0]:.9g}; the target is outside X")
