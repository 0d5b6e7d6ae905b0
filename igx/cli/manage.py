"""`igx stop` and `igx rm`.

`igx rm` trusts no path from the registry: a row may have been edited (a shared PostgreSQL, a
copied registry file), so a run's directory is deleted only when it can be proven to be the run's
own (`run_folder`). Every run given is checked before anything is deleted; files go first, rows
last, so a deletion that fails leaves the row for the user to retry.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.choices import complete_run_id
from igx.cli.run import STORAGE_OPTION
from igx.errors import ConfigError

EXIT_DELETION_FAILED = 1


def stop_command(ids: list[str] = typer.Argument(..., autocompletion=complete_run_id,
                                                 help="Run ids (or unique prefixes) to stop.")) -> None:
    """Ask running workers to checkpoint and stop, and cancel queued runs; both become
    `interrupted` (resumable)."""
    from igx.runs.registry import Registry

    registry = Registry()
    full = registry.resolve_ids(list(ids))
    # queued ones first: one claimed meanwhile is running by the time request_stop looks
    cancelled = set(registry.cancel_queued(full))
    asked = set(registry.request_stop([run_id for run_id in full if run_id not in cancelled]))
    for run_id in full:
        if run_id in cancelled:
            output.notice(f"{run_id}: cancelled before it started"
                          f" (status interrupted; `igx resume {run_id}` starts it)")
        elif run_id in asked:
            output.notice(f"{run_id}: stop requested; the worker checkpoints within one update")
        else:
            output.notice(f"{run_id}: not running ({registry.get(run_id).status}); nothing to stop")


@dataclass(frozen=True)
class Deletion:
    """What `igx rm` deletes for one run besides its registry row."""

    run_id: str
    folders: list[Path]  # proven to be the run's own (run_folder)
    gif: Path | None  # its replay GIF, a regular file


def rm_command(
    ids: list[str] = typer.Argument(..., autocompletion=complete_run_id, help="Run ids (or unique prefixes) to delete."),
    yes: bool = typer.Option(False, "--yes", "-y", help="Do not ask for confirmation."),
    force: bool = typer.Option(False, "--force", help="Also delete runs that are running"
                               " (their workers stop training them at the next update)."),
    storage: Optional[Path] = STORAGE_OPTION,
) -> None:
    """Delete runs, their evaluations, metrics, checkpoints, logs and replay GIFs."""
    from igx.runs import storage as storage_roots
    from igx.runs.registry import Registry

    registry = Registry()
    runs = [registry.get(rid) for rid in registry.resolve_ids(list(ids))]
    running = [r for r in runs if r.status == "running"]
    if running and not force:
        names = ", ".join(r.id for r in running)
        raise ConfigError(f"runs {names} are running; `igx stop` them first or pass --force"
                          " (their workers stop training them at the next update)")
    registry.delete_runs([])  # deletes nothing: a read-only registry refuses here, before any file is gone
    root = storage_roots.resolve(storage)
    deletions = [plan_deletion(run, root) for run in runs]  # refuses before anything is deleted
    names = ", ".join(f"{r.id} ({r.name})" for r in runs)
    if not yes and not typer.confirm(f"delete {len(runs)} run(s): {names}?", err=True):
        output.notice("nothing deleted")
        raise typer.Exit(1)
    failures = [failure for failure in map(delete_files, deletions) if failure is not None]
    failed = {run_id for run_id, _ in failures}
    registry.delete_runs([d.run_id for d in deletions if d.run_id not in failed])
    report_deletion([r for r in running if r.id not in failed], len(runs) - len(failed), failures)


def report_deletion(running, deleted: int, failures: list[tuple[str, str]]) -> None:
    """What was deleted; one line per run whose files could not be, then exit 1 if any."""
    for run in running:
        output.notice(f"{run.id} was running: its worker stops training it at the next update")
    output.notice(f"deleted {deleted} run(s)")
    for run_id, problem in failures:
        output.error(f"{problem}; run {run_id} is kept in the registry: fix that and `igx rm {run_id}` again")
    if failures:
        raise typer.Exit(EXIT_DELETION_FAILED)


def plan_deletion(run, root: Path) -> Deletion:
    """The run's folders (each one named by its row, else `<root>/<id>`) and GIF; ConfigError
    (one line: run, path, why) for any folder that cannot be proven the run's own."""
    named = [Path(raw).parent for raw in (run.checkpoint, run.log_path) if raw]
    folders = [run_folder(run.id, folder, root) for folder in named or [root / run.id]]
    return Deletion(run.id, list(dict.fromkeys(f for f in folders if f is not None)), replay_gif(run.id))


def run_folder(run_id: str, folder: Path, root: Path) -> Path | None:
    """`folder`, if it is the run's own directory: an absolute path named exactly by the run id,
    directly inside the storage root (both resolved: no `..` or symlinked parent leads elsewhere),
    and not itself a symlink. None when it does not exist (nothing to delete: a storage that is
    gone need not be named). Otherwise ConfigError, and nothing is deleted."""

    def refuse(why: str) -> ConfigError:
        return ConfigError(f"not deleting {folder} for run {run_id}: {why}; nothing deleted")

    if not folder.is_absolute():
        raise refuse("the registry gives a relative path, which would be taken from the current directory")
    if folder.name != run_id:
        raise refuse("the folder is not named by the run id, so it is not the run's own")
    if folder.is_symlink():
        raise refuse("it is a symbolic link")
    if not folder.exists():
        return None
    if not folder.is_dir():
        raise refuse("it is not a directory")
    parent, storage_root = folder.parent.resolve(), root.resolve()
    if parent != storage_root:
        raise refuse(f"it is not in this command's storage {storage_root}: pass --storage {parent}"
                     " if the run's checkpoints were written there")
    return storage_root / run_id


def replay_gif(run_id: str) -> Path | None:
    """`igx replay`'s default output for the run, if it is a regular file (a symlink is left alone:
    whatever it points at is not igx's)."""
    from igx.runs import paths

    gif = paths.igx_home() / "figures" / f"{run_id}.gif"
    if gif.is_symlink():
        output.notice(f"leaving {gif} alone: it is a symbolic link, not igx's own file")
        return None
    return gif if gif.is_file() else None


def delete_files(deletion: Deletion) -> tuple[str, str] | None:
    """Delete the run's folders and GIF; (run id, one-line problem) if any of it fails."""
    for folder in deletion.folders:
        try:
            shutil.rmtree(folder)
        except OSError as exc:  # rmtree names the failing entry relative to the folder, if at all
            inside = f" ({exc.filename})" if exc.filename and str(exc.filename) != str(folder) else ""
            return deletion.run_id, f"cannot delete {folder}{inside}: {exc.strerror or exc}"
    if deletion.gif is not None:
        try:
            deletion.gif.unlink(missing_ok=True)
        except OSError as exc:
            return deletion.run_id, f"cannot delete {deletion.gif}: {exc.strerror or exc}"
    return None
