"""`igx logs ID [-f]`: print a run's log, or follow it (like `tail -f`) until the run ends.

The log is the file its worker writes (igx.runs.worker): who claimed the run, one line per update
(frames, frames/s, losses, last evaluation), every evaluation and checkpoint, how it ended. Its
path comes from the registry (`igx show` prints it), so a run trained under --storage is found too.
"""

from __future__ import annotations

import codecs
import sys
import time
from pathlib import Path

import typer

from igx.cli import output
from igx.cli.choices import complete_run_id

POLL_SECONDS = 0.5
GOING_ON = ("queued", "running")  # what -f waits through; any other status has ended the run


def logs_command(
    run_id: str = typer.Argument(..., autocompletion=complete_run_id, help="Run id or unique prefix."),
    follow: bool = typer.Option(False, "--follow", "-f",
                                help="Keep printing what the worker writes, until the run is neither queued nor"
                                     " running (then exit 0); a queued run's log is waited for."),
) -> None:
    """Print a run's log: its claims, one line per update (frames/total, frames/s, the update's
    losses, last evaluation), evaluations, checkpoints and how it ended."""
    from igx.runs.registry import Registry

    registry = Registry()
    run = registry.get(run_id)  # an unknown id: one line, exit 2 (igx.cli.guarded)
    try:
        code = follow_log(registry, run) if follow else print_log(run)
    except KeyboardInterrupt:
        code = 130
    raise typer.Exit(code)


def print_log(run) -> int:
    if not run.log_path:
        output.notice(f"{run.name} ({run.id}) has no log yet: it is {run.status} and no worker has claimed it"
                      f" (`igx logs -f {run.id}` waits for one)")
        return 0
    reader = LogReader()
    if not reader.read(run.log_path):
        output.error(f"the log of {run.name} ({run.id}), {run.log_path}, is not on this machine (or was deleted)")
        return 1
    return 0


def follow_log(registry, run) -> int:
    """Print the log as it grows; 0 once the run has ended and what was written by then is printed."""
    from igx.errors import UnknownRun

    reader, waiting_said = LogReader(), False
    while True:
        try:
            run = registry.get(run.id)  # first the status, then the file: no line before the end is missed
        except UnknownRun:
            output.notice(f"{run.name} ({run.id}) was deleted (igx rm)")
            return 0
        if run.log_path:
            reader.read(run.log_path)
        elif not waiting_said:
            output.notice(f"{run.name} ({run.id}) has no log yet ({run.status}): waiting for a worker to claim it")
            waiting_said = True
        if run.status not in GOING_ON:
            time.sleep(POLL_SECONDS)  # the worker logs how a run ended just after recording it
            if run.log_path:
                reader.read(run.log_path)
            return 0
        time.sleep(POLL_SECONDS)


class LogReader:
    """Prints what was added to a log file since the last read; starts over when the run's log
    path changes (resumed under another --storage) or the file shrinks."""

    def __init__(self):
        self.path: str | None = None
        self.offset = 0
        self.decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")

    def read(self, path: str) -> bool:
        """False when the file is not there."""
        if path != self.path:
            if self.path is not None:
                output.notice(f"the run's log is now {path}")
            self.path, self.offset = path, 0
            self.decoder.reset()
        try:
            with open(Path(path), "rb") as handle:
                handle.seek(0, 2)
                if handle.tell() < self.offset:  # replaced by a shorter file: read it from its start
                    self.offset = 0
                handle.seek(self.offset)
                data = handle.read()
        except FileNotFoundError:
            return False
        self.offset += len(data)
        if data:
            sys.stdout.write(self.decoder.decode(data))
            sys.stdout.flush()
        return True
