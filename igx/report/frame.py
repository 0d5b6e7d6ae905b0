"""Registry -> tidy DataFrame: one row per evaluation point of every run that counts.

Read only through the registry's public API (`list_runs`, `evaluations_for`), so the same code
serves SQLite and PostgreSQL and a read-only registry.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import pandas as pd

COLUMNS = ("run_id", "group", "env", "algo", "seed", "status", "frames_total", "created_at",
           "frames", "return_mean", "return_std", "success_rate", "episodes")
FINISHED = ("finished",)
IN_PROGRESS = ("running", "interrupted", "lost")  # their points so far, with --include-running
ID_CHUNK = 900  # ids per query: below every database's limit on bound parameters


@dataclass(frozen=True)
class Selection:
    """The evaluation points of the runs that count, and what was left out (for the notes)."""

    frame: pd.DataFrame
    runs_without_points: tuple[str, ...] = ()  # names of counted runs with no evaluation yet
    left_out: dict[str, int] = field(default_factory=dict)  # status -> runs not counted
    frames_at: int | None = None
    configs: dict[str, dict] = field(default_factory=dict)  # group -> its configuration (without the seed)

    @property
    def empty(self) -> bool:
        return self.frame.empty


def counted_statuses(include_running: bool) -> tuple[str, ...]:
    return FINISHED + IN_PROGRESS if include_running else FINISHED


def load_frame(registry, *, envs: list[str] | None = None, algos: list[str] | None = None,
               groups: list[str] | None = None, include_running: bool = False,
               frames_at: int | None = None) -> Selection:
    """The tidy frame of the runs matching the filters (None: no filter).

    Finished runs count by default; `include_running` adds running, interrupted and lost ones.
    `groups` keeps only those configuration groups.
    `frames_at` keeps only evaluation points at frames <= it.
    """
    runs = registry.list_runs(env=_single(envs), algo=_single(algos), group=_single(groups), limit=None)
    runs = [r for r in runs if (envs is None or r.env in envs) and (algos is None or r.algo in algos)
            and (groups is None or r.group in groups)]
    statuses = counted_statuses(include_running)
    counted = [r for r in runs if r.status in statuses]
    left_out = dict(Counter(r.status for r in runs if r.status not in statuses))
    points = evaluations_of(registry, [r.id for r in counted])
    records = []
    for run in counted:
        for point in points[run.id]:
            if frames_at is None or point.frames <= frames_at:
                records.append((run.id, run.group, run.env, run.algo, run.seed, run.status,
                                run.frames_total, run.created_at, point.frames, point.return_mean,
                                point.return_std, point.success_rate, point.episodes))
    frame = pd.DataFrame.from_records(records, columns=list(COLUMNS))
    with_points = set(frame["run_id"]) if records else set()
    empty = tuple(sorted(r.name for r in counted if r.id not in with_points))
    configs = {r.group: {k: v for k, v in r.config.items() if k != "seed"} for r in counted}
    return Selection(frame, empty, left_out, frames_at, configs)


def _single(names: list[str] | None) -> str | None:
    """A one-name filter the database can apply itself; longer lists are applied after reading."""
    return names[0] if names is not None and len(names) == 1 else None


def evaluations_of(registry, run_ids: list[str]) -> dict:
    """`registry.evaluations_for` in chunks, so thousands of runs stay within parameter limits."""
    found: dict = {}
    for start in range(0, len(run_ids), ID_CHUNK):
        found.update(registry.evaluations_for(run_ids[start:start + ID_CHUNK]))
    return found
