"""One batch at a time in a results folder.

Two batches writing one folder would each rewrite ``manifest.json`` from what they
know, so one run's finished jobs would be listed as pending by the other, or not
listed at all. :class:`FolderLock` holds an exclusive ``flock`` on
``OUT/.kinoreach-batch.lock`` while a batch runs; the file also says who holds it
(pid, host, start time), which is what a second batch reports when it refuses. The
kernel drops the lock of a process that dies, however it dies, so the file a
crashed or killed batch leaves behind is taken over by the next one; where the file
system has no ``flock``, a lock file naming a process of this host that no longer
runs is taken over.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import time
from pathlib import Path as FsPath
from types import TracebackType
from typing import Any

from ..._util.files import out_errors
from ...errors import InvalidInputError

try:
    import fcntl
except ImportError:  # not POSIX: the lock file's pid decides
    fcntl = None  # type: ignore[assignment]

LOCK_FILE = ".kinoreach-batch.lock"

#: errors of flock meaning "this file system cannot lock", not "somebody holds it"
_NO_FLOCK = (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS)


def _holder_text(info: dict[str, Any] | None) -> str:
    if not info:
        return "holder unknown: its lock file is being written"
    return (f"pid {info.get('pid')} on host {info.get('host')}, started "
            f"{info.get('started')}")


def _pid_running(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: it runs
        return True
    return True


class FolderLock:
    """The exclusive lock of a batch folder (a context manager).

    Raises
    ------
    InvalidInputError
        (On entry, field ``out``) another batch holds the folder, naming it; or the
        lock file cannot be written.
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = FsPath(folder)
        self.path = self.folder / LOCK_FILE
        self._fd: int | None = None
        self.info = {"pid": os.getpid(), "host": socket.gethostname(),
                     "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}

    def __enter__(self) -> FolderLock:
        with out_errors(self.path):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            self._take(fd)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:  # an empty lock file is a free one, whatever the file system
            os.ftruncate(fd, 0)
        except OSError:
            pass
        finally:
            os.close(fd)  # releases the flock

    def _take(self, fd: int) -> None:
        flocked = False
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                flocked = True
            except BlockingIOError:
                self._refuse(self._read(fd))
            except OSError as exc:
                if exc.errno not in _NO_FLOCK:
                    raise InvalidInputError(f"out: cannot lock {str(self.path)!r}: {exc}",
                                            field="out") from exc
        if not flocked:  # no flock here: a live process of this host named in it holds it
            info = self._read(fd)
            if info and info.get("pid") != os.getpid() and (
                    info.get("host") != self.info["host"] or _pid_running(info.get("pid"))):
                self._refuse(info)
        with out_errors(self.path):
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(self.info).encode("utf-8"), 0)
            os.fsync(fd)

    def _read(self, fd: int) -> dict[str, Any] | None:
        try:
            raw = os.pread(fd, 4096, 0)
            info = json.loads(raw.decode("utf-8")) if raw.strip() else None
        except (OSError, ValueError):
            return None
        return info if isinstance(info, dict) else None

    def _refuse(self, info: dict[str, Any] | None) -> None:
        raise InvalidInputError(
            f"out: {str(self.folder)!r} is in use by another kinoreach batch "
            f"({_holder_text(info)}); wait for it to finish or choose another --out folder",
            field="out")
