"""Process-level settings for fast CPU tensor work, applied by mammrl's command-line tools.

PyTorch's CPU allocator gets its memory from glibc ``malloc``. With glibc's defaults, large
temporaries are handed back to the kernel on free and faulted in again on the next
allocation, and that page-fault churn slows a loop of eager batched ops (``python -m
mammrl.bench collision`` with and without ``MAMMRL_MALLOC_TUNING=0`` shows by how much).
Raising the mmap and trim thresholds keeps freed memory in the process, which is what
jemalloc/tcmalloc do and what PyTorch's CPU performance guides recommend preloading. Set
``MAMMRL_MALLOC_TUNING=0`` to leave malloc alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

__all__ = ["tune_malloc"]

_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_applied: bool | None = None


def tune_malloc(mmap_threshold: int = 1 << 30, top_pad: int = 256 << 20) -> bool:
    """Keep freed heap memory in the process (glibc only). Returns whether it was applied."""
    global _applied
    if _applied is not None:
        return _applied
    _applied = False
    if os.environ.get("MAMMRL_MALLOC_TUNING", "1") == "0" or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, min(mmap_threshold, 2**31 - 1)) == 1
    ok &= mallopt(_M_TRIM_THRESHOLD, min(2 * mmap_threshold, 2**31 - 1)) == 1
    ok &= mallopt(_M_TOP_PAD, top_pad) == 1
    _applied = bool(ok)
    return _applied
