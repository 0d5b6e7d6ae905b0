"""``python -m igx.bench.child TASK_JSON``: one measurement in a fresh process, as a worker runs.

The process pins itself to the task's core and uses one torch thread (igx's measurements flush
denormals and keep freed memory, as igx's workers do) (the parent also sets
OMP_NUM_THREADS=1 and MKL_NUM_THREADS=1 before it starts, which must happen before torch loads).
It prints one JSON line on stdout: the measurement's result plus its process facts (peak RSS,
core, threads, wall time). Anything libraries print goes to stderr, so that line stays clean.
"""

from __future__ import annotations

import json
import os
import sys
import time


def pin_to_core(core: int | None) -> list[int]:
    if core is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []


def main(argv: list[str] | None = None) -> int:
    task = json.loads((argv if argv is not None else sys.argv[1:])[0])
    start = time.perf_counter()
    cores = pin_to_core(task.get("core"))
    import torch

    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    # igx's measurements run as its workers run, denormals flushed and the allocator set
    # (igx/runs/worker.py); SB3's run as SB3 runs by default
    flush = not task["kind"].startswith("sb3")
    torch.set_flush_denormal(flush)
    from igx.allocator import keep_freed_memory

    allocator_kept = keep_freed_memory() if flush else False
    from igx.bench.measure import MEASUREMENTS
    from igx.bench.timing import peak_rss_mb

    result_stream, sys.stdout = sys.stdout, sys.stderr
    result = MEASUREMENTS[task["kind"]](**task["params"])
    result["process"] = {
        "peak_rss_mb": peak_rss_mb(),
        "cores": cores,
        "torch_threads": torch.get_num_threads(),
        "torch_interop_threads": torch.get_num_interop_threads(),
        "flush_denormal": flush,
        # the kernels ATen dispatched to: the proof that a capped instruction set (--isa) took hold
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "allocator_keeps_freed_memory": allocator_kept,
        "wall_s": time.perf_counter() - start,
    }
    result_stream.write(json.dumps(result) + "\n")
    result_stream.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
