"""The field an error names, for ``--json``'s ``"field"``: the exception's own, else
the dotted name its message starts with (``"trajectory.duration: ..."``), as every
kinoreach message does by convention."""

from __future__ import annotations

import re

#: a dotted field at the start of a message: ``target.sd_min``, ``limits[0]``,
#: ``limits.ee_speed.frame``; then ": "
_LEADING_FIELD = re.compile(
    r"([A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?(?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?)*): ")


#: infeasible problems whose message names no field, by how the message starts: the
#: problem file's section to change (an empty set: the target cannot be reached within
#: the limits; an empty X: the limits leave no speed on the path)
_INFEASIBLE = (("R_eps is empty", "target"), ("X is empty", "limits"))


def error_field(exc: BaseException) -> str | None:
    """The dotted field ``exc`` is about: its ``field`` attribute where it has one,
    else the field its message starts with, else for an infeasible problem the
    section to change (:data:`_INFEASIBLE`), else None (an error about no field:
    an interrupt, an internal error)."""
    field = getattr(exc, "field", None)
    if isinstance(field, str) and field:
        return field
    from ..errors import InfeasibleError, KinoreachError

    if not isinstance(exc, KinoreachError):
        return None
    message = str(exc)
    match = _LEADING_FIELD.match(message)
    if match:
        return match.group(1)
    if isinstance(exc, InfeasibleError):
        return next((f for start, f in _INFEASIBLE if message.startswith(start)), None)
    return None
