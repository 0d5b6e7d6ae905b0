"""The registry's tables (SQLAlchemy Core, private to igx/runs) and row -> record conversion.

This module describes the *current* schema (`migrations.py` brings older databases up to it) and
holds the row-level pieces the registry's transactions share: row <-> record conversion, id
resolution, small reads and inserts. Types are the portable ones, so the same tables exist on
SQLite and PostgreSQL.
"""

from __future__ import annotations

import secrets
from datetime import datetime, timezone
from typing import Any

import sqlalchemy as sa
from sqlalchemy.engine import Connection, RowMapping

from igx.errors import UnknownRun

from igx.runs.liveness import heartbeat_is_lost, progress_is_stalled
from igx.runs.records import Evaluation, NewRun, Run, StatusEvent, run_name


class UTCDateTime(sa.TypeDecorator):
    """Stores naive UTC, returns aware UTC.

    SQLite has no time zones and PostgreSQL's `timestamptz` would convert to the session's zone;
    naive UTC on the way in and `tzinfo=utc` on the way out behaves the same on both.
    """

    impl = sa.DateTime
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("registry datetimes must be timezone-aware")
        return value.astimezone(timezone.utc).replace(tzinfo=None)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        return None if value is None else value.replace(tzinfo=timezone.utc)


metadata = sa.MetaData()

RUN_ID = sa.String(16)
CASCADE_TO_RUN = dict(ondelete="CASCADE")

meta = sa.Table(
    "igx_meta",
    metadata,
    sa.Column("key", sa.String(64), primary_key=True),
    sa.Column("value", sa.Text, nullable=False),
)

runs = sa.Table(
    "runs",
    metadata,
    sa.Column("id", RUN_ID, primary_key=True),
    sa.Column("name", sa.String(255), nullable=False),
    sa.Column("group_hash", sa.String(64), nullable=False),
    sa.Column("algo", sa.String(128), nullable=False),
    sa.Column("env", sa.String(255), nullable=False),
    sa.Column("seed", sa.Integer, nullable=False),
    sa.Column("status", sa.String(16), nullable=False),
    sa.Column("frames", sa.BigInteger, nullable=False, default=0),
    sa.Column("frames_total", sa.BigInteger, nullable=False),
    sa.Column("last_eval_return", sa.Float, nullable=True),
    sa.Column("config_json", sa.JSON, nullable=False),
    sa.Column("created_at", UTCDateTime, nullable=False),
    sa.Column("updated_at", UTCDateTime, nullable=False),
    sa.Column("started_at", UTCDateTime),
    sa.Column("finished_at", UTCDateTime),
    sa.Column("heartbeat_at", UTCDateTime),
    sa.Column("host", sa.String(255)),
    sa.Column("pid", sa.Integer),
    sa.Column("pid_start_time", sa.Float),
    sa.Column("checkpoint_path", sa.Text),
    sa.Column("checkpoint_sha256", sa.String(64)),
    sa.Column("checkpoint_frames", sa.BigInteger),
    sa.Column("log_path", sa.Text),
    sa.Column("error", sa.Text),
    sa.Column("attempts", sa.Integer, nullable=False, default=0),
    sa.Column("stop_requested", sa.Boolean, nullable=False, default=False),
    sa.Column("claim_token", sa.String(64)),
    # schema version 2: the owner's machine identity, and when its progress last moved
    sa.Column("boot_id", sa.String(64)),
    sa.Column("pid_namespace", sa.String(64)),
    sa.Column("progress_at", UTCDateTime),
    sa.Column("stall_after", sa.Float),
    sa.UniqueConstraint("group_hash", "seed", name="uq_runs_group_seed"),
    # What `igx ls` filters and sorts on, and what `claim` and `mark_lost` scan.
    sa.Index("ix_runs_status_created", "status", "created_at"),
    sa.Index("ix_runs_created", "created_at"),
    sa.Index("ix_runs_algo", "algo"),
    sa.Index("ix_runs_env", "env"),
)

status_events = sa.Table(
    "status_events",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
    sa.Column("run_id", RUN_ID, sa.ForeignKey("runs.id", **CASCADE_TO_RUN), nullable=False),
    sa.Column("status", sa.String(16), nullable=False),
    sa.Column("at", UTCDateTime, nullable=False),
    sa.Column("message", sa.Text),
    sa.Index("ix_status_events_run", "run_id", "at"),
)

evaluations = sa.Table(
    "evaluations",
    metadata,
    sa.Column("run_id", RUN_ID, sa.ForeignKey("runs.id", **CASCADE_TO_RUN), primary_key=True),
    sa.Column("frames", sa.BigInteger, primary_key=True),
    sa.Column("return_mean", sa.Float, nullable=False),
    sa.Column("return_std", sa.Float, nullable=False),
    sa.Column("episode_length_mean", sa.Float, nullable=False),
    sa.Column("success_rate", sa.Float, nullable=False),
    sa.Column("episodes", sa.Integer, nullable=False),
)

metrics = sa.Table(
    "metrics",
    metadata,
    sa.Column("run_id", RUN_ID, sa.ForeignKey("runs.id", **CASCADE_TO_RUN), primary_key=True),
    sa.Column("key", sa.String(255), primary_key=True),
    sa.Column("frames", sa.BigInteger, primary_key=True),
    sa.Column("value", sa.Float, nullable=True),  # SQLite stores a NaN (a diverged loss) as NULL
)

# schema version 3: what people write on runs to find them again. A tag is one value per (run, key),
# set and removed by `igx tag`; a note is appended by `igx note` and never rewritten. Both live
# outside `runs`, so writing them never touches a row a worker is updating under its claim.
run_tags = sa.Table(
    "run_tags",
    metadata,
    sa.Column("run_id", RUN_ID, sa.ForeignKey("runs.id", **CASCADE_TO_RUN), primary_key=True),
    sa.Column("key", sa.String(64), primary_key=True),
    sa.Column("value", sa.Text, nullable=False),
    sa.Index("ix_run_tags_key_value", "key", "value"),  # `igx ls --tag key=value`
)

run_annotations = sa.Table(  # the notes of `igx note`
    "run_annotations",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
    sa.Column("run_id", RUN_ID, sa.ForeignKey("runs.id", **CASCADE_TO_RUN), nullable=False),
    sa.Column("at", UTCDateTime, nullable=False),
    sa.Column("text", sa.Text, nullable=False),
    sa.Index("ix_run_annotations_run", "run_id", "at"),
)

IGX_TABLES = frozenset(metadata.tables)
MIN_PREFIX = 4  # shortest id prefix `get` accepts
_HEX_DIGITS = frozenset("0123456789abcdef")


# What `effective_status` reads: `igx ls -q` selects only these columns.
LIVENESS_COLUMNS = ("status", "heartbeat_at", "host", "pid", "pid_start_time", "boot_id",
                    "pid_namespace", "progress_at", "stall_after")


def effective_status(row: RowMapping, now: datetime) -> str:
    """The stored status, except that a running row whose owner is gone reads `lost`, and one
    whose owner is alive but whose progress has stood still too long reads `stalled`."""
    if row["status"] != "running":
        return row["status"]
    lost = heartbeat_is_lost(row["heartbeat_at"], row["host"], row["pid"], row["pid_start_time"], now,
                             row["boot_id"], row["pid_namespace"])
    if lost:
        return "lost"
    return "stalled" if progress_is_stalled(row["progress_at"], row["stall_after"], now) else "running"


def run_record(row: RowMapping, now: datetime) -> Run:
    """The `Run` the registry hands out: the row, with its effective status as of `now`."""
    return run_from_row(row, status=effective_status(row, now))


def run_from_row(row: RowMapping, status: str | None = None) -> Run:
    """A `Run` from a `runs` row; `status` overrides the stored one."""
    return Run(
        id=row["id"],
        name=row["name"],
        group=row["group_hash"],
        algo=row["algo"],
        env=row["env"],
        seed=row["seed"],
        status=status or row["status"],
        frames=row["frames"],
        frames_total=row["frames_total"],
        last_eval_return=row["last_eval_return"],
        config=dict(row["config_json"] or {}),
        created_at=row["created_at"],
        updated_at=row["updated_at"],
        started_at=row["started_at"],
        finished_at=row["finished_at"],
        heartbeat_at=row["heartbeat_at"],
        host=row["host"],
        pid=row["pid"],
        pid_start_time=row["pid_start_time"],
        checkpoint=row["checkpoint_path"],
        checkpoint_sha256=row["checkpoint_sha256"],
        log_path=row["log_path"],
        error=row["error"],
        attempts=row["attempts"],
        stop_requested=bool(row["stop_requested"]),
        checkpoint_frames=row["checkpoint_frames"],
        claim_token=row["claim_token"],
        boot_id=row["boot_id"],
        pid_namespace=row["pid_namespace"],
        progress_at=row["progress_at"],
        stall_after=row["stall_after"],
    )


def new_run_row(run_id: str, item: NewRun, now: datetime) -> dict:
    """The `runs` row of a freshly queued run."""
    return {
        "id": run_id,
        "name": run_name(item.env, item.algo, item.seed),
        "group_hash": item.group,
        "algo": item.algo,
        "env": item.env,
        "seed": int(item.seed),
        "status": "queued",
        "frames": 0,
        "frames_total": int(item.frames_total),
        "config_json": item.config,
        "created_at": now,
        "updated_at": now,
        "attempts": 0,
        "stop_requested": False,
    }


def event_row(run_id: str, status: str, at: datetime, message: str | None) -> dict:
    """A `status_events` row: what `igx show` lists as the run's history."""
    return {"run_id": run_id, "status": status, "at": at, "message": message}


def evaluation_from_row(row: RowMapping) -> Evaluation:
    return Evaluation(
        run_id=row["run_id"],
        frames=row["frames"],
        return_mean=row["return_mean"],
        return_std=row["return_std"],
        episode_length_mean=row["episode_length_mean"],
        success_rate=row["success_rate"],
        episodes=row["episodes"],
    )


def evaluation_values(run_id: str, evaluation: Evaluation) -> dict:
    """The `evaluations` row for `evaluation`, filed under `run_id` whatever its own run_id says."""
    return {
        "run_id": run_id,
        "frames": int(evaluation.frames),
        "return_mean": float(evaluation.return_mean),
        "return_std": float(evaluation.return_std),
        "episode_length_mean": float(evaluation.episode_length_mean),
        "success_rate": float(evaluation.success_rate),
        "episodes": int(evaluation.episodes),
    }


def event_from_row(row: RowMapping) -> StatusEvent:
    return StatusEvent(
        run_id=row["run_id"], status=row["status"], at=row["at"], message=row["message"]
    )


def select_runs(conn: Connection, where: sa.ColumnElement) -> list[RowMapping]:
    return list(conn.execute(sa.select(runs).where(where)).mappings().all())


def add_events(conn: Connection, rows: list[dict]) -> None:
    if rows:
        conn.execute(sa.insert(status_events), rows)


def run_row(conn: Connection, run_id: str) -> RowMapping:
    row = conn.execute(sa.select(runs).where(runs.c.id == run_id)).mappings().first()
    if row is None:
        raise UnknownRun(f"no run with id '{run_id}'")
    return row


def resolve_run_id(conn: Connection, text: str) -> str:
    """A full id from an id or a unique prefix of at least MIN_PREFIX hex characters."""
    candidate = text.strip().lower()
    if conn.execute(sa.select(runs.c.id).where(runs.c.id == candidate)).first():
        return candidate
    if len(candidate) < MIN_PREFIX:
        raise UnknownRun(
            f"no run with id '{text}' (an id prefix needs at least {MIN_PREFIX} characters)"
        )
    if not set(candidate) <= _HEX_DIGITS:  # ids are hex: nothing else matches; LIKE stays literal
        raise UnknownRun(f"no run with id '{text}'")
    query = sa.select(runs.c.id).where(runs.c.id.like(candidate + "%")).order_by(runs.c.id)
    matches = list(conn.execute(query.limit(4)).scalars())
    if not matches:
        raise UnknownRun(f"no run with id or id prefix '{text}'")
    if len(matches) > 1:
        shown = ", ".join(matches[:3]) + (", ..." if len(matches) > 3 else "")
        raise UnknownRun(f"run id prefix '{text}' is ambiguous: it matches {shown}")
    return matches[0]


def runs_by_group_seed(conn: Connection, groups: set[str]) -> dict[tuple[str, int], RowMapping]:
    rows = select_runs(conn, runs.c.group_hash.in_(sorted(groups))) if groups else []
    return {(row["group_hash"], row["seed"]): row for row in rows}


def fresh_run_ids(conn: Connection, count: int) -> list[str]:
    """`count` new 8-hex-digit ids, none already taken (4 billion values; collisions are rare)."""
    ids: set[str] = set()
    while len(ids) < count:
        wanted = {secrets.token_hex(4) for _ in range(count - len(ids))} - ids
        taken = conn.execute(sa.select(runs.c.id).where(runs.c.id.in_(sorted(wanted))))
        ids |= wanted - set(taken.scalars())
    return sorted(ids)
