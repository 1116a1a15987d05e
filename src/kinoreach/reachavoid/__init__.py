"""The reach-avoid set R_ε(X_T): Algorithm 1, Algorithm 2 (extend) and condition (21).

Modules, in the order they build on each other:

* :mod:`.condition` - condition (21) through S(x), and the I_in / I_out intervals of
  Definition 5 (:func:`condition_s`, :func:`classify_boundary`);
* :mod:`.algorithm2` - Algorithm 2 (:func:`extend`) and the pieces of a boundary;
* :mod:`.set` - :class:`ReachAvoidSet`, the result (line 22 of Algorithm 1);
* :mod:`.algorithm1` - Algorithm 1 (:func:`reach_avoid_set`) and the six situations of
  Fig. 2 (:class:`Situation`).

docs/paper_map.md maps each equation and algorithm line to its function and lists
where kinoreach reads the paper differently from its text.
"""

from ..flow.pieces import BoundaryStretch, Piece, eval_pieces
from .algorithm1 import extend_boundaries, reach_avoid_set
from .algorithm2 import Sweep, extend, unextended
from .condition import BoundaryInterval, classify_boundary, condition_s
from .set import ReachAvoidSet
from .situations import SITUATIONS, BoundaryLabel, Situation, boundary_label

__all__ = [
    "SITUATIONS", "BoundaryInterval", "BoundaryLabel", "BoundaryStretch", "Piece",
    "ReachAvoidSet", "Situation", "Sweep", "boundary_label", "classify_boundary",
    "condition_s", "eval_pieces", "extend", "extend_boundaries", "reach_avoid_set",
    "unextended",
]
