"""The training loop a worker runs, against two small interfaces: a metric sink and a checkpointer.

Several runs of one group are trained together by one process (``train_cohort``): each member
keeps its own networks, optimisers, environments and generators; members at the same point of
training take their updates together (`igx.agents.together`: one stacked pass for all of them),
and a seed's results do not depend on what else shares its process (tests/agents/test_together.py),
so a member can leave the batch (stopped, deleted, taken over) while the others train on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

from igx.agents.config import CHECKPOINT_EVERY_UPDATES, group_hash
from igx.agents.evaluate import EvalResult
from igx.agents.together import update_together
from igx.agents.trainer import Trainer
from igx.runs.records import ClaimLost  # a plain exception of the registry's records: no database here


class MetricSink(Protocol):
    def metrics(self, frames: int, values: dict[str, float]) -> None: ...

    def evaluation(self, result: EvalResult) -> None: ...

    def flush(self) -> None: ...


class Checkpointer(Protocol):
    def load(self, apply: Callable[[dict], None]) -> bool: ...

    def save(self, state: dict, frames: int) -> None: ...


@dataclass(frozen=True)
class Requests:
    """What the worker's registry says between updates: members to stop, members no longer ours."""

    stop: frozenset[str] = frozenset()
    gone: frozenset[str] = frozenset()


FINISHED, INTERRUPTED, GONE = "finished", "interrupted", "gone"


@dataclass
class Member:
    trainer: Trainer
    sink: MetricSink
    checkpointer: Checkpointer
    key: str = ""  # names the member to the worker (its run id)

    @property
    def done(self) -> bool:
        return self.trainer.frames >= int(self.trainer.config["frames"])


def restore(member: Member) -> None:
    member.checkpointer.load(member.trainer.load_state_dict)


def checkpoint(member: Member) -> None:
    """The sink first: a checkpoint is never ahead of the registry (a crash right after it must
    not lose the metric rows of the updates it covers)."""
    member.sink.flush()
    member.checkpointer.save(member.trainer.state_dict(), member.trainer.frames)


def step_together(members: list[Member]) -> list[Member]:
    """One update of the members furthest behind, those at the same point of training together;
    members ahead wait, so that a batch resumed from checkpoints of different ages lines up.
    Returns the members whose claim turned out to be gone while recording the update."""
    behind = min(m.trainer.frames for m in members)
    gone = []
    for cohort in in_step([m for m in members if m.trainer.frames == behind]):
        for member, values in zip(cohort, update_together([m.trainer for m in cohort])):
            try:
                after_update(member, values)
            except ClaimLost:
                gone.append(member)
    return gone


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
        checkpoint(member)


def train_cohort(members: list[Member], should_stop: Callable[[], bool],
                 look: Callable[[], Requests] = Requests,
                 ended: Callable[[Member, str], None] = lambda member, outcome: None) -> dict[str, str]:
    """Train every member to its frame budget; each member's outcome by key: finished,
    interrupted (a stop of the whole worker, or of that member, after its checkpoint) or gone
    (its claim was taken away: nothing more is written or saved for it).

    Requests are looked at between updates, so one member can leave the batch while the others
    train on; their results do not change (a seed's results do not depend on its batch-mates).
    `ended(member, outcome)` is told the moment a member leaves, not when the batch ends.
    """
    outcomes: dict[str, str] = {}

    def leave(member: Member, outcome: str) -> None:
        outcomes[member.key] = outcome
        ended(member, outcome)

    for member in members:
        restore(member)
    while True:
        asked = look()
        stop_all = should_stop()
        for member in [m for m in members if m.key not in outcomes]:
            for outcome in leaving(member, asked, stop_all).values():
                leave(member, outcome)
        pending = [m for m in members if m.key not in outcomes]
        if not pending:
            return outcomes
        for member in step_together(pending):
            leave(member, GONE)


def leaving(member: Member, asked: Requests, stop_all: bool) -> dict[str, str]:
    """{key: outcome} when `member` leaves the batch now, else {}."""
    if member.key in asked.gone:
        return {member.key: GONE}
    if member.done:
        return {member.key: FINISHED}
    if stop_all or member.key in asked.stop:
        try:
            checkpoint(member)
        except ClaimLost:
            return {member.key: GONE}
        return {member.key: INTERRUPTED}
    return {}
