"""The path contract, :class:`Path`, and the straight joint-space line.

Every path is vectorised: ``q(s)``, ``dq(s)`` (= dq/ds) and ``ddq(s)`` (= d²q/ds²)
take an array ``s`` of shape ``(n,)`` and return shape ``(n, nv)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._util.validation import MAX_MAGNITUDE, N_SCAN_MAX, as_int, as_s_array, as_scalar, as_vector
from ...errors import AssumptionError, InvalidInputError
from ...tolerances import ASSUMPTION1_REFINE, ASSUMPTION1_XATOL

Array = NDArray[np.float64]

_PART_NAMES = ("_q", "_dq", "_ddq")


class Path(ABC):
    """A joint path q(s) on s ∈ [0, 1] (Section II of the paper).

    To write your own path, subclass it, set ``nv`` (the number of joints) and
    implement :meth:`evaluate`; override :meth:`breakpoints` if q(s) has points where
    it is less smooth. Everything else (``q``, ``dq``, ``ddq``, the Assumption 1 and
    position-limit checks) is derived from these::

        class Helix(kr.Path):
            nv = 2
            def evaluate(self, s):
                q = np.c_[np.cos(s), np.sin(s)]
                return q, np.c_[-np.sin(s), np.cos(s)], -q

    The path must be C² between breakpoints and evaluable slightly outside [0, 1]
    (the dynamics cache samples s ∈ [−0.01, 1.01]). Joint values of a continuous joint
    are angles. (A subclass may implement the three private methods ``_q``, ``_dq``
    and ``_ddq`` instead of :meth:`evaluate`: evaluate is then made from them.)
    """

    #: number of joints (columns of q)
    nv: int

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # a subclass that implements only _q, _dq, _ddq: evaluate from them
        legacy = all(getattr(cls, n) is not getattr(Path, n) for n in _PART_NAMES)
        if legacy and cls.evaluate is Path.evaluate:
            cls.evaluate = Path._evaluate_parts  # type: ignore[method-assign]

    @abstractmethod
    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        """``(q, dq/ds, d²q/ds²)`` at the points ``s``.

        Parameters
        ----------
        s
            1-D float array of shape ``(n,)`` (finite; may lie slightly outside
            [0, 1]).

        Returns
        -------
        tuple of three arrays
            Each of shape ``(n, nv)``.
        """

    def _evaluate_parts(self, s: Array) -> tuple[Array, Array, Array]:
        return self._q(s), self._dq(s), self._ddq(s)

    # the parts of evaluate; built-in paths override them where one part is cheaper
    def _q(self, s: Array) -> Array:
        return self.evaluate(s)[0]

    def _dq(self, s: Array) -> Array:
        return self.evaluate(s)[1]

    def _ddq(self, s: Array) -> Array:
        return self.evaluate(s)[2]

    def q(self, s: ArrayLike) -> Array:
        """Joint positions, shape ``(len(s), nv)``."""
        return self._q(as_s_array(s)[0])

    def dq(self, s: ArrayLike) -> Array:
        """First derivative dq/ds, shape ``(len(s), nv)``."""
        return self._dq(as_s_array(s)[0])

    def ddq(self, s: ArrayLike) -> Array:
        """Second derivative d²q/ds², shape ``(len(s), nv)``."""
        return self._ddq(as_s_array(s)[0])

    def breakpoints(self) -> Array:
        """Values of s in (0, 1) where q(s) is less smooth (spline knots, the
        breakpoints of a piecewise polynomial): known kinks of the path dynamics; the
        dynamics cache does not interpolate across them. None by default."""
        return np.empty(0)

    def check_assumption1(self, alpha0: float = 1e-6, samples: int = 2001) -> float:
        """Check Assumption 1, ‖q'(s)‖ ≥ α0 > 0, on [0, 1].

        The generic check samples ``samples`` points and refines the smallest grid
        minima with a bounded scalar minimisation, so a zero of q' between grid
        points is found; :class:`JointLine` and :class:`JointSpline` minimise
        ‖q'(s)‖ exactly instead.

        Returns
        -------
        float
            The smallest ‖q'(s)‖ found.

        Raises
        ------
        AssumptionError
            ‖q'(s)‖ < α0 somewhere; the message names ``path``, the ``s`` of the
            minimum and its value.
        """
        alpha0 = as_scalar(alpha0, "alpha0", nonnegative=True, max_abs=MAX_MAGNITUDE)
        samples = as_int(samples, "samples", 3, N_SCAN_MAX)
        s_min, norm_min = self._min_speed(samples)
        return _assumption1_result(self, alpha0, s_min, norm_min)

    def _min_speed(self, samples: int) -> tuple[float, float]:
        """``(s, ‖q'(s)‖)`` at the smallest ‖q'‖ on [0, 1]: a dense grid, then a
        bounded refinement around each of its few smallest local minima."""
        s = np.linspace(0.0, 1.0, samples)
        norms = np.linalg.norm(self._dq(s), axis=1)
        inner = (norms[1:-1] <= norms[:-2]) & (norms[1:-1] <= norms[2:])
        minima = np.concatenate([[0], np.flatnonzero(inner) + 1, [samples - 1]])
        best = minima[np.argsort(norms[minima], kind="stable")[:ASSUMPTION1_REFINE]]
        i = int(np.argmin(norms))
        s_best, n_best = float(s[i]), float(norms[i])

        def speed(x: float) -> float:
            return float(np.linalg.norm(self._dq(np.array([x]))[0]))

        from scipy.optimize import minimize_scalar  # here: scipy.optimize costs ~0.4 s of start-up

        for k in best:
            lo, hi = s[max(k - 1, 0)], s[min(k + 1, samples - 1)]
            res = minimize_scalar(speed, bounds=(lo, hi), method="bounded",
                                  options={"xatol": ASSUMPTION1_XATOL})
            if res.fun < n_best:
                s_best, n_best = float(res.x), float(res.fun)
        return s_best, n_best

    def check_position_limits(self, q_min: Array, q_max: Array, names: tuple[str, ...] = (),
                              samples: int = 2001) -> None:
        """Raise :class:`InvalidInputError` if q(s) leaves ``[q_min, q_max]``."""
        s = np.linspace(0.0, 1.0, samples)
        q = self._q(s)
        tol = 1e-9
        out = (q < q_min - tol) | (q > q_max + tol)
        if np.any(out):
            k, j = np.argwhere(out)[0]
            name = names[j] if j < len(names) else f"joint {j}"
            raise InvalidInputError(
                f"path: q(s) leaves the position limits of {name} at s = {s[k]:.6g}: "
                f"q = {q[k, j]:.6g} not in [{q_min[j]:.6g}, {q_max[j]:.6g}]", field="path"
            )


def _assumption1_result(path: Path, alpha0: float, s_min: float, norm_min: float) -> float:
    """``norm_min`` if it is at least ``alpha0``; else raise :class:`AssumptionError`."""
    if not norm_min >= alpha0:
        raise AssumptionError(
            f"path: Assumption 1 fails for {type(path).__name__}, ||dq/ds|| = {norm_min:.3g} "
            f"< alpha0 = {alpha0:g} at s = {s_min:.7g} (the path stops in joint space there)",
            field="path")
    return float(norm_min)


class JointLine(Path):
    """The straight joint-space line q(s) = q_start + s (q_end − q_start)."""

    def __init__(self, q_start: ArrayLike, q_end: ArrayLike) -> None:
        self.q_start = as_vector(q_start, "path.start")
        self.q_end = as_vector(q_end, "path.end", self.q_start.shape[0])
        self.nv = self.q_start.shape[0]
        self._delta = self.q_end - self.q_start

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        return self._q(s), self._dq(s), self._ddq(s)

    def _q(self, s: Array) -> Array:
        return self.q_start + s[:, None] * self._delta

    def _dq(self, s: Array) -> Array:
        return np.broadcast_to(self._delta, (s.shape[0], self.nv)).copy()

    def _ddq(self, s: Array) -> Array:
        return np.zeros((s.shape[0], self.nv))

    def _min_speed(self, samples: int) -> tuple[float, float]:
        return 0.0, float(np.linalg.norm(self._delta))  # q' is constant

