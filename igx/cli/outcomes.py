"""What a command does with each run it was asked for, and what came of them.

A command answers for every run it was asked for: those its own workers train, and those a live
worker of another igx command already holds (the same `igx run` typed twice), which it waits for.
It exits 0 only when all of them finished (`exit_code_for`).
"""

from __future__ import annotations

from igx.cli import output
from igx.cli.live import fetch
from igx.runs.records import RESUMABLE_STATUSES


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
