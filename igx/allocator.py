"""glibc's allocator, set for a training process: freed blocks stay in the heap for reuse.

Every minibatch step allocates and frees the same few-MB tensors (a stacked layer's bf16 casts,
its gradients, activations). By default glibc serves blocks over its mmap threshold from fresh
mappings and hands the heap's free top back to the kernel past its trim threshold, so such a
block is page-faulted in again on every step. Raising both keeps them for reuse, which matters
most to bf16 updates (`igx bench` measures training with the setting, as workers run).
Arithmetic is untouched: where memory comes from changes no result.
tests/runs/test_allocator.py checks that a freed 4 MB block comes back from the heap once set.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # mallopt parameters (glibc malloc.h)
MMAP_THRESHOLD = 32 * 1024 * 1024  # glibc's ceiling for it on 64-bit
TRIM_THRESHOLD = 1024 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Apply the settings above; False where the C library is not glibc (nothing is changed)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
