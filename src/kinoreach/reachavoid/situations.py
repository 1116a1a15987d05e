"""The six situations of Fig. 2: where the leftmost points x_a = Q(T_l*) and
x_d = Q(T_u*) of the two extreme trajectories from the target lie (Algorithm 1,
lines 7-21; docs/paper_map.md, "Situations of Fig. 2")."""

from __future__ import annotations

from enum import Enum
from typing import Literal

BoundaryLabel = Literal["lower", "upper", "start"]


def boundary_label(end: str) -> BoundaryLabel:
    """Where a trajectory's left end lies: ``"upper"`` (V^u), ``"lower"`` (V^l) or
    ``"start"`` (s = 0, or the s_stop it was asked to stop at)."""
    return "start" if end in ("start", "stop") else end  # type: ignore[return-value]



class Situation(Enum):
    """The six situations of Fig. 2: where x_a = Q(T_l*) and x_d = Q(T_u*) lie.

    Each member has ``number`` (1-6), ``panel`` (a-f), ``x_a`` and ``x_d`` (``"lower"``:
    on V^l, ``"upper"``: on V^u, ``"start"``: the trajectory reaches s = 0),
    ``extended`` (the boundaries Algorithm 2 extends), ``lines`` (of Algorithm 1),
    ``description`` (short, used in :attr:`label`) and ``paper`` (what the paper says
    about it).
    """

    BOTH_ON_LOWER = (
        1, "a", "lower", "lower", ("lower",), "7-9",
        "x_a and x_d on V^l; Z_l extended along V^l",
        ("Line 7: x_d, x_a are in V^l. The upper boundary requires no extension, "
         "Z_u = T_u*; the lower bound is extended to obtain Z_l."))
    BOTH_ON_UPPER = (
        2, "b", "upper", "upper", ("upper",), "10-12",
        "x_a and x_d on V^u; Z_u extended along V^u",
        ("Line 10: x_d, x_a are in V^u. The lower bound is complete, Z_l = T_l*; "
         "the upper bound is extended to obtain Z_u."))
    LOWER_ONLY = (
        3, "c", "lower", "start", ("lower",), "13-15, 21",
        "x_a on V^l, T_u* reaches s = 0; Z_l extended along V^l, Z_u = T_u*",
        ("Lines 13-21 (T_u*, T_l* do not meet the same boundary, Fig. 2c-2f): x_a in V^l "
         "(line 14), so Z_l = T_l* ∪ extend(V^l, [0, (x_a)_1], 1, ε); x_d not in V^u, so "
         "Z_u = T_u* (line 21)."))
    UPPER_ONLY = (
        4, "d", "start", "upper", ("upper",), "13, 17-19",
        "T_l* reaches s = 0, x_d on V^u; Z_u extended along V^u, Z_l = T_l*",
        ("Lines 13-21 (Fig. 2c-2f): x_a not in V^l, so Z_l = T_l* (line 17); x_d in V^u "
         "(line 18), so Z_u = T_u* ∪ extend(V^u, [0, (x_d)_1], 0, ε)."))
    NEITHER = (
        5, "e", "start", "start", (), "13, 17, 21",
        "T_l* and T_u* reach s = 0; Z_l = T_l*, Z_u = T_u*",
        ("Lines 13-21 (Fig. 2c-2f): x_a not in V^l and x_d not in V^u, so Z_l = T_l* "
         "(line 17) and Z_u = T_u* (line 21)."))
    BOTH_EXTENDED = (
        6, "f", "lower", "upper", ("lower", "upper"), "13-15, 18-19",
        "x_a on V^l, x_d on V^u; both boundaries extended",
        ("Lines 13-21 (Fig. 2c-2f): x_a in V^l and x_d in V^u, so both bounds are "
         "extended (lines 15 and 19); Section VI: 'Situation 6 is triggered ... as shown "
         "in Figure 2f', the paper's UR5 experiment."))

    def __init__(self, number: int, panel: str, x_a: BoundaryLabel, x_d: BoundaryLabel,
                 extended: tuple[str, ...], lines: str, description: str, paper: str) -> None:
        self.number = number
        self.panel = panel
        self.x_a = x_a
        self.x_d = x_d
        self.extended = extended
        self.lines = lines
        self.description = description
        self.paper = paper

    @property
    def label(self) -> str:
        """``"<number> (Fig. 2<panel>): <description>"``, e.g. the result's ``situation``."""
        return f"{self.number} (Fig. 2{self.panel}): {self.description}"

    @classmethod
    def of(cls, x_a: BoundaryLabel, x_d: BoundaryLabel) -> Situation | None:
        """The situation with x_a and x_d on these boundaries; None for the three pairs
        Lemmas 3-4 rule out (x_a on V^u with x_d not on V^u, or x_d on V^l with x_a not
        on V^l: the extreme trajectories would cross)."""
        for member in cls:
            if (member.x_a, member.x_d) == (x_a, x_d):
                return member
        return None


#: (x_a, x_d) boundary labels -> the situation's label, for the pairs that occur
SITUATIONS: dict[tuple[str, str], str] = {(m.x_a, m.x_d): m.label for m in Situation}
