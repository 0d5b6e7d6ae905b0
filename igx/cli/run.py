"""`igx run` and `igx resume`: enqueue runs in the registry, start workers, watch them finish.

A command answers for every run it was asked for: those its own workers train, and those a live
worker of another igx command already holds (the same `igx run` typed twice), which it waits for.
It exits 0 only when all of them finished (`exit_code_for`). Every option is checked before
anything is queued, and a command never ends with one of its runs still `queued`: what it did not
start is cancelled (`interrupted`), so a plain `igx resume` picks it up.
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
from igx.errors import ConfigError
from igx.runs.records import RESUMABLE_STATUSES

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)


def open_registry():
    from igx.runs import paths
    from igx.runs.registry import Registry

    if not paths.url_is_explicit():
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


def plan_seeds(registry, runs, *, take_stalled: bool = False) -> tuple[list[str], list[str], list[str]]:
    """(ids to train now, the other ids asked for, lines to report). Finished runs are skipped,
    ended ones (and stalled ones with `take_stalled`) resumed; a run a live worker of another
    command holds is waited for, a stalled one reported (the caller counts both in its outcome)."""
    wanted = (*RESUMABLE_STATUSES, "stalled") if take_stalled else RESUMABLE_STATUSES
    requeue = [r.id for r in runs if r.status in wanted]
    requeued = {r.id for r in registry.requeue(requeue, stalled=take_stalled)} if requeue else set()
    to_train, others, report = [], [], []
    for run in runs:
        if run.id in requeued:
            taken = f"taken over from its stuck worker ({worker_of(run)}), " if run.status == "stalled" else ""
            how = "resuming from its last checkpoint" if run.checkpoint else "starting it (it has no checkpoint)"
            report.append(f"{run.name} ({run.id}) was {run.status}: {taken}{how}")
            to_train.append(run.id)
        elif run.status == "queued":
            to_train.append(run.id)
        else:
            others.append(run.id)
            if run.status == "finished":
                report.append(f"{run.name} ({run.id}) already finished: skipped")
            elif run.status == "running":
                report.append(f"{run.name} ({run.id}) is being trained by another igx command ({worker_of(run)}):"
                              " waiting for it")
            elif run.status == "stalled":
                report.append(f"{run.name} ({run.id}) is stalled: left alone")  # the outcome says more
    return to_train, others, report


def worker_of(run) -> str:
    return f"{run.host} pid {run.pid}"


def stalled_line(run) -> str:
    return (f"{run.name} ({run.id}) is stalled: its worker ({worker_of(run)}) is alive but its progress has"
            f" not moved for {output.age(run.progress_at)}; `igx resume --stalled {run.id}` takes it over")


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


# -- checks made before anything is queued (a refused command must leave the registry as it was) --

MAX_SEEDS = 10_000  # more is a typo: --seeds 10**12 would try to queue a trillion rows
MAX_JOBS = 1_024  # worker processes (and torch threads each) on one machine: more is a typo too
MAX_THREADS = 1_024


def check_counts(seeds: int, jobs: int | None, batch_seeds: int | None, threads: int) -> None:
    check_range("--seeds", seeds, 1, MAX_SEEDS)
    for flag, value, high in (("--jobs", jobs, MAX_JOBS), ("--batch-seeds", batch_seeds, MAX_SEEDS)):
        if value is not None:
            check_range(flag, value, 1, high)
    check_range("--threads-per-run", threads, 1, MAX_THREADS)


def check_range(flag: str, value: int, low: int, high: int) -> None:
    if value < low:
        raise ConfigError(f"{flag} must be at least {low} (valid: {low}..{high}), got {value}")
    if value > high:
        raise ConfigError(f"{flag} must be at most {high} (valid: {low}..{high}), got {value}")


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


# -- running what was planned, and the command's outcome -------------------------------------------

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
            placement: Placement = Placement(), *, others: list[str] = (), stop=None) -> int:
    """Start workers for `run_ids`, show them with `others` (the command's runs it does not train:
    skipped, or held by another command, which it waits for), return the command's exit code.
    `batch_seeds` None: igx's default batch (ViZDoom: one seed a worker). `stop`: the command's
    `StopSignals`, caught since before it queued anything."""
    from igx.cli.live import StopSignals

    if stop is None:
        with StopSignals() as stop:
            return execute(registry, run_ids, jobs, batch_seeds, threads, placement, others=others, stop=stop)
    asked = list(dict.fromkeys([*run_ids, *others]))
    try:
        if not stop.received and (run_ids or any(run.status == "running" for run in fetch(registry, others))):
            start_and_watch(registry, run_ids, asked, jobs, batch_seeds, threads, placement, stop)
    finally:
        never_started = cancel_unstarted(registry, run_ids)
        registry.mark_lost()  # workers that died: lost now, not when someone next looks
    if stop.received:
        return EXIT_CODES.get(stop.received[0], 130)
    return exit_code_for(registry, asked, never_started)


def start_and_watch(registry, run_ids, asked, jobs, batch_seeds, threads, placement, stop) -> None:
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
        watch(registry, executor, asked, stop)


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


def exit_code_for(registry, run_ids: list[str], never_started: list[str] = ()) -> int:
    """0 when every run asked for finished; 1 when one failed, was lost, is stalled, never started
    or is somehow still queued or running; else 130 when one was interrupted. Each problem gets
    one line saying how to continue."""
    runs = fetch(registry, run_ids)
    deleted = len(run_ids) - len(runs)
    if deleted:
        output.notice(f"{deleted} run(s) of this command were deleted while it ran (igx rm): not counted")
    for run in runs:
        report_outcome(run)
    if never_started:
        from igx.runs import paths

        output.error(f"{len(never_started)} run(s) never started: this command's workers exited first"
                     f" (their logs: {paths.igx_home() / 'workers'})")
    if never_started or any(r.status in ("failed", "lost", "stalled", "queued", "running") for r in runs):
        return 1
    if any(r.status == "interrupted" for r in runs):
        return 130
    return 0


def report_outcome(run) -> None:
    if run.status == "failed":
        output.error(f"{run.name} ({run.id}) failed: {last_line(run.error)}; see `igx show {run.id}`")
    elif run.status == "lost":
        output.error(f"{run.name} ({run.id}) was lost: its worker died; `igx resume {run.id}` continues it")
    elif run.status == "stalled":
        output.error(stalled_line(run))
    elif run.status in ("queued", "running"):
        output.error(f"{run.name} ({run.id}) is still {run.status} ({worker_of(run) if run.host else 'no worker'})"
                     f" but this command stopped waiting: `igx show {run.id}`")


def last_line(text: str | None) -> str:
    lines = [line for line in (text or "").strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else "unknown error"


# -- the commands ------------------------------------------------------------------------------

def run_command(
    algo: Optional[str] = typer.Option(None, "--algo", "-a", help="Algorithm id or alias (see `igx algos`)."),
    env: Optional[str] = typer.Option(None, "--env", "-e", help="Environment id or gymnasium id (see `igx envs`)."),
    figure: Optional[int] = typer.Option(None, "--figure", help="Queue the paper's Figure-2 grid (every panel x the 9 algorithms); --algo/--env narrow it."),
    minigrid: bool = typer.Option(False, "--minigrid", help="With --figure 2: only the eight Minigrid panels."),
    vizdoom: bool = typer.Option(False, "--vizdoom", help="With --figure 2: only the two ViZDoom panels."),
    seeds: int = typer.Option(1, "--seeds", "-n", help=f"Number of seeds (1..{MAX_SEEDS}): runs seeds 0..N-1; more seeds later add the missing ones."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Training frames per run (default 2^20), rounded up to whole updates."),
    eval_every: Optional[int] = typer.Option(
        None, "--eval-every",
        help="Evaluate every N frames (default 8192; ViZDoom 65536), rounded up to whole updates; "
             "the initial network (frame 0) and the final policy are always evaluated too."),
    eval_episodes: Optional[int] = typer.Option(
        None, "--eval-episodes", help="Episodes per evaluation (default 512; ViZDoom 128), each run to its end."),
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
    """Train ALGO on ENV for N seeds (or the Figure-2 grid); re-running the same command resumes or skips what exists.

    Runs of the sweep that another igx command is training are waited for, and count in the exit
    code: 0 only when every run of the sweep finished. A stalled run (see `igx resume --help`) is
    reported and left alone. Ctrl-C checkpoints this command's runs; those it never started are
    marked interrupted, and `igx resume` (or the same `igx run`) continues all of them.
    """
    from igx.cli.live import StopSignals
    from igx.cli.sweep import targets_for

    check_counts(seeds, jobs, batch_seeds, threads_per_run)
    placement = Placement(executor, ray_address, cpus_per_run, gpus_per_run, storage)
    targets = targets_for(algo, env, figure, minigrid, vizdoom)
    overrides = build_overrides(frames, eval_every, eval_episodes, sets, precision)
    resolved = [(target, resolve_target(target, overrides)) for target in targets]  # all checked before any write
    root = check_storage(placement.storage)
    with StopSignals() as stop:
        registry = open_registry()
        for _, config in resolved:
            check_reachable(registry, registry.group_runs(config.group), root)
        to_train: list[str] = []
        others: list[str] = []
        for target, config in resolved:
            train, rest = enqueue(registry, target, config, seeds)
            to_train, others = to_train + train, others + rest
        code = execute(registry, to_train, jobs or default_jobs(), batch_seeds, threads_per_run, placement,
                       others=others, stop=stop)
    raise typer.Exit(code)


def resolve_target(target, overrides: dict):
    from igx.agents.config import resolve

    resolved = resolve(target.algo, target.env, target.family, overrides)
    for line in resolved.notices:
        output.notice(f"{target.env} x {target.algo}: {line}")
    return resolved


def enqueue(registry, target, resolved, seeds: int) -> tuple[list[str], list[str]]:
    """Add the group's seeds 0..seeds-1 (existing ones are kept) and say what happens to each:
    (ids to train, the group's other ids)."""
    from igx.runs.records import NewRun

    new = [NewRun(group=resolved.group, algo=target.algo, env=target.env, seed=s,
                  frames_total=int(resolved.config["frames"]), config={**resolved.config, "seed": s})
           for s in range(seeds)]
    runs = registry.add_runs(new)
    output.notice(f"group {resolved.group}: {target.env} x {target.algo}, seeds 0..{seeds - 1}, "
                  f"{resolved.config['frames']} frames each")
    to_train, others, report = plan_seeds(registry, runs)
    for line in report:
        output.notice(line)
    return to_train, others


STALLED_HELP = ("Also take over stalled runs: running, with a live worker whose progress has not moved for"
                " 10 minutes or 10x the longest step the run took, whichever is longer ($IGX_STALLED_AFTER"
                " seconds replaces the limit). Their old worker's claim is revoked: if it ever wakes it"
                " stops by itself, and the run resumes here from its last checkpoint.")


def resume_command(
    ids: Optional[list[str]] = typer.Argument(None, help="Run ids (or unique prefixes); default: every interrupted, failed, lost and queued run."),
    stalled: bool = typer.Option(False, "--stalled", help=STALLED_HELP),
    jobs: Optional[int] = JOBS_OPTION,
    batch_seeds: Optional[int] = BATCH_SEEDS_OPTION,
    threads_per_run: int = THREADS_OPTION,
    executor: ExecutorKind = EXECUTOR_OPTION,
    ray_address: Optional[str] = RAY_ADDRESS_OPTION,
    cpus_per_run: Optional[float] = CPUS_PER_RUN_OPTION,
    gpus_per_run: Optional[float] = GPUS_PER_RUN_OPTION,
    storage: Optional[Path] = STORAGE_OPTION,
) -> None:
    """Resume runs from their last checkpoint (all interrupted, failed, lost and queued runs by default).

    With no ids it also starts every queued run: a command that ends cancels the runs it never
    started, so a queued run was left by a command that was killed, or is about to be claimed by
    a live one; claims are atomic, so either way it trains once. Stalled runs (a live worker whose
    progress has not moved for a long time: see --stalled) are left alone, with a notice, unless
    --stalled. A run another command's live worker holds is waited for.
    """
    from igx.cli.live import StopSignals

    check_counts(1, jobs, batch_seeds, threads_per_run)
    placement = Placement(executor, ray_address, cpus_per_run, gpus_per_run, storage)
    root = check_storage(placement.storage)
    with StopSignals() as stop:
        registry = open_registry()
        registry.mark_lost()
        runs = runs_to_resume(registry, ids, stalled)
        if not runs:
            raise typer.Exit(0)
        check_reachable(registry, runs, root, ("queued", *RESUMABLE_STATUSES, *(("stalled",) if stalled else ())))
        to_train, others, report = plan_seeds(registry, runs, take_stalled=stalled)
        for line in report:
            output.notice(line)
        code = execute(registry, to_train, jobs or default_jobs(), batch_seeds, threads_per_run, placement,
                       others=others, stop=stop)
    raise typer.Exit(code)


def runs_to_resume(registry, ids: list[str] | None, stalled: bool) -> list:
    """The runs named, or by default every interrupted, failed, lost and queued run (and the
    stalled ones with --stalled); says what a default choice took and what it left."""
    if ids:
        return [registry.get(rid) for rid in registry.resolve_ids(list(ids))]
    wanted = {*RESUMABLE_STATUSES, "queued", *(("stalled",) if stalled else ())}
    found = registry.list_runs(status=sorted(wanted | {"stalled"}), limit=None)
    runs = [r for r in found if r.status in wanted]
    queued = [r for r in runs if r.status == "queued"]
    if queued:
        output.notice(f"{len(queued)} queued runs: started here (no record says which command queued them;"
                      " one a live command is about to start trains once, whoever claims it first)")
    left = [r for r in found if r.status not in wanted]
    if left:
        output.notice(f"{len(left)} stalled run(s) left alone ({', '.join(r.id for r in left)}): their workers"
                      " are alive but their progress has not moved; `igx resume --stalled` takes them over")
    if not runs:
        output.notice("nothing to resume: no interrupted, failed, lost or queued runs")
    return runs


def help_paragraphs(text: str) -> str:
    """A docstring as Typer's Rich help shows it well: each paragraph one line (it keeps single
    line breaks, which wrap mid-sentence at the terminal's width)."""
    import inspect

    return "\n\n".join(" ".join(p.split()) for p in inspect.cleandoc(text).split("\n\n"))


run_command.__doc__ = help_paragraphs(run_command.__doc__)
resume_command.__doc__ = help_paragraphs(resume_command.__doc__)
