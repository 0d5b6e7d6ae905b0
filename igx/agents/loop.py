"""The training loop a worker runs, against two small interfaces: a metric sink and a checkpointer.

Several runs of one group can be trained in lockstep by one process (``train_cohort``): each
member keeps its own networks, optimisers, environments and generators, so a seed's results do not
depend on what else shares its process.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

from igx.agents.config import CHECKPOINT_EVERY_UPDATES
from igx.agents.evaluate import EvalResult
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


def step(member: Member) -> None:
    """One update, its metrics, and the evaluation when the frame schedule says so."""
    trainer = member.trainer
    values = trainer.update()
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
        for member in pending:
            step(member)
