"""What this CPU offers the trainer (no torch here): bf16 matrix units for `--precision bf16`."""

from __future__ import annotations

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


def bf16_units() -> list[str]:
    """The bf16 matrix instructions this CPU has ([] where none: bf16 would be emulated, slowly)."""
    flags = cpu_flags()
    return [flag for flag in BF16_FLAGS if flag in flags]
