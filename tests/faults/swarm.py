"""Many worker-like processes on one SQLite registry, `igx` readers in a loop beside them, and
optionally another program holding the write lock for a while."""

from __future__ import annotations

import multiprocessing
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from faults.children import hold_write_lock, write_like_a_worker
from faults.harness import cli_environment
from igx.runs.records import NewRun
from igx.runs.registry import Registry


class ReaderLoop(threading.Thread):
    """Runs `igx ARGS` again and again until stopped; keeps every exit code and stderr."""

    def __init__(self, home: Path, *args: str):
        super().__init__(daemon=True)
        self.command = [sys.executable, "-m", "igx", *args]
        self.env = cli_environment(home)
        self.stop = threading.Event()
        self.outcomes: list[tuple[int, str]] = []

    def run(self) -> None:
        while not self.stop.is_set():
            done = subprocess.run(self.command, env=self.env, capture_output=True, text=True, timeout=120)
            self.outcomes.append((done.returncode, done.stderr))

    @property
    def failures(self) -> list[str]:
        return [f"exit {code}: {err.strip()[-300:]}" for code, err in self.outcomes if code != 0 or "locked" in err]


@dataclass
class Swarm:
    outcomes: list[dict] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    readers: list[ReaderLoop] = field(default_factory=list)
    seconds: float = 0.0


def queued_runs(home: Path, count: int) -> list[str]:
    with Registry(f"sqlite:///{home / 'registry.db'}") as registry:
        new = [NewRun("swarm", "ppo", "example_1", seed, 10_000, {}) for seed in range(count)]
        return [run.id for run in registry.add_runs(new)]


def run_swarm(home: Path, run_ids: list[str], batches: int, lock_seconds: float = 0.0,
              readers: tuple[tuple[str, ...], ...] = ()) -> Swarm:
    """Start one writer per run; once all have claimed, maybe lock the registry, then let them go."""
    context = multiprocessing.get_context("spawn")
    results, claimed, go = context.Queue(), context.Barrier(len(run_ids) + 1), context.Event()
    url = f"sqlite:///{home / 'registry.db'}"
    writers = [context.Process(target=write_like_a_worker, args=(results, claimed, go, url, run_id, batches))
               for run_id in run_ids]
    for writer in writers:
        writer.start()
    swarm = Swarm(readers=[ReaderLoop(home, *args) for args in readers])
    claimed.wait(180)
    holder = start_lock_holder(context, home, lock_seconds) if lock_seconds else None
    go.set()
    started = time.monotonic()
    for reader in swarm.readers:
        reader.start()
    for _ in writers:
        outcome, value = results.get(timeout=600)
        (swarm.outcomes.append if outcome == "ok" else swarm.errors.append)(value)
    swarm.seconds = time.monotonic() - started
    for process in [*writers, *([holder] if holder else [])]:
        process.join(60)
    for reader in swarm.readers:
        reader.stop.set()
        reader.join(180)
    return swarm


def start_lock_holder(context, home: Path, seconds: float):
    locked = context.Event()
    holder = context.Process(target=hold_write_lock, args=(str(home / "registry.db"), seconds, locked))
    holder.start()
    assert locked.wait(60), "the lock holder never got the lock"
    return holder
