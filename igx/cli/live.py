"""The live display of a sweep: one Rich table on stderr, a row per run, until every worker exits."""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field

from rich.live import Live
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
        table = Table(title="igx run", title_justify="left", expand=False)
        for column in ("id", "name", "status", "frames", "frames/s", "last eval", "ETA"):
            table.add_column(column, justify="right" if column in ("frames", "frames/s", "last eval", "ETA") else "left")
        for run in runs:
            rate = self.rates.setdefault(run.id, Rate())
            rate.observe(run.frames, run.status)
            eta = (run.frames_total - run.frames) / rate.value if rate.value else None
            table.add_row(run.id, run.name, styled(run.status), output.fmt_frames(run.frames, run.frames_total),
                          f"{rate.value:,.0f}" if rate.value else "-", output.fmt_return(run.last_eval_return),
                          output.fmt_duration(eta) if run.status == "running" else "-")
        return table


STYLES = {"finished": "green", "failed": "red", "lost": "red", "interrupted": "yellow", "running": "cyan"}


def styled(status: str) -> str:
    style = STYLES.get(status)
    return f"[{style}]{status}[/{style}]" if style else status


def fetch(registry, run_ids: list[str]):
    return [registry.get(rid) for rid in run_ids]


def watch(registry, executor, run_ids: list[str]) -> int | None:
    """Show progress until the workers exit; returns the signal number that stopped us, if any."""
    received: list[int] = []

    def on_signal(signum, _frame):
        received.append(signum)
        executor.forward(signum)  # workers checkpoint, mark themselves interrupted and exit

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    progress = Progress(run_ids)
    try:
        with Live(progress.table(fetch(registry, run_ids)), console=output.stderr,
                  refresh_per_second=4, transient=False) as live:
            while executor.running():
                time.sleep(REFRESH_SECONDS)
                live.update(progress.table(fetch(registry, run_ids)))
            executor.wait()
            live.update(progress.table(fetch(registry, run_ids)))
        output.stderr.print()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return received[0] if received else None
