"""The constraint set X = {C_l(s) ≤ ṡ ≤ C_u(s)} (eqs. (1)–(7), docs/paper_map.md, typos 1–2).

- :mod:`~kinoreach.xset.rows`: the affine rows of eq. (1) (torques, joint accelerations);
- :mod:`~kinoreach.xset.candidates`: D/A and the candidate ṡ² columns (eqs. (1)–(3)),
  their :class:`~kinoreach.xset.candidates.ColumnLayout` (the speeds of state-dependent
  limits by bisection in :mod:`~kinoreach.xset._bisect`);
- :mod:`~kinoreach.xset.closed_form`: how X is evaluated, a strategy chosen once per
  problem (:class:`ClosedForm` for constant torque limits with the dynamics cache,
  :class:`Numeric` otherwise);
- :mod:`~kinoreach.xset.table`: the :class:`BoundaryTable` on the scan grid;
- :mod:`~kinoreach.xset.kinks`: where the active candidate changes.
"""

from .candidates import AffineRows, BoundaryColumns, Candidates, ColumnLayout
from .closed_form import ClosedForm, ClosedFormRows, Numeric
from .kinks import find_kinks
from .table import BoundaryTable

__all__ = ["AffineRows", "BoundaryColumns", "BoundaryTable", "Candidates", "ClosedForm",
           "ClosedFormRows", "ColumnLayout", "Numeric", "find_kinks"]
