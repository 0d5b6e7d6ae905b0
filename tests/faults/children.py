"""Entry points of the processes the fault tests start (spawned: importable by name)."""

from __future__ import annotations

import resource


def save_under_file_size_limit(url: str, run_id: str, run_dir: str, limit: int, frames: int,
                               state: dict) -> str:
    """Save a checkpoint with RLIMIT_FSIZE at `limit` bytes (Python ignores SIGXFSZ, so the write
    fails with EFBIG as a full disk fails with ENOSPC); returns the error the checkpointer raised."""
    from pathlib import Path

    from igx.runs.checkpoints import CheckpointError, RegistryCheckpointer
    from igx.runs.registry import Registry

    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    with Registry(url) as registry:
        try:
            RegistryCheckpointer(registry, run_id, Path(run_dir)).save(state, frames)
        except CheckpointError as exc:
            return str(exc)
    return "saved"


METRIC_KEYS = tuple(f"loss/term{i}" for i in range(8))


def write_like_a_worker(results, claimed, go, url: str, run_id: str, batches: int) -> None:
    """Claim one run and log `batches` updates as a worker does (metric rows through the worker's
    RegistrySink, a heartbeat per update, an evaluation every 5), in as many short transactions as
    the registry allows; put ("ok", {...}) or ("error", text) on `results`, never raise."""
    import logging
    import time
    from types import SimpleNamespace

    from igx.runs.heartbeats import Progress
    from igx.runs.records import WorkerIdentity
    from igx.runs.registry import Registry
    from igx.runs.sink import RegistrySink

    try:
        with Registry(url) as registry:
            worker = WorkerIdentity.current()
            (run,) = registry.claim(worker, run_ids=[run_id])
            claimed.wait(120)  # every writer has claimed: the test may lock the registry now
            go.wait(120)
            sink, started, slowest = RegistrySink(registry, run_id, logging.getLogger("igx.test")), time.monotonic(), 0.0
            for update in range(1, batches + 1):
                before = time.monotonic()
                sink.metrics(update * 128, {key: update + index / 10 for index, key in enumerate(METRIC_KEYS)})
                sink.flush()  # a transaction per update: far more than a real worker's one per 2 s
                registry.heartbeat({run_id: run.claim_token}, {run_id: Progress(update * 128, 1.0)})
                if update % 5 == 0:
                    sink.evaluation(SimpleNamespace(frames=update * 128, return_mean=update / batches, return_std=0.0,
                                                    episode_length_mean=9.0, success_rate=0.5, episodes=8))
                slowest = max(slowest, time.monotonic() - before)
            registry.set_status(run_id, "finished")
        results.put(("ok", {"run_id": run_id, "seconds": time.monotonic() - started, "slowest": slowest}))
    except BaseException as exc:  # noqa: BLE001 - counted by the test: an error a user would see
        results.put(("error", f"{run_id}: {type(exc).__name__}: {exc}"))


def hold_write_lock(path: str, seconds: float, locked) -> None:
    """Another program holding the registry's write lock (an open write transaction)."""
    import sqlite3
    import time

    conn = sqlite3.connect(path, isolation_level=None)
    conn.execute("BEGIN IMMEDIATE")
    locked.set()
    time.sleep(seconds)
    conn.rollback()
    conn.close()
