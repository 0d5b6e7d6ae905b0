"""`igx resume`: continue runs from their last checkpoint (by default every one that ended unfinished)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.executing import (CPUS_PER_RUN_OPTION, EXECUTOR_OPTION, GPUS_PER_RUN_OPTION, RAY_ADDRESS_OPTION,
                               STORAGE_OPTION, ExecutorKind, Placement, check_reachable, check_storage, execute)
from igx.cli.choices import complete_run_id
from igx.cli.outcomes import plan_seeds
from igx.cli.run_options import (BATCH_SEEDS_OPTION, JOBS_OPTION, PROGRESS_EVERY_OPTION, THREADS_OPTION,
                                 check_counts, default_jobs, help_paragraphs, open_registry, progress_every)
from igx.runs.records import RESUMABLE_STATUSES

STALLED_HELP = ("Also take over stalled runs: running, with a live worker whose progress has not moved for"
                " 10 minutes or 10x the longest step the run took, whichever is longer ($IGX_STALLED_AFTER"
                " seconds replaces the limit). Their old worker's claim is revoked: if it ever wakes it"
                " stops by itself, and the run resumes here from its last checkpoint.")


def resume_command(
    ids: Optional[list[str]] = typer.Argument(None, autocompletion=complete_run_id, help="Run ids (or unique prefixes); default: every interrupted, failed, lost and queued run."),
    stalled: bool = typer.Option(False, "--stalled", help=STALLED_HELP),
    jobs: Optional[int] = JOBS_OPTION,
    batch_seeds: Optional[int] = BATCH_SEEDS_OPTION,
    threads_per_run: int = THREADS_OPTION,
    executor: ExecutorKind = EXECUTOR_OPTION,
    ray_address: Optional[str] = RAY_ADDRESS_OPTION,
    cpus_per_run: Optional[float] = CPUS_PER_RUN_OPTION,
    gpus_per_run: Optional[float] = GPUS_PER_RUN_OPTION,
    storage: Optional[Path] = STORAGE_OPTION,
    progress: Optional[float] = PROGRESS_EVERY_OPTION,
) -> None:
    """Resume runs from their last checkpoint (all interrupted, failed, lost and queued runs by default).

    With no ids it also starts every queued run: a command that ends cancels the runs it never
    started, so a queued run was left by a command that was killed, or is about to be claimed by
    a live one; claims are atomic, so either way it trains once. Stalled runs (a live worker whose
    progress has not moved for a long time: see --stalled) are left alone, with a notice, unless
    --stalled. A run another command's live worker holds is waited for.
    """
    from igx.cli.live import StopSignals

    check_counts(jobs, batch_seeds, threads_per_run)
    every = progress_every(progress)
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
                       others=others, stop=stop, progress_every=every)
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


resume_command.__doc__ = help_paragraphs(resume_command.__doc__)
