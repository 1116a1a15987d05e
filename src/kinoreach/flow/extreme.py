"""An extreme trajectory T_b(x0, λ) of the backward system (12)–(14), as a result."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # scipy.integrate is imported where it is used (start-up time)
    from scipy.integrate import OdeSolution

Array = NDArray[np.float64]
EndReason = Literal["upper", "lower", "start", "stop"]


@dataclass(frozen=True)
class ExtremeTrajectory:
    """A backward extreme trajectory T_b(x0, λ) (14), from s_start down to s_end.

    ``end`` says where it stopped: ``"upper"`` (hit V^u at its left end),
    ``"lower"`` (hit V^l), ``"start"`` (reached s = 0) or ``"stop"`` (reached the
    requested s_stop > 0).
    """

    lam: float
    s_start: float
    s_end: float
    sd_start: float
    sd_end: float
    end: EndReason
    solution: OdeSolution = field(repr=False)
    s_steps: Array = field(repr=False)

    @property
    def s_lo(self) -> float:
        return self.s_end

    @property
    def s_hi(self) -> float:
        return self.s_start

    def sd(self, s: Array) -> Array:
        """ṡ along the trajectory at ``s`` in [s_end, s_start]."""
        y = np.atleast_2d(self.solution(np.asarray(s, dtype=float)))[0]
        return np.sqrt(np.maximum(y, 0.0))

    def knots(self, per_step: int = 4) -> Array:
        """Integrator steps refined ``per_step`` times: points to tabulate at."""
        st = np.sort(self.s_steps)
        if st.size < 2:
            return st
        frac = np.linspace(0.0, 1.0, per_step + 1)[:-1]
        pts = (st[:-1, None] + np.diff(st)[:, None] * frac[None, :]).ravel()
        return np.append(pts, st[-1])
