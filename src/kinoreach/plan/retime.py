"""Retime a path in one call: R_ε(X_T), then its fastest trajectory.

:func:`time_optimal` sits above :mod:`kinoreach.reachavoid` (it builds the set), while
the trajectories themselves (:mod:`kinoreach.motion.trajectory`) sit below it, so that the
set's methods :meth:`~kinoreach.ReachAvoidSet.fastest` and
:meth:`~kinoreach.ReachAvoidSet.trajectory` can use them.
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from ..flow.options import IntegrationOptions
from ..motion.trajectory import PathTrajectory, fastest
from ..reachavoid import reach_avoid_set
from ..xset.problem import Problem
from ..xset.target import Target

__all__ = ["REST_TO_REST", "time_optimal"]

#: the default target of :func:`time_optimal`: stop exactly at the end of the path
REST_TO_REST = Target(1.0, 0.0, 0.0)


def time_optimal(problem: Problem, x0: ArrayLike = (0.0, 0.0),
                 target: Target = REST_TO_REST, eps: float = 1e-4, *,
                 options: IntegrationOptions | None = None) -> PathTrajectory:
    """Retime a path in one call: R_ε(X_T) with :func:`~kinoreach.reach_avoid_set`,
    then :func:`~kinoreach.motion.trajectory.fastest` from ``x0`` (rest to rest by default).

    ``eps`` is the ε of Algorithm 2: the fastest trajectory dips by up to ε below
    V^u at each switch point of Z_u, so a small ε gives a duration close to the
    time-optimal one of the path.
    """
    ras = reach_avoid_set(problem, target, eps=eps, options=options)
    return fastest(ras, x0, options=options)
