"""Registry write throughput: several processes flushing metric rows at once, as workers' sinks do.

Each writer flushes the way a worker's sink does (one `add_metrics` of `rows` rows, then one
`update_progress`: two commits a flush) into one fresh registry, all writers at once. That is the
figure the registry's durability setting (`PRAGMA synchronous`, see igx/runs/db.py) costs: every
commit waits for its fsync. `python -m igx.bench.registry_load --writes-only` runs it alone.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

METRIC_KEYS = 8
WRITERS, FLUSHES, ROWS_PER_FLUSH = 4, 200, 64  # 64 rows: 8 updates of 8 keys, a 2 s flush of a fast run


def write_flushes(url: str, run_id: str, flushes: int, rows: int, start, results) -> None:
    """One writer process: `flushes` sink flushes, each timed; the timings go to `results`."""
    from igx.runs.registry import Registry

    keys = [f"loss/term{k}" for k in range(METRIC_KEYS)]
    updates = max(1, rows // METRIC_KEYS)  # rows are METRIC_KEYS keys per update
    with Registry(url) as registry:
        start.wait()  # every writer is connected: they begin together
        seconds = []
        for flush in range(flushes):
            batch = [(keys[r % METRIC_KEYS], 128 * (flush * updates + r // METRIC_KEYS + 1), float(r))
                     for r in range(rows)]
            began = time.monotonic()
            registry.add_metrics(run_id, batch)
            registry.update_progress(run_id, frames=128 * (flush + 1) * updates)
            seconds.append(time.monotonic() - began)
    results.put(seconds)


def write_throughput(folder: Path, writers: int, flushes: int, rows: int) -> dict:
    """`writers` processes flushing at once into a fresh registry under `folder`: rows and commits
    per second over the whole burst, and each flush's latency (median, 99th percentile)."""
    import multiprocessing

    from igx.runs.registry import Registry

    folder.mkdir(parents=True, exist_ok=True)
    for suffix in ("", "-wal", "-shm"):
        Path(f"{folder / 'registry.db'}{suffix}").unlink(missing_ok=True)
    url = f"sqlite:///{folder / 'registry.db'}"
    with Registry(url) as registry:
        run_ids = [run.id for run in enqueue_writers(registry, writers)]
    context = multiprocessing.get_context("spawn")  # fresh interpreters, like workers
    start, results = context.Barrier(writers + 1), context.Queue()
    processes = [context.Process(target=write_flushes, args=(url, run_id, flushes, rows, start, results))
                 for run_id in run_ids]
    for process in processes:
        process.start()
    start.wait()
    began = time.monotonic()
    latencies = sorted(s for _ in processes for s in results.get())
    elapsed = time.monotonic() - began
    for process in processes:
        process.join()
    return {"writers": writers, "flushes_per_writer": flushes, "rows_per_flush": rows,
            "seconds": elapsed, "rows_per_second": writers * flushes * rows / elapsed,
            "commits_per_second": 2 * writers * flushes / elapsed,
            "flush_median_ms": 1000 * statistics.median(latencies),
            "flush_p99_ms": 1000 * latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]}


def enqueue_writers(registry, writers: int) -> list:
    from igx.agents.config import resolve
    from igx.runs.records import NewRun

    resolved = resolve("ppo", "example_1", "graph", {"frames": 65536})
    return registry.add_runs([NewRun(resolved.group, "ppo", "example_1", seed, 65536, {**resolved.config, "seed": seed})
                              for seed in range(writers)])
