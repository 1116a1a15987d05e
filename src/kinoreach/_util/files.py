"""Writing files atomically and the indented JSON text of a document: the helpers
every layer that writes files uses (:mod:`kinoreach.motion.joint_trajectory` for its ROS exports,
:mod:`kinoreach.io.outputs` for a run's outputs)."""

from __future__ import annotations

import json
import math
import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from json.encoder import encode_basestring_ascii
from pathlib import Path as FsPath
from typing import Any

from ..errors import InvalidInputError


def atomic_write(path: str | FsPath, data: bytes | str) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder,
    fsync, then a rename over ``path``, so a reader never sees half a file. A ``str``
    is written as UTF-8; the file gets the usual mode (0666 less the umask)."""
    tmp = write_temp(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        discard_temp(tmp)
        raise


def write_temp(path: str | FsPath, data: bytes | str) -> str:
    """The first half of :func:`atomic_write`: ``data`` in a new temporary file beside
    ``path``, fsynced; returns its name (``os.replace`` it over ``path`` to finish, or
    :func:`discard_temp` it). Nothing is left behind when this raises."""
    path = FsPath(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0o022)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        discard_temp(tmp)
        raise
    return tmp


def discard_temp(tmp: str) -> None:
    """Remove a temporary file of :func:`write_temp` (gone already: nothing)."""
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def os_error_text(exc: OSError) -> str:
    """The reason of an OS error in words ("No space left on device"): its
    ``strerror``, else the message of its error number, else its text."""
    if exc.strerror:
        return exc.strerror
    code = exc.errno
    if code is None and exc.args and type(exc.args[0]) is int:
        code = exc.args[0]
    return os.strerror(code) if code is not None else (str(exc) or type(exc).__name__)


@contextmanager
def out_errors(path: str | FsPath, field: str = "out") -> Iterator[None]:
    """An OS error while creating, reading or writing ``path`` (a full disk, a
    read-only file system, a parent that is a file) as the one-line input error
    naming ``field`` and the path."""
    try:
        yield
    except OSError as exc:
        raise InvalidInputError(f"{field}: cannot write {str(path)!r}: {os_error_text(exc)}",
                                field=field) from exc


@contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold back Ctrl-C (SIGINT) for the block: a file set renamed into place is then
    renamed whole, and the interrupt is handled as it would have been (Python's
    handler raises KeyboardInterrupt) when the block ends. Only the main thread can
    handle signals; elsewhere the block runs as is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught and callable(previous):  # the handler that was held back, now
        previous(signal.SIGINT, None)
    elif caught and previous == signal.SIG_DFL:
        raise KeyboardInterrupt


class _NotPlain(Exception):
    """A value :func:`json_text` leaves to :func:`json.dumps`."""


#: containers nested deeper than this go to json.dumps (which also finds cycles)
_JSON_DEPTH = 200


def json_text(obj: Any) -> str:
    """``json.dumps(obj, indent=1)``, the same text: written here directly for
    documents of dicts with ``str`` keys, lists, tuples, ``str``, ``int``, ``float``,
    ``bool`` and ``None`` (exact types), where lists of numbers are joined in one go
    (the standard library's indented encoder is pure Python, slow on a
    JointTrajectory of thousands of points), else by :func:`json.dumps` itself."""
    parts: list[str] = []
    try:
        _json_into(obj, "\n", parts, 0)
    except _NotPlain:
        return json.dumps(obj, indent=1)
    return "".join(parts)


def _json_number(x: float) -> str:
    """json's text of a float: its repr, or NaN / Infinity / -Infinity."""
    if x != x:
        return "NaN"
    if x in (math.inf, -math.inf):
        return "Infinity" if x > 0 else "-Infinity"
    return float.__repr__(x)


def _json_into(x: Any, nl: str, out: list[str], depth: int) -> None:
    """Append the text of ``x`` at the indentation ``nl`` ("\\n" and one space per
    level), as json.dumps(indent=1) writes it."""
    t = type(x)
    if t is str:
        out.append(encode_basestring_ascii(x))
    elif t is float:
        out.append(_json_number(x))
    elif t is int:
        out.append(int.__repr__(x))
    elif x is None:
        out.append("null")
    elif t is bool:
        out.append("true" if x else "false")
    elif depth > _JSON_DEPTH:
        raise _NotPlain
    elif t is dict:
        _json_object_into(x, nl, out, depth)
    elif t is list or t is tuple:
        _json_array_into(x, nl, out, depth)
    else:
        raise _NotPlain


def _json_object_into(x: dict[Any, Any], nl: str, out: list[str], depth: int) -> None:
    if not x:
        out.append("{}")
        return
    inner = nl + " "
    lead = "{" + inner
    for key, value in x.items():
        if type(key) is not str:
            raise _NotPlain
        out.append(lead + encode_basestring_ascii(key) + ": ")
        _json_into(value, inner, out, depth + 1)
        lead = "," + inner
    out.append(nl + "}")


def _json_array_into(x: list[Any] | tuple[Any, ...], nl: str, out: list[str],
                     depth: int) -> None:
    if not x:
        out.append("[]")
        return
    inner = nl + " "
    kinds = set(map(type, x))
    if kinds <= {float, int}:  # repr is json's text of a finite float and an int
        text = ("," + inner).join(map(repr, x))
        if "n" in text:  # nan or inf
            text = ("," + inner).join(_json_number(v) if type(v) is float else repr(v)
                                      for v in x)
        out.append("[" + inner + text + nl + "]")
        return
    lead = "[" + inner
    for value in x:
        out.append(lead)
        _json_into(value, inner, out, depth + 1)
        lead = "," + inner
    out.append(nl + "]")
