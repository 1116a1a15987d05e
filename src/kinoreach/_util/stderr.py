"""Capture what C/C++ code prints on file descriptor 2 (urdfdom's parse errors).

Python's ``sys.stderr`` redirection does not see text that native libraries write
straight to fd 2; :class:`CapturedStderr` points fd 2 at a temporary file for the
duration of a ``with`` block, restores it, and keeps the text in ``.text`` so the
caller can fold it into one error message.
"""

from __future__ import annotations

import os
import sys
import tempfile
from types import TracebackType

#: most bytes of captured text kept (a runaway native logger cannot fill the memory)
MAX_CAPTURED_BYTES = 64 * 1024


class CapturedStderr:
    """Context manager: fd 2 goes to a temporary file inside the block.

    Examples
    --------
    >>> cap = CapturedStderr()
    >>> with cap:
    ...     _ = os.write(2, b"native text\\n")
    >>> cap.text
    'native text\\n'
    """

    def __init__(self) -> None:
        self.text = ""
        self._saved: int | None = None
        self._tmp: tempfile._TemporaryFileWrapper[bytes] | None = None

    def __enter__(self) -> CapturedStderr:
        sys.stderr.flush()
        try:
            self._saved = os.dup(2)
        except OSError:  # no file descriptor 2 (a detached process): nothing to capture
            return self
        self._tmp = tempfile.TemporaryFile()  # type: ignore[assignment]
        os.dup2(self._tmp.fileno(), 2)  # type: ignore[union-attr]
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._saved is None or self._tmp is None:
            return
        try:
            sys.stderr.flush()
        finally:
            os.dup2(self._saved, 2)
            os.close(self._saved)
            self._saved = None
        self._tmp.seek(0)
        self.text = self._tmp.read(MAX_CAPTURED_BYTES).decode("utf-8", "replace")
        self._tmp.close()
        self._tmp = None
