"""What the registry hands out: frozen dataclasses, never database rows.

Datetimes are timezone-aware UTC. `to_json` gives the stable keys `igx ls/show --json` print.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime, timezone

from igx.errors import ClaimLost, IgxError  # ClaimLost: re-exported, runs code imports it from here
from igx.runs import liveness

# `lost` and `stalled` are effective statuses of a `running` row (see liveness.py): `lost`, its
# owner is gone; `stalled`, its owner is alive but its training has not moved for a long time.
STATUSES = ("queued", "running", "stalled", "finished", "failed", "interrupted", "lost")
ENDED_STATUSES = ("finished", "failed", "interrupted")  # these set finished_at
RESUMABLE_STATUSES = ("interrupted", "failed", "lost")  # `igx resume --stalled` adds stalled


def parse_statuses(status: str | Iterable[str] | None) -> set[str] | None:
    """A status filter as a set (None: no filter); IgxError names an unknown status."""
    if status is None:
        return None
    wanted = {status} if isinstance(status, str) else set(status)
    unknown = sorted(wanted - set(STATUSES))
    if unknown:
        raise IgxError(f"unknown run status {unknown[0]!r} (one of {', '.join(STATUSES)})")
    return wanted


def iso_utc(moment: datetime | None) -> str | None:
    """ISO 8601 in UTC with a `Z` suffix (`2024-05-01T12:00:00.123456Z`), None stays None."""
    if moment is None:
        return None
    return moment.astimezone(timezone.utc).replace(tzinfo=None).isoformat() + "Z"


def run_name(env: str, algo: str, seed: int) -> str:
    """The readable name `{env}__{algo}__s{seed}`; not unique, groups differ in their config."""
    return f"{env}__{algo}__s{seed}"


@dataclass(frozen=True)
class Run:
    id: str
    name: str
    group: str
    algo: str
    env: str
    seed: int
    status: str  # the effective status: a running run whose owner is gone reads `lost`
    frames: int
    frames_total: int
    last_eval_return: float | None
    config: dict
    created_at: datetime
    updated_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    heartbeat_at: datetime | None
    host: str | None
    pid: int | None
    pid_start_time: float | None
    checkpoint: str | None
    checkpoint_sha256: str | None
    log_path: str | None
    error: str | None
    attempts: int
    stop_requested: bool
    checkpoint_frames: int | None = None  # frames the recorded checkpoint was taken at
    claim_token: str | None = None  # set while claimed: the fence of every write for the run
    boot_id: str | None = None
    pid_namespace: str | None = None
    progress_at: datetime | None = None  # when its frames last moved (the database's clock)
    stall_after: float | None = None  # seconds its progress may stand still (liveness.py)

    def to_json(self) -> dict:
        """The `igx ls --json` object."""
        return {
            "id": self.id,
            "name": self.name,
            "group": self.group,
            "algo": self.algo,
            "env": self.env,
            "seed": self.seed,
            "status": self.status,
            "frames": self.frames,
            "frames_total": self.frames_total,
            "last_eval_return": self.last_eval_return,
            "created_at": iso_utc(self.created_at),
            "updated_at": iso_utc(self.updated_at),
            "started_at": iso_utc(self.started_at),
            "finished_at": iso_utc(self.finished_at),
            "heartbeat_at": iso_utc(self.heartbeat_at),
            "host": self.host,
            "pid": self.pid,
            "attempts": self.attempts,
        }


@dataclass(frozen=True)
class Evaluation:
    run_id: str
    frames: int
    return_mean: float
    return_std: float
    episode_length_mean: float
    success_rate: float
    episodes: int

    def to_json(self) -> dict:
        return {
            "frames": self.frames,
            "return_mean": self.return_mean,
            "return_std": self.return_std,
            "episode_length_mean": self.episode_length_mean,
            "success_rate": self.success_rate,
            "episodes": self.episodes,
        }


@dataclass(frozen=True)
class StatusEvent:
    run_id: str
    status: str
    at: datetime
    message: str | None


@dataclass(frozen=True)
class NewRun:
    """A run to enqueue; `group` is the config hash without the seed."""

    group: str
    algo: str
    env: str
    seed: int
    frames_total: int
    config: dict


@dataclass(frozen=True)
class WorkerIdentity:
    """Who owns a running run: pids are reused, so the process start time is part of the name."""

    host: str
    pid: int
    pid_start_time: float
    boot_id: str | None = None  # with the pid namespace: is a reader on the same machine as us?
    pid_namespace: str | None = None

    @classmethod
    def current(cls) -> "WorkerIdentity":
        pid = os.getpid()
        started = liveness.process_start_time(pid)
        if started is None:  # a platform without /proc or ps: the pid alone identifies us
            started = 0.0
        return cls(host=liveness.current_host(), pid=pid, pid_start_time=started,
                   boot_id=liveness.current_boot_id(), pid_namespace=liveness.current_pid_namespace())

    @property
    def owner_columns(self) -> dict:
        """The `runs` columns that name this worker as a run's owner."""
        return dict(host=self.host, pid=self.pid, pid_start_time=self.pid_start_time,
                    boot_id=self.boot_id, pid_namespace=self.pid_namespace)
