"""What this CPU offers the trainer (no torch here): bf16 matrix units for `--precision bf16`, and the
instruction-set caps `igx bench --isa` measures under."""

from __future__ import annotations

import os
import platform

BF16_FLAGS = ("amx_bf16", "avx512_bf16")  # AMX tiles (Sapphire Rapids on), AVX-512 BF16 (Cooper Lake on)


def cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def usable_cores() -> list[int]:
    """The cores this process may run on (its affinity; all of them where the OS has none)."""
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def vector_units() -> list[str]:
    """The vector instruction sets of this CPU that torch's kernels dispatch on (widest last)."""
    flags = cpu_flags()
    return [name for name, flag in (("AVX2", "avx2"), ("AVX-512", "avx512f")) if flag in flags]


def bf16_units() -> list[str]:
    """The bf16 matrix instructions this CPU has ([] where none: bf16 would be emulated, slowly)."""
    flags = cpu_flags()
    return [flag for flag in BF16_FLAGS if flag in flags]


# `igx bench --isa avx2` measures on an AVX-512 machine what a CPU with AVX2 only would run: each of
# torch's three kernel libraries reads one variable when it loads and dispatches no higher (ATen's
# own kernels; MKL's BLAS, the matrix products; oneDNN, the convolutions and every bf16 product).
# Caches, clocks and memory stay this machine's: it isolates the instruction set, nothing else.
ISA_CAPS: dict[str, dict[str, str]] = {
    "native": {},
    "avx2": {"ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2"},
}
