"""How the C library's allocator keeps freed memory: the one setting a command and a
batch's job process use."""

from __future__ import annotations

#: mallopt's parameter numbers (glibc's malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_freed_memory() -> None:
    """Have glibc's malloc keep freed blocks for reuse: by default it returns every
    block of more than 128 KB to the system when it is freed, and a solve allocates and
    frees arrays of a few MB many times, each then page-faulted in afresh (system time
    that grows with the solve). Dask's worker processes set ``MALLOC_TRIM_THRESHOLD_``
    lower still (64 KB), which makes a set computed there about 1.6x slower; a call
    to ``mallopt`` overrides that setting. Nothing where the C library has no
    ``mallopt``."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):
        return
    mallopt(_M_MMAP_THRESHOLD, 64 << 20)
    mallopt(_M_TRIM_THRESHOLD, 256 << 20)
