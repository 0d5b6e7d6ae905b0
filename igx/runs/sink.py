"""The `MetricSink` a worker gives the trainer: batched metric rows and evaluations in the registry."""

from __future__ import annotations

import logging
import os
import time

from igx.runs.records import Evaluation

FLUSH_SECONDS = 2.0
# How often a worker writes the metric rows it buffers (seconds): longer means fewer transactions
# on a crowded registry. A checkpoint and an evaluation always write them first, whatever this is.
FLUSH_SECONDS_ENV = "IGX_METRIC_FLUSH_SECONDS"


def flush_seconds() -> float:
    try:
        return max(0.0, float(os.environ.get(FLUSH_SECONDS_ENV, FLUSH_SECONDS)))
    except ValueError:
        return FLUSH_SECONDS


class RegistrySink:
    """Buffers metric rows and writes them in short transactions (at most every FLUSH_SECONDS,
    and at every evaluation and checkpoint), so many workers can share one SQLite file."""

    def __init__(self, registry, run_id: str, log: logging.Logger, last_eval_return: float | None = None):
        self.registry = registry
        self.run_id = run_id
        self.log = log
        self.pending: list[tuple[str, int, float]] = []
        # Progress lines wait for the flush that records their updates' rows: a worker whose claim
        # is gone (the flush raises ClaimLost) writes no more lines to the run's log than rows.
        self.lines: list[str] = []
        self.last_eval = "-" if last_eval_return is None else f"{last_eval_return:.4f}"
        self.frames = 0
        self.last_flush = time.monotonic()
        self.period = flush_seconds()

    def metrics(self, frames: int, values: dict[str, float]) -> None:
        self.frames = frames
        self.pending.extend((key, frames, float(value)) for key, value in values.items())
        if time.monotonic() - self.last_flush >= self.period:
            self.flush()

    def progress(self, update) -> None:
        """One update's line for the run's log (igx.agents.loop.UpdateProgress), written at the next flush."""
        self.lines.append(update.line(self.last_eval))

    def evaluation(self, result) -> None:
        row = Evaluation(run_id=self.run_id, frames=result.frames, return_mean=result.return_mean,
                         return_std=result.return_std, episode_length_mean=result.episode_length_mean,
                         success_rate=result.success_rate, episodes=result.episodes)
        self.flush()
        self.registry.add_evaluations(self.run_id, [row])
        self.last_eval = f"{result.return_mean:.4f} at {result.frames}"
        self.log.info("eval frames=%d return=%.4f success=%.3f", result.frames, result.return_mean, result.success_rate)

    def flush(self) -> None:
        if self.pending:
            self.registry.add_metrics(self.run_id, self.pending)
            self.pending = []
        self.registry.update_progress(self.run_id, frames=self.frames)
        self.last_flush = time.monotonic()
        for line in self.lines:
            self.log.info("%s", line)
        self.lines = []
