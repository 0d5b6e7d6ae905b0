"""The workers' allocator setting: blocks of a few MB come from the heap, not fresh mappings.

Checked in a fresh interpreter, whose heap holds nothing freed yet: there glibc maps a 4 MB block
by default, and serves it from the heap once `keep_freed_memory` has run.
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys

import pytest

PROBE = """
import ctypes, json
from igx.allocator import keep_freed_memory

class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                "fsmblks", "uordblks", "fordblks", "keepcost")]

libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = MallInfo2
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]

def mapped_by(size):
    before = libc.mallinfo2().hblkhd
    block = libc.malloc(size)
    grown = libc.mallinfo2().hblkhd - before
    libc.free(block)
    return grown

default = mapped_by(4 << 20)
applied = keep_freed_memory()
print(json.dumps({"default": default, "applied": applied, "after": mapped_by(4 << 20)}))
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt and mallinfo2 are glibc's")
def test_a_4_mb_block_comes_from_the_heap_once_set():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout
    probe = json.loads(out)
    assert probe["default"] >= 4 << 20  # glibc's default: a fresh mapping for the block
    assert probe["applied"] is True
    assert probe["after"] == 0  # now from the heap, reused across steps
