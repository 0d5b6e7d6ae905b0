"""The training loop a worker runs, against two small interfaces: a metric sink and a checkpointer.

Several runs of one group are trained together by one process (``train_cohort``): each member
keeps its own networks, optimisers, environments and generators; members at the same point of
training take their updates together (`igx.agents.together`: one stacked pass for all of them),
and a seed's results do not depend on what else shares its process (tests/agents/test_together.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

from igx.agents.config import CHECKPOINT_EVERY_UPDATES, group_hash
from igx.agents.evaluate import EvalResult
from igx.agents.together import update_together
from igx.agents.trainer import Trainer


class MetricSink(Protocol):
    def metrics(self, frames: int, values: dict[str, float]) -> None: ...

    def evaluation(self, result: EvalResult) -> None: ...


class Checkpointer(Protocol):
    def load(self) -> dict | None: ...

    def save(self, state: dict, frames: int) -> None: ...


@dataclass
class Member:
    trainer: Trainer
    sink: MetricSink
    checkpointer: Checkpointer

    @property
    def done(self) -> bool:
        return self.trainer.frames >= int(self.trainer.config["frames"])


def restore(member: Member) -> None:
    state = member.checkpointer.load()
    if state is not None:
        member.trainer.load_state_dict(state)


def step_together(members: list[Member]) -> None:
    """One update of the members furthest behind, those at the same point of training together;
    members ahead wait, so that a batch resumed from checkpoints of different ages lines up."""
    behind = min(m.trainer.frames for m in members)
    for cohort in in_step([m for m in members if m.trainer.frames == behind]):
        for member, values in zip(cohort, update_together([m.trainer for m in cohort])):
            after_update(member, values)


def in_step(members: list[Member]) -> list[list[Member]]:
    """Members that can update together: same configuration (bar the seed), frames and updates."""
    cohorts: dict[tuple, list[Member]] = {}
    for member in members:
        trainer = member.trainer
        cohorts.setdefault((group_hash(trainer.config), trainer.frames, trainer.updates), []).append(member)
    return list(cohorts.values())


def after_update(member: Member, values: dict[str, float]) -> None:
    """The update's metrics, the evaluation when the frame schedule says so, the checkpoint."""
    trainer = member.trainer
    member.sink.metrics(trainer.frames, values)
    if trainer.frames % int(trainer.config["eval_every"]) == 0:
        member.sink.evaluation(trainer.evaluate())
    if trainer.updates % CHECKPOINT_EVERY_UPDATES == 0 or member.done:
        member.checkpointer.save(trainer.state_dict(), trainer.frames)


def train_cohort(members: list[Member], should_stop: Callable[[], bool]) -> str:
    """Train every member to its frame budget; 'finished', or 'interrupted' after a stop request.

    A stop request is honoured between updates: every unfinished member checkpoints first, so
    the run resumes exactly where it stopped.
    """
    for member in members:
        restore(member)
    while True:
        pending = [m for m in members if not m.done]
        if not pending:
            return "finished"
        if should_stop():
            for member in pending:
                member.checkpointer.save(member.trainer.state_dict(), member.trainer.frames)
            return "interrupted"
        step_together(pending)
