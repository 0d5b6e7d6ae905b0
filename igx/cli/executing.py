"""Where a command's workers run and where their files go (--executor, --storage), and running
what it planned: start the workers, watch them, end with no run of its own left queued.
"""

from __future__ import annotations

import os
import signal
import tempfile
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.live import fetch
from igx.cli.outcomes import exit_code_for
from igx.errors import ConfigError
from igx.runs.records import RESUMABLE_STATUSES

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


class ExecutorKind(str, Enum):
    local = "local"
    ray = "ray"


EXECUTOR_OPTION = typer.Option(ExecutorKind.local, "--executor", help="Where workers run: local processes, or one Ray task per batch on a Ray cluster (pip install 'igx\\[ray]').")
RAY_ADDRESS_OPTION = typer.Option(None, "--ray-address", help="Ray cluster for --executor ray (auto, HOST:6379, ray://...); default $RAY_ADDRESS, else a local Ray started for this command.")
CPUS_PER_RUN_OPTION = typer.Option(None, "--cpus-per-run", help="CPUs Ray reserves for each worker task (one batch of --batch-seeds runs); default 1.")
# No training code path runs on a GPU, so reserving GPUs would only leave them idle: the option is
# refused with that reason (and hidden from --help) rather than suggesting GPU training.
GPUS_PER_RUN_OPTION = typer.Option(None, "--gpus-per-run", hidden=True,
                                   help="Refused: igx trains on CPUs only, so Ray reserves no GPUs.")
NO_GPU_TRAINING = ("--gpus-per-run is refused: igx trains on CPUs only (no training code path uses a GPU), "
                   "so reserving GPUs would leave them idle; leave the option out")
STORAGE_OPTION = typer.Option(None, "--storage", help="Directory for checkpoints and run logs (default $IGX_STORAGE, else $IGX_HOME/runs); with Ray, a path every node sees.")


@dataclass(frozen=True)
class Placement:
    """The command's executor options, checked before anything is queued."""

    executor: ExecutorKind = ExecutorKind.local
    ray_address: Optional[str] = None
    cpus_per_run: Optional[float] = None
    gpus_per_run: Optional[float] = None
    storage: Optional[Path] = None

    def __post_init__(self) -> None:
        ray_only = (("--ray-address", self.ray_address), ("--cpus-per-run", self.cpus_per_run))
        given = [flag for flag, value in ray_only if value is not None]
        if self.executor == ExecutorKind.local and given:
            raise ConfigError(f"{given[0]} applies to --executor ray only")
        if self.cpus_per_run is not None and self.cpus_per_run <= 0:
            raise ConfigError(f"--cpus-per-run must be positive, got {self.cpus_per_run:g}")
        if self.gpus_per_run is not None:
            raise ConfigError(NO_GPU_TRAINING)
        if self.executor == ExecutorKind.ray:
            from igx.runs.ray_executor import import_ray

            import_ray()  # says what to install before anything is queued


def make_executor(placement: Placement, jobs: int, batch_seeds: int, threads: int, auto_batch: bool = False):
    if placement.executor == ExecutorKind.ray:  # --jobs does not apply: the cluster's free CPUs decide
        from igx.runs.ray_executor import RayExecutor

        return RayExecutor(address=placement.ray_address, batch_seeds=batch_seeds, threads_per_run=threads,
                           auto_batch=auto_batch, cpus_per_run=placement.cpus_per_run or 1.0,
                           notify=output.notice)
    from igx.runs.executor import LocalExecutor

    return LocalExecutor(jobs=jobs, batch_seeds=batch_seeds, threads_per_run=threads, auto_batch=auto_batch)


def batch_size(batch_seeds: int | None, runs: int, jobs: int, placement: Placement) -> int:
    """The default batch is what igx bench showed fastest (10 seeds), and a sweep with fewer
    batches than --jobs is split so that every local job has work (docs/decisions.md "Seeds of a
    group train together")."""
    from igx.agents.config import DEFAULT_BATCH_SEEDS

    size = DEFAULT_BATCH_SEEDS if batch_seeds is None else batch_seeds
    if placement.executor == ExecutorKind.ray:
        return size
    return max(1, min(size, -(-runs // jobs)))


def check_storage(option: Path | None) -> Path:
    """The command's storage root, created and proven writable by writing a file there: a root
    that cannot take a checkpoint fails every run, so it is refused before any is queued."""
    from igx.runs import paths, storage

    if option is not None:
        setting = "--storage"
    elif os.environ.get(paths.STORAGE_ENV):
        setting = paths.STORAGE_ENV
    else:
        paths.ensure_home()  # the default root lives in IGX_HOME: an unusable one is named as such
        setting = f"the runs directory of {paths.HOME_ENV}"
    root = paths.ensure_dir(storage.resolve(option), what=setting)
    try:
        with tempfile.TemporaryFile(dir=root, prefix=".igx-write-probe-"):
            pass
    except OSError as exc:  # os.access lets root past permission bits: only a write tells
        raise ConfigError(f"{setting} {root} is not writable: {exc.strerror or exc}") from exc
    return root


def check_reachable(registry, runs, root: Path, statuses=("queued", *RESUMABLE_STATUSES)) -> None:
    """The checkpoints of the runs about to be (re)trained are under `root` (see storage.py)."""
    from igx.runs import storage

    storage.check_checkpoints_reachable(registry, [r.id for r in runs if r.status in statuses], root)


class NoWorkers:
    """The executor of a command that only waits for runs other commands' workers hold."""

    def start(self, *_args) -> list:
        return []

    def running(self) -> bool:
        return False

    def forward(self, signum: int) -> None:
        pass

    def wait(self, timeout: float | None = None) -> list:
        return []


def execute(registry, run_ids: list[str], jobs: int, batch_seeds: int | None, threads: int,
            placement: Placement = Placement(), *, others: list[str] = (), stop=None,
            progress_every: float = 0.0) -> int:
    """Start workers for `run_ids`, show them with `others` (the command's runs it does not train:
    skipped, or held by another command, which it waits for), return the command's exit code.
    `batch_seeds` None: igx's default batch (ViZDoom: one seed a worker). `stop`: the command's
    `StopSignals`, caught since before it queued anything. `progress_every`: seconds between plain
    progress lines when stderr is no terminal (0: none)."""
    from igx.cli.live import StopSignals

    if stop is None:
        with StopSignals() as stop:
            return execute(registry, run_ids, jobs, batch_seeds, threads, placement, others=others, stop=stop,
                           progress_every=progress_every)
    asked = list(dict.fromkeys([*run_ids, *others]))
    try:
        if not stop.received and (run_ids or any(run.status == "running" for run in fetch(registry, others))):
            start_and_watch(registry, run_ids, asked, jobs, batch_seeds, threads, placement, stop, progress_every)
    finally:
        never_started = cancel_unstarted(registry, run_ids)
        registry.mark_lost()  # workers that died: lost now, not when someone next looks
    if stop.received:
        return EXIT_CODES.get(stop.received[0], 130)
    return exit_code_for(registry, asked, never_started)


def start_and_watch(registry, run_ids, asked, jobs, batch_seeds, threads, placement, stop, progress_every) -> None:
    from igx.cli.live import watch
    from igx.runs import paths, storage

    if run_ids:
        auto_batch = batch_seeds is None
        batch_seeds = batch_size(batch_seeds, len(run_ids), jobs, placement)
        executor = make_executor(placement, jobs, batch_seeds, threads, auto_batch)
    else:
        executor = NoWorkers()
    with storage.storage_for_command(storage.resolve(placement.storage)):  # workers inherit it as IGX_STORAGE
        stop.attach(executor)  # a signal during the start reaches the workers started so far
        try:
            executor.start(run_ids, registry.url, paths.igx_home())
        except BaseException:
            executor.forward(signal.SIGTERM)  # workers started before the failure checkpoint and stop
            raise
        stop.attach(executor)  # ... and those started after it; Ray's start may replace our handlers
        watch(registry, executor, asked, stop, progress_every=progress_every)


def cancel_unstarted(registry, run_ids: list[str]) -> list[str]:
    """This command's runs still queued at its end (a signal, a worker that could not start, a Ray
    task cancelled before it claimed) become interrupted, so that `igx resume` finds them."""
    if not run_ids:
        return []
    cancelled = registry.cancel_queued(run_ids)
    if cancelled:
        shown = ", ".join(cancelled[:10]) + (", ..." if len(cancelled) > 10 else "")
        output.notice(f"{len(cancelled)} run(s) this command never started are now interrupted ({shown}):"
                      " `igx resume` starts them")
    return cancelled
