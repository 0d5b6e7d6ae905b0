"""The training loop a worker runs, against two small interfaces: a metric sink and a checkpointer.

Several runs of one group are trained together by one process (``train_group``): each run
keeps its own networks, optimisers, environments and generators; runs at the same point of
training take their updates together (`igx.agents.group`: one stacked pass for all of them),
and a seed's results do not depend on what else shares its process (tests/agents/test_together.py),
so a run can leave the group (stopped, deleted, taken over) while the others train on.
When a run is evaluated is decided in one place, `evaluation_due` (igx bench's projection counts
evaluations with it too). A sink that also has `progress` is told of every update (`UpdateProgress`:
the worker writes it to the run's log as one line).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Protocol

from igx.agents import spec
from igx.agents.config import CHECKPOINT_EVERY_UPDATES, frames_per_update, lockstep_key
from igx.agents.evaluate import EvalResult
from igx.agents.group import update_group
from igx.agents.trainer import Trainer
from igx.errors import ClaimLost


class MetricSink(Protocol):
    def metrics(self, frames: int, values: dict[str, float]) -> None: ...

    def evaluation(self, result: EvalResult) -> None: ...

    def flush(self) -> None: ...


class ProgressSink(MetricSink, Protocol):
    """A sink that also wants each update's progress (the worker's: it writes the run's log)."""

    def progress(self, update: "UpdateProgress") -> None: ...


@dataclass(frozen=True)
class UpdateProgress:
    """One update of one run, as its log line shows it: where it is, how fast it went, its losses."""

    updates: int
    frames: int
    frames_total: int
    frames_per_second: float | None  # this update's frames over its wall-clock time (stacked seeds share it)
    losses: dict[str, float]

    def line(self, last_eval: str = "-") -> str:
        """`update 12 frames 24576/1048576 (2.3%) 4102 frames/s loss/ppo_clip=0.0123 ... last eval 0.412`."""
        share = 100.0 * self.frames / self.frames_total if self.frames_total else 0.0
        rate = f"{self.frames_per_second:.0f}" if self.frames_per_second else "-"
        losses = " ".join(f"{key}={value:.4g}" for key, value in self.losses.items())
        return (f"update {self.updates} frames {self.frames}/{self.frames_total} ({share:.1f}%) {rate} frames/s"
                f"{' ' + losses if losses else ''} last eval {last_eval}")


def main_losses(values: dict[str, float]) -> dict[str, float]:
    """The loss terms of an update (`loss/...`, per stream `follower/loss/...`), in key order."""
    return {key: values[key] for key in sorted(values) if key.startswith("loss/") or "/loss/" in key}


def report_progress(run: "TrainingRun", values: dict[str, float], frames_before: int, seconds: float) -> None:
    progress = getattr(run.sink, "progress", None)  # sinks of tests and tools need not have one
    if progress is None:
        return
    trainer = run.trainer
    moved = trainer.frames - frames_before
    progress(UpdateProgress(updates=trainer.updates, frames=trainer.frames,
                            frames_total=trainer.settings.frames,
                            frames_per_second=moved / seconds if seconds > 0 else None,
                            losses=main_losses(values)))


class Checkpointer(Protocol):
    def load(self, apply: Callable[[dict], None]) -> bool: ...

    def save(self, state: dict, frames: int) -> None: ...


@dataclass(frozen=True)
class Requests:
    """What the worker's registry says between updates: runs to stop, runs no longer ours."""

    stop: frozenset[str] = frozenset()
    gone: frozenset[str] = frozenset()


FINISHED, INTERRUPTED, GONE = "finished", "interrupted", "gone"


@dataclass
class TrainingRun:
    """One run of a group as the loop trains it: its trainer and where its results go."""

    trainer: Trainer
    sink: MetricSink
    checkpointer: Checkpointer
    key: str = ""  # names the run to the worker (its run id)

    @property
    def done(self) -> bool:
        return self.trainer.frames >= self.trainer.settings.frames


def restore(run: TrainingRun) -> None:
    run.checkpointer.load(run.trainer.load_state_dict)


def checkpoint(run: TrainingRun) -> None:
    """The sink first: a checkpoint is never ahead of the registry (a crash right after it must
    not lose the metric rows of the updates it covers)."""
    run.sink.flush()
    run.checkpointer.save(run.trainer.state_dict(), run.trainer.frames)


def step_group(runs: list[TrainingRun]) -> list[TrainingRun]:
    """One update of the runs furthest behind, those at the same point of training together;
    runs ahead wait, so that a group resumed from checkpoints of different ages lines up.
    A run about to take its first update evaluates its initial network first (frame 0), here
    and not when it is restored: no stop, hence no checkpoint, falls between that evaluation and
    the first update, so a checkpoint at frame 0 always holds the evaluator's fresh state and a
    run resumed from it evaluates frame 0 to the same values.
    Returns the runs whose claim turned out to be gone while recording the update."""
    behind = min(m.trainer.frames for m in runs)
    gone = []
    for alike in in_lockstep([m for m in runs if m.trainer.frames == behind]):
        ready = []
        for run in alike:
            try:
                evaluate_if_due(run, behind)
                ready.append(run)
            except ClaimLost:
                gone.append(run)
        if not ready:
            continue
        started = time.perf_counter()  # for the log's frames/s only: nothing trained depends on it
        updated = update_group([m.trainer for m in ready])
        seconds = time.perf_counter() - started
        for run, values in zip(ready, updated):
            try:
                after_update(run, values, behind, seconds)
            except ClaimLost:
                gone.append(run)
    return gone


def in_lockstep(runs: list[TrainingRun]) -> list[list[TrainingRun]]:
    """Runs that can update together: same configuration (bar the seed, and on Minigrid the map:
    `lockstep_key`), frames and updates."""
    alike: dict[tuple, list[TrainingRun]] = {}
    for run in runs:
        trainer = run.trainer
        alike.setdefault((lockstep_key(trainer.config), trainer.frames, trainer.updates), []).append(run)
    return list(alike.values())


def evaluation_due(frames_before: int, frames_after: int, config: dict) -> bool:
    """The evaluation schedule, decided here only: whether a run of `config` is evaluated when its
    frame count goes from `frames_before` to `frames_after` (one update; both equal: no update yet).

    A run is evaluated
    - at frame 0, once: the initial network, before its first update, so that every curve starts
      at the origin, as the paper's do. A run resumed from a checkpoint at frames > 0 never sees
      frame 0 again; one restarted from scratch evaluates it again, to the same values (fresh
      evaluation envs and generator), which the registry's upsert on (run, frames) keeps once;
    - after every update that reaches or passes a multiple of `eval_every` (eval_every is
      rounded to whole updates, so the update lands on it);
    - after the update that reaches the frame budget `frames`, whether or not it is a multiple of
      eval_every, so the final policy is always evaluated. Frames move by whole updates, so this
      last point may lie past `frames`; every point is labelled with the trainer's real count.
    At most one evaluation per update, so no frame is evaluated twice."""
    if frames_after == 0:
        return True
    every, budget = config["eval_every"], config["frames"]
    return frames_after // every > frames_before // every or frames_before < budget <= frames_after


def evaluation_frames(config: dict) -> list[int]:
    """Every frame a run of `config` is evaluated at (`evaluation_due` over its updates, each of
    `frames_per_update` frames): e.g. frames 12288, eval_every 8192 -> [0, 8192, 12288].
    Walks the run's updates (512 for the paper's 2^20 frames)."""
    step = frames_per_update(spec.get_algorithm(config["algo"]), config)
    frames, budget = 0, config["frames"]
    points = [0] if evaluation_due(0, 0, config) else []
    while frames < budget:
        before, frames = frames, frames + step
        if evaluation_due(before, frames, config):
            points.append(frames)
    return points


def evaluate_if_due(run: TrainingRun, frames_before: int) -> None:
    """Evaluate `run` and record it when its frames moving from `frames_before` call for it."""
    trainer = run.trainer
    if evaluation_due(frames_before, trainer.frames, trainer.config):
        run.sink.evaluation(trainer.evaluate())


def after_update(run: TrainingRun, values: dict[str, float], frames_before: int, seconds: float = 0.0) -> None:
    """The update's progress and metrics, the evaluation when the schedule says so, the checkpoint.
    Progress is told first: the sink writes its line once the metric rows after it are recorded."""
    trainer = run.trainer
    report_progress(run, values, frames_before, seconds)
    run.sink.metrics(trainer.frames, values)
    evaluate_if_due(run, frames_before)
    if trainer.updates % CHECKPOINT_EVERY_UPDATES == 0 or run.done:
        checkpoint(run)


def train_group(runs: list[TrainingRun], should_stop: Callable[[], bool],
                 look: Callable[[], Requests] = Requests,
                 ended: Callable[[TrainingRun, str], None] = lambda run, outcome: None) -> dict[str, str]:
    """Train every run to its frame budget; each run's outcome by key: finished,
    interrupted (a stop of the whole worker, or of that run, after its checkpoint) or gone
    (its claim was taken away: nothing more is written or saved for it).

    Requests are looked at between updates, so one run can leave the group while the others
    train on; their results do not change (a seed's results do not depend on its group-mates).
    `ended(run, outcome)` is told the moment a run leaves, not when the group ends.
    """
    outcomes: dict[str, str] = {}

    def leave(run: TrainingRun, outcome: str) -> None:
        outcomes[run.key] = outcome
        ended(run, outcome)

    for run in runs:
        restore(run)
    while True:
        asked = look()
        stop_all = should_stop()
        for run in [m for m in runs if m.key not in outcomes]:
            for outcome in leaving(run, asked, stop_all).values():
                leave(run, outcome)
        pending = [m for m in runs if m.key not in outcomes]
        if not pending:
            return outcomes
        for run in step_group(pending):
            leave(run, GONE)


def leaving(run: TrainingRun, asked: Requests, stop_all: bool) -> dict[str, str]:
    """{key: outcome} when `run` leaves the group now, else {}."""
    if run.key in asked.gone:
        return {run.key: GONE}
    if run.done:
        return {run.key: FINISHED}
    if stop_all or run.key in asked.stop:
        try:
            checkpoint(run)
        except ClaimLost:
            return {run.key: GONE}
        return {run.key: INTERRUPTED}
    return {}
