"""The one rule for ``--out`` in every command (``demo``, ``solve``, ``batch``)."""

from __future__ import annotations

from ..errors import InvalidInputError

#: what each command's ``--out`` help says of an empty path
EMPTY_OUT_HELP = "an empty path is refused"


def check_out_argument(out: str | None) -> None:
    """Refuse an empty ``--out`` (``--out ''``, or a shell variable that was not set):
    it names no folder, and reading it as the current folder would scatter a run's
    files there.

    Raises
    ------
    InvalidInputError
        ``out`` is empty or only blanks (field ``out``).
    """
    if out is not None and not out.strip():
        raise InvalidInputError(f"out: empty path {out!r}; give an output folder", field="out")
