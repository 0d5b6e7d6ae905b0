"""`igx stop` and `igx rm`."""

from __future__ import annotations

import shutil
from pathlib import Path

import typer

from igx.cli import output
from igx.errors import ConfigError


def stop_command(ids: list[str] = typer.Argument(..., help="Run ids (or unique prefixes) to stop.")) -> None:
    """Ask running workers to checkpoint and stop; the runs become `interrupted` (resumable)."""
    from igx.runs.registry import Registry

    registry = Registry()
    full = registry.resolve_ids(list(ids))
    asked = set(registry.request_stop(full))
    for run_id in full:
        if run_id in asked:
            output.notice(f"{run_id}: stop requested; the worker checkpoints within one update")
        else:
            output.notice(f"{run_id}: not running ({registry.get(run_id).status}); nothing to stop")


def rm_command(
    ids: list[str] = typer.Argument(..., help="Run ids (or unique prefixes) to delete."),
    yes: bool = typer.Option(False, "--yes", "-y", help="Do not ask for confirmation."),
    force: bool = typer.Option(False, "--force", help="Also delete runs that are running (their workers will fail)."),
) -> None:
    """Delete runs, their evaluations, metrics, checkpoints and logs."""
    from igx.runs.paths import run_dir
    from igx.runs.registry import Registry

    registry = Registry()
    runs = [registry.get(rid) for rid in registry.resolve_ids(list(ids))]
    running = [r for r in runs if r.status == "running"]
    if running and not force:
        names = ", ".join(r.id for r in running)
        raise ConfigError(f"runs {names} are running; `igx stop` them first or pass --force")
    names = ", ".join(f"{r.id} ({r.name})" for r in runs)
    if not yes and not typer.confirm(f"delete {len(runs)} run(s): {names}?", err=True):
        output.notice("nothing deleted")
        raise typer.Exit(1)
    registry.delete_runs([r.id for r in runs])
    for run in runs:  # the checkpoint's folder: runs may live under another --storage
        folder = Path(run.checkpoint).parent if run.checkpoint else run_dir(run.id)
        shutil.rmtree(folder, ignore_errors=True)
    output.notice(f"deleted {len(runs)} run(s)")
