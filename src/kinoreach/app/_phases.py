"""What a command is doing, on stderr: a status line on a terminal, and with
``--verbose`` one line per finished phase with its time."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Phases:
    """The phases of a command and their times.

    :meth:`step` ends the phase running (recording its time in :attr:`times`) and
    starts the next. Without ``verbose`` the phase is shown as a status line, on a
    terminal only and not with ``quiet``; with ``verbose`` each finished phase is
    printed as ``kinoreach: <phase>  <seconds> s``, on any stream.
    """

    def __init__(self, quiet: bool, verbose: bool = False, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.verbose = verbose
        self.status = not quiet and not verbose and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.times: dict[str, float] = {}
        self._current: tuple[str, float] | None = None
        self._notes: list[str] = []

    def step(self, text: str) -> None:
        """End the running phase and start ``text``."""
        self._finish()
        self._current = (text, time.perf_counter())
        if self.status:
            self.stream.write(f"\r\033[K[kinoreach {time.perf_counter() - self.t0:6.2f} s] {text}")
            self.stream.flush()

    def note(self, text: str) -> None:
        """With ``verbose``, a detail of the running phase, on a line of its own after
        the phase's."""
        self._notes.append(text)

    def _finish(self) -> None:
        if self._current is None:
            return
        text, start = self._current
        self._current = None
        took = time.perf_counter() - start
        self.times[text] = self.times.get(text, 0.0) + took
        if self.verbose:
            self.stream.write(f"kinoreach: {text:<40} {took:8.3f} s\n"
                              + "".join(f"kinoreach:   ({n})\n" for n in self._notes))
            self.stream.flush()
        self._notes = []

    def done(self) -> None:
        """End the last phase (and clear the status line)."""
        self._finish()
        if self.status:
            self.stream.write("\r\033[K")
            self.stream.flush()
        if self.verbose:
            self.stream.write(f"kinoreach: {'total':<40} "
                              f"{time.perf_counter() - self.t0:8.3f} s\n")
            self.stream.flush()
