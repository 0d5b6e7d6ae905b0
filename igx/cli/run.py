"""`igx run` and `igx resume`: enqueue runs in the registry, start workers, watch them finish."""

from __future__ import annotations

import os
import signal
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.errors import ConfigError

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)


def open_registry():
    from igx.runs import paths
    from igx.runs.registry import Registry

    if not os.environ.get(paths.DATABASE_URL_ENV):
        paths.ensure_home()
    return Registry()


class Precision(str, Enum):
    fp32 = "fp32"
    bf16 = "bf16"


def build_overrides(frames, eval_every, eval_episodes, sets: list[str], precision: Precision | None = None) -> dict:
    from igx.agents.config import parse_overrides

    overrides: dict = parse_overrides(sets or [])
    for key, value in (("frames", frames), ("eval_every", eval_every), ("eval_episodes", eval_episodes),
                       ("precision", precision.value if precision is not None else None)):
        if value is not None:
            overrides[key] = value
    if overrides.get("precision") == "bf16":
        warn_without_bf16_units()
    return overrides


def warn_without_bf16_units() -> None:
    from igx.cpu import BF16_FLAGS, bf16_units

    if not bf16_units():
        output.notice(f"this CPU has no bf16 matrix units ({' or '.join(BF16_FLAGS)}): bf16 training works, "
                      "emulated, and is slower than fp32 here")


def plan_seeds(registry, runs) -> tuple[list[str], list[str]]:
    """(ids to train now, lines to report): finished runs are skipped, ended ones resumed."""
    to_train, report = [], []
    requeue = [r.id for r in runs if r.status in ("interrupted", "failed", "lost")]
    requeued = {r.id for r in registry.requeue(requeue)} if requeue else set()
    for run in runs:
        if run.status == "finished":
            report.append(f"{run.name} ({run.id}) already finished: skipped")
        elif run.id in requeued:
            report.append(f"{run.name} ({run.id}) was {run.status}: resuming from its last checkpoint")
            to_train.append(run.id)
        elif run.status == "running":
            report.append(f"{run.name} ({run.id}) is running on {run.host} (pid {run.pid}): left alone")
        elif run.status == "queued":
            to_train.append(run.id)
    return to_train, report


# -- where workers run and where their files go (issue #8): --executor, --storage ------------------

class ExecutorKind(str, Enum):
    local = "local"
    ray = "ray"


EXECUTOR_OPTION = typer.Option(ExecutorKind.local, "--executor", help="Where workers run: local processes, or one Ray task per batch on a Ray cluster (pip install 'igx\\[ray]').")
RAY_ADDRESS_OPTION = typer.Option(None, "--ray-address", help="Ray cluster for --executor ray (auto, HOST:6379, ray://...); default $RAY_ADDRESS, else a local Ray started for this command.")
JOBS_OPTION = typer.Option(None, "--jobs", "-j", help="Worker processes (default: the number of cores).")
THREADS_OPTION = typer.Option(1, "--threads-per-run", help="torch threads per worker process.")
BATCH_SEEDS_OPTION = typer.Option(
    None, "--batch-seeds",
    help="Seeds of one group a worker trains together, in one stacked pass (results do not change). "
         "Default: 10 for Minigrid and the graph examples, 1 for ViZDoom; fewer when --jobs would idle.")
CPUS_PER_RUN_OPTION = typer.Option(None, "--cpus-per-run", help="CPUs Ray reserves for each worker task (one batch of --batch-seeds runs); default 1.")
GPUS_PER_RUN_OPTION = typer.Option(None, "--gpus-per-run", help="GPUs Ray reserves for each worker task; default 0.")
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
        ray_only = (("--ray-address", self.ray_address), ("--cpus-per-run", self.cpus_per_run),
                    ("--gpus-per-run", self.gpus_per_run))
        given = [flag for flag, value in ray_only if value is not None]
        if self.executor == ExecutorKind.local and given:
            raise ConfigError(f"{given[0]} applies to --executor ray only")
        if self.cpus_per_run is not None and self.cpus_per_run <= 0:
            raise ConfigError(f"--cpus-per-run must be positive, got {self.cpus_per_run:g}")
        if self.gpus_per_run is not None and self.gpus_per_run < 0:
            raise ConfigError(f"--gpus-per-run must not be negative, got {self.gpus_per_run:g}")
        if self.executor == ExecutorKind.ray:
            from igx.runs.ray_executor import import_ray

            import_ray()  # says what to install before anything is queued


def make_executor(placement: Placement, jobs: int, batch_seeds: int, threads: int, auto_batch: bool = False):
    if placement.executor == ExecutorKind.ray:  # --jobs does not apply: the cluster's free CPUs decide
        from igx.runs.ray_executor import RayExecutor

        return RayExecutor(address=placement.ray_address, batch_seeds=batch_seeds, threads_per_run=threads,
                           auto_batch=auto_batch, cpus_per_run=placement.cpus_per_run or 1.0,
                           gpus_per_run=placement.gpus_per_run or 0.0, notify=output.notice)
    from igx.runs.executor import LocalExecutor

    return LocalExecutor(jobs=jobs, batch_seeds=batch_seeds, threads_per_run=threads, auto_batch=auto_batch)


def batch_size(batch_seeds: int | None, runs: int, jobs: int, placement: Placement) -> int:
    """decisions.md: the default batch is what igx bench showed fastest (10 seeds), and a sweep with
    fewer batches than --jobs is split so that every local job has work."""
    from igx.agents.config import DEFAULT_BATCH_SEEDS

    size = DEFAULT_BATCH_SEEDS if batch_seeds is None else batch_seeds
    if placement.executor == ExecutorKind.ray:
        return size
    return max(1, min(size, -(-runs // jobs)))


def execute(registry, run_ids: list[str], jobs: int, batch_seeds: int | None, threads: int,
            placement: Placement = Placement()) -> int:
    """Start workers for `run_ids`, show the live display, return the command's exit code.
    `batch_seeds` None: igx's default batch (ViZDoom: one seed a worker)."""
    from igx.cli.live import watch
    from igx.runs import paths, storage

    if not run_ids:
        return exit_code_for(registry, [])
    auto_batch = batch_seeds is None
    batch_seeds = batch_size(batch_seeds, len(run_ids), jobs, placement)
    root = storage.resolve(placement.storage)
    storage.check_checkpoints_reachable(registry, run_ids, root)
    with storage.storage_for_command(root):  # workers inherit it as IGX_STORAGE
        executor = make_executor(placement, jobs, batch_seeds, threads, auto_batch)
        executor.start(run_ids, registry.url, paths.igx_home())
        stopped_by = watch(registry, executor, run_ids)
    mark_orphans(registry, run_ids)
    if stopped_by is not None:
        return EXIT_CODES.get(stopped_by, 130)
    others = set(left_to_other_commands(registry, run_ids))
    return exit_code_for(registry, [rid for rid in run_ids if rid not in others])


def left_to_other_commands(registry, run_ids: list[str]) -> list[str]:
    """Runs still `running` once every worker of this command has exited (and orphans are marked)
    were claimed first by another command's workers (the same `igx run` started twice): that
    command trains and reports them, so they are no failure of this one."""
    others = [run for run in (registry.get(rid) for rid in run_ids) if run.status == "running"]
    for run in others:
        output.notice(f"{run.name} ({run.id}) is being trained by another igx command"
                      f" ({run.host} pid {run.pid}): left to it")
    return [run.id for run in others]


def mark_orphans(registry, run_ids: list[str]) -> None:
    """Runs still `running` after every worker of this command exited, whose process is gone
    (killed, crashed hard), are lost now rather than after the 60 s heartbeat rule."""
    from igx.runs.liveness import process_alive

    for run in (registry.get(rid) for rid in run_ids):
        if run.status == "running" and process_alive(run.host, run.pid, run.pid_start_time) is False:
            registry.set_status(run.id, "lost", message=f"worker pid {run.pid} exited without finishing")


def exit_code_for(registry, run_ids: list[str]) -> int:
    runs = [registry.get(rid) for rid in run_ids]
    for run in runs:
        if run.status == "failed":
            output.error(f"{run.name} ({run.id}) failed: {last_line(run.error)}; see `igx show {run.id}`")
    for run in runs:
        if run.status == "lost":
            output.error(f"{run.name} ({run.id}) was lost: its worker died; `igx resume {run.id}` continues it")
    if any(r.status in ("failed", "lost", "queued", "running") for r in runs):
        return 1
    if any(r.status == "interrupted" for r in runs):
        return 130
    return 0


def last_line(text: str | None) -> str:
    lines = [line for line in (text or "").strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else "unknown error"


def check_counts(seeds: int, jobs: int | None, batch_seeds: int | None, threads: int) -> None:
    if seeds < 1:
        raise ConfigError(f"--seeds must be at least 1, got {seeds}")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, got {jobs}")
    if batch_seeds is not None and batch_seeds < 1:
        raise ConfigError(f"--batch-seeds must be at least 1, got {batch_seeds}")
    if threads < 1:
        raise ConfigError(f"--threads-per-run must be at least 1, got {threads}")


def run_command(
    algo: Optional[str] = typer.Option(None, "--algo", "-a", help="Algorithm id or alias (see `igx algos`)."),
    env: Optional[str] = typer.Option(None, "--env", "-e", help="Environment id or gymnasium id (see `igx envs`)."),
    figure: Optional[int] = typer.Option(None, "--figure", help="Queue the paper's Figure-2 grid (every panel x the 9 algorithms); --algo/--env narrow it."),
    minigrid: bool = typer.Option(False, "--minigrid", help="With --figure 2: only the eight Minigrid panels."),
    vizdoom: bool = typer.Option(False, "--vizdoom", help="With --figure 2: only the two ViZDoom panels."),
    seeds: int = typer.Option(1, "--seeds", "-n", help="Number of seeds: runs seeds 0..N-1; more seeds later add the missing ones."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Training frames per run (default 2^20), rounded up to whole updates."),
    eval_every: Optional[int] = typer.Option(None, "--eval-every", help="Evaluate every N frames (default 8192)."),
    eval_episodes: Optional[int] = typer.Option(None, "--eval-episodes", help="Episodes per evaluation (default 512)."),
    sets: Optional[list[str]] = typer.Option(None, "--set", help="Override any configuration key: --set lr=5e-4 (repeatable)."),
    precision: Optional[Precision] = typer.Option(
        None, "--precision",
        help="fp32 (default) or bf16: the matrix products of the updates and of acting in bf16 (fast on "
             "CPUs with AMX or AVX-512 BF16; evaluation stays fp32); a different configuration, so a group of its own."),
    jobs: Optional[int] = JOBS_OPTION,
    batch_seeds: Optional[int] = BATCH_SEEDS_OPTION,
    threads_per_run: int = THREADS_OPTION,
    executor: ExecutorKind = EXECUTOR_OPTION,
    ray_address: Optional[str] = RAY_ADDRESS_OPTION,
    cpus_per_run: Optional[float] = CPUS_PER_RUN_OPTION,
    gpus_per_run: Optional[float] = GPUS_PER_RUN_OPTION,
    storage: Optional[Path] = STORAGE_OPTION,
) -> None:
    """Train ALGO on ENV for N seeds (or the Figure-2 grid); re-running the same command resumes or skips what exists."""
    from igx.cli.sweep import targets_for

    check_counts(seeds, jobs, batch_seeds, threads_per_run)
    placement = Placement(executor, ray_address, cpus_per_run, gpus_per_run, storage)
    targets = targets_for(algo, env, figure, minigrid, vizdoom)
    overrides = build_overrides(frames, eval_every, eval_episodes, sets, precision)
    resolved = [(target, resolve_target(target, overrides)) for target in targets]  # all checked before any write
    registry = open_registry()
    to_train: list[str] = []
    for target, config in resolved:
        to_train += enqueue(registry, target, config, seeds)
    raise typer.Exit(execute(registry, to_train, jobs or default_jobs(), batch_seeds, threads_per_run, placement))


def resolve_target(target, overrides: dict):
    from igx.agents.config import resolve

    resolved = resolve(target.algo, target.env, target.family, overrides)
    for line in resolved.notices:
        output.notice(f"{target.env} x {target.algo}: {line}")
    return resolved


def enqueue(registry, target, resolved, seeds: int) -> list[str]:
    """Add the group's seeds 0..seeds-1 (existing ones are kept) and say what happens to each."""
    from igx.runs.records import NewRun

    new = [NewRun(group=resolved.group, algo=target.algo, env=target.env, seed=s,
                  frames_total=int(resolved.config["frames"]), config={**resolved.config, "seed": s})
           for s in range(seeds)]
    runs = registry.add_runs(new)
    output.notice(f"group {resolved.group}: {target.env} x {target.algo}, seeds 0..{seeds - 1}, "
                  f"{resolved.config['frames']} frames each")
    to_train, report = plan_seeds(registry, runs)
    for line in report:
        output.notice(line)
    return to_train


def resume_command(
    ids: Optional[list[str]] = typer.Argument(None, help="Run ids (or unique prefixes); default: every interrupted, failed or lost run."),
    jobs: Optional[int] = JOBS_OPTION,
    batch_seeds: Optional[int] = BATCH_SEEDS_OPTION,
    threads_per_run: int = THREADS_OPTION,
    executor: ExecutorKind = EXECUTOR_OPTION,
    ray_address: Optional[str] = RAY_ADDRESS_OPTION,
    cpus_per_run: Optional[float] = CPUS_PER_RUN_OPTION,
    gpus_per_run: Optional[float] = GPUS_PER_RUN_OPTION,
    storage: Optional[Path] = STORAGE_OPTION,
) -> None:
    """Resume runs from their last checkpoint (all interrupted, failed and lost runs by default)."""
    check_counts(1, jobs, batch_seeds, threads_per_run)
    placement = Placement(executor, ray_address, cpus_per_run, gpus_per_run, storage)
    registry = open_registry()
    registry.mark_lost()
    if ids:
        runs = [registry.get(rid) for rid in registry.resolve_ids(list(ids))]
    else:
        runs = [r for r in registry.list_runs(limit=None) if r.status in ("interrupted", "failed", "lost")]
        if not runs:
            output.notice("nothing to resume: no interrupted, failed or lost runs")
            raise typer.Exit(0)
    queued = [r for r in runs if r.status == "queued"]
    to_train, report = plan_seeds(registry, runs)
    for line in report:
        output.notice(line)
    to_train = sorted(set(to_train) | {r.id for r in queued})
    raise typer.Exit(execute(registry, to_train, jobs or default_jobs(), batch_seeds, threads_per_run, placement))
