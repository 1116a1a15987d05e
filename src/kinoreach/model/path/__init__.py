"""Geometric paths q(s), s ∈ [0, 1], with exact first and second derivatives.

Every path is vectorised: ``q(s)``, ``dq(s)`` (= dq/ds) and ``ddq(s)`` (= d²q/ds²)
take an array ``s`` of shape ``(n,)`` and return shape ``(n, nv)``.

- :mod:`~kinoreach.model.path.base`: the contract :class:`Path` (Assumption 1 and
  the position-limit check) and :class:`JointLine`;
- :mod:`~kinoreach.model.path.spline`: :class:`JointSpline` through a planner's
  waypoints (:meth:`JointSpline.from_csv` / :meth:`JointSpline.from_array`; the file
  readers are in ``_waypoints``);
- :mod:`~kinoreach.model.path.arc`: :class:`PlanarArc` of the planar 2R arm;
- :mod:`~kinoreach.model.path.adapters`: :func:`path_from` (a SciPy spline, a toppra
  path, or three callables on a domain [a, b], mapped to s ∈ [0, 1]) and
  :class:`MappedPath`;
- :mod:`~kinoreach.model.path.arclength`: :class:`ArcLengthPath`, a path (or part of
  one) by its joint-space arc length, regular where the path comes to rest;
- :mod:`~kinoreach.model.path.stops`: :func:`find_stops` (where ‖q'‖ vanishes, and
  how) and :func:`rest_pieces` (the paths that retime a path which stops).
"""

from .adapters import MappedPath, path_from
from .arc import PlanarArc
from .arclength import ArcLengthPath
from .base import JointLine, Path
from .spline import KNOT_RULES, MAX_WAYPOINTS, JointSpline
from .stops import Stop, find_stops, rest_pieces

__all__ = ["KNOT_RULES", "MAX_WAYPOINTS", "ArcLengthPath", "JointLine", "JointSpline",
           "MappedPath", "Path", "PlanarArc", "Stop", "find_stops", "path_from", "rest_pieces"]
