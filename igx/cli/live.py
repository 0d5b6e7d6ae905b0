"""The live display of a sweep: one Rich table on stderr, a row per run, until every worker of the
command has exited and no run of it is still running under another command's worker.

A stderr that is no terminal (nohup, slurm, a redirect) gets no live table, which would show
nothing until the end, but one plain line per run every `progress_every` seconds
(`ProgressLines`), then the final table. The table fits an 80-column terminal: run names fold
onto further lines rather than being cut.

Registry strings (names, statuses) are escaped before they go into Rich cells: a `[` in them is
text, not markup.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field

from rich import box
from rich.live import Live
from rich.markup import escape
from rich.table import Table

from igx.cli import output

REFRESH_SECONDS = 0.5


@dataclass
class Rate:
    """frames/s of one run, measured by the display between its own polls."""

    first_frames: int | None = None
    first_time: float = 0.0
    value: float | None = None

    def observe(self, frames: int, status: str) -> None:
        now = time.monotonic()
        if status != "running":
            return
        if self.first_frames is None or frames < self.first_frames:
            self.first_frames, self.first_time = frames, now
        elif now > self.first_time and frames > self.first_frames:
            self.value = (frames - self.first_frames) / (now - self.first_time)


@dataclass
class Progress:
    run_ids: list[str]
    rates: dict[str, Rate] = field(default_factory=dict)

    def table(self, runs) -> Table:
        table = Table(title="igx run", title_justify="left", expand=False, box=box.SIMPLE_HEAD, show_edge=False,
                      pad_edge=False, collapse_padding=True)
        table.add_column("id", no_wrap=True)
        table.add_column("name", overflow="fold")  # the one long column: folded onto more lines, never cut
        table.add_column("status", no_wrap=True)
        for column in ("frames", "frames/s", "last eval", "ETA"):
            table.add_column(column, justify="right", no_wrap=True)
        for run in runs:
            rate = self.rates.setdefault(run.id, Rate())
            rate.observe(run.frames, run.status)
            eta = (run.frames_total - run.frames) / rate.value if rate.value else None
            table.add_row(escape(run.id), escape(run.name), styled(run.status),
                          output.fmt_frames(run.frames, run.frames_total),
                          f"{rate.value:,.0f}" if rate.value else "-", output.fmt_return(run.last_eval_return),
                          output.fmt_duration(eta) if run.status == "running" else "-")
        return table


STYLES = {"finished": "green", "failed": "red", "lost": "red", "interrupted": "yellow", "running": "cyan",
          "stalled": "magenta"}


def styled(status: str) -> str:
    """The status as Rich markup: its colour around its escaped text."""
    style = STYLES.get(status)
    text = escape(status)
    return f"[{style}]{text}[/{style}]" if style else text


def fetch(registry, run_ids: list[str]):
    """The runs that still exist: one deleted while the command runs (`igx rm --force`) drops out."""
    from igx.errors import UnknownRun

    found = []
    for run_id in run_ids:
        try:
            found.append(registry.get(run_id))
        except UnknownRun:
            pass
    return found


class StopSignals:
    """SIGINT/SIGTERM, caught from before a command queues anything until it ends: a signal is
    recorded and passed to the command's workers (they checkpoint, mark their runs interrupted and
    exit), and the command then ends with 128 + its number, never with runs of its own left queued."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: list[int] = []
        self.executor = None
        self.previous: dict = {}

    def __enter__(self) -> "StopSignals":
        self.previous = {s: signal.signal(s, self.on_signal) for s in self.SIGNALS}
        return self

    def __exit__(self, *_exc) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)

    def on_signal(self, signum, _frame) -> None:
        self.received.append(signum)
        if self.executor is not None:
            self.executor.forward(signum)

    def attach(self, executor) -> None:
        """Pass signals to `executor` from now on, and the one already received, if any; installs
        the handlers again, since starting Ray may have replaced them."""
        for signum in self.SIGNALS:
            signal.signal(signum, self.on_signal)
        self.executor = executor
        if self.received:
            executor.forward(self.received[0])


def waiting_for_others(runs) -> bool:
    """Once this command's workers have exited, a run still `running` (effective status: its
    worker is alive and moving) is another command's: wait for it. Lost and stalled ones end the wait."""
    return any(run.status == "running" for run in runs)


def watch(registry, executor, run_ids: list[str], stop: StopSignals, progress_every: float = 0.0) -> None:
    """Show progress until the workers exit and no run of `run_ids` is held by another command's
    live worker. A signal (see `stop`) ends the wait for those at once: their runs are not ours.
    On a terminal a live table; elsewhere plain lines every `progress_every` seconds (0: none)."""
    progress = Progress(run_ids)
    if not output.stderr.is_terminal:
        lines = ProgressLines(progress_every)
        wait_for_workers(registry, executor, run_ids, stop, lines.show)
        output.stderr.print(progress.table(fetch(registry, run_ids)))
        return
    with Live(progress.table(fetch(registry, run_ids)), console=output.stderr,
              refresh_per_second=4, transient=False) as live:
        wait_for_workers(registry, executor, run_ids, stop, lambda runs: live.update(progress.table(runs)))
        live.update(progress.table(fetch(registry, run_ids)))
    output.stderr.print()


def wait_for_workers(registry, executor, run_ids: list[str], stop: StopSignals, show) -> None:
    """Poll until this command's workers exited and no run is another's to wait for; `show(runs)` each poll."""
    while True:
        ours = executor.running()
        runs = fetch(registry, run_ids)  # read after `running()`: an exited worker's last writes
        show(runs)
        if not ours and (stop.received or not waiting_for_others(runs)):
            break
        time.sleep(REFRESH_SECONDS)
    executor.wait()


class ProgressLines:
    """Plain lines every `every` seconds (0: never): what a log file of a long sweep (nohup, slurm)
    needs to show it is alive, where a live table would print only at the end. Each round has a
    line for every running run, moving or not, and for every other run whose line changed (a
    queued or ended run is not repeated: a 720-run grid would bury the running ones)."""

    def __init__(self, every: float):
        self.every = every
        self.next_at = time.monotonic() + every
        self.shown: dict[str, str] = {}

    def show(self, runs) -> None:
        if not self.every or time.monotonic() < self.next_at:
            return
        self.next_at = time.monotonic() + self.every
        for run in runs:
            line = progress_line(run)
            if run.status == "running" or self.shown.get(run.id) != line:
                output.stderr.print(line, markup=False, highlight=False, soft_wrap=True)
            self.shown[run.id] = line


def progress_line(run) -> str:
    """`name frames/total status last-eval`, e.g. `late_explore__ppo__s0 16384/65536 running 0.412`."""
    return f"{run.name} {run.frames}/{run.frames_total} {run.status} {output.fmt_return(run.last_eval_return)}"
