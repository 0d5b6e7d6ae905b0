"""Claims and status changes of runs: a worker's claim, a run's end, requeue, stop and lost.

A claim hands a worker queued runs of one group (or of several groups that train in one stack:
`batch_mates`) with a fresh claim token (`claims.py` carries it
on every write); `check_claim` is the fence each write for a running run goes through. A run's
status moves here: claimed (running), ended (`set_status`), queued again (`requeue`), asked to
stop, cancelled before it started, or written down as lost once its owner is gone. The one other
move is a heartbeat's: a run marked lost by mistake whose worker beats again is running again
(`heartbeats.py`).
"""

from __future__ import annotations

import secrets
from datetime import datetime
from typing import Callable

import sqlalchemy as sa
from sqlalchemy.engine import Connection, RowMapping

from igx.runs.db import Database, ReadOnlyRegistry, database_now, machine_now
from igx.runs.records import ENDED_STATUSES, RESUMABLE_STATUSES, ClaimLost, Run, WorkerIdentity, parse_statuses
from igx.runs.schema import LIVENESS_COLUMNS, add_events, effective_status, event_row, run_from_row, run_record
from igx.runs.schema import run_row, runs, select_runs


def fenced(run_id: str, claim: str | None) -> sa.ColumnElement:
    """The row of `run_id`, and with a claim token only while that claim still holds it."""
    where = runs.c.id == run_id
    return where if claim is None else sa.and_(where, runs.c.claim_token == claim)


def check_claim(conn: Connection, run_id: str, claim: str | None, what: str) -> None:
    """UnknownRun for a missing run; ClaimLost when `claim` no longer holds it (requeued, taken
    over, deleted): the fence every write of a running run goes through."""
    if claim is None:
        run_row(conn, run_id)
        return
    held = conn.execute(sa.select(runs.c.id).where(fenced(run_id, claim))).first()
    if held is None:
        raise ClaimLost(run_id, what)


class StatusTransitions:
    """The registry's methods that claim runs and move their status (part of `Registry`)."""

    _db: Database  # set by Registry.__init__

    def claim(
        self,
        worker: WorkerIdentity,
        *,
        run_ids: list[str] | None = None,
        group: str | None = None,
        limit: int = 1,
        limit_for_env: Callable[[str], int] | None = None,
        batch_key: Callable[[dict], str | None] | None = None,
    ) -> list[Run]:
        """Atomically take up to `limit` queued runs of one group (the oldest queued run's group
        unless `group` says which), optionally only among `run_ids`; ordered by seed.
        `limit_for_env` lowers the limit by the group's environment (ViZDoom trains one seed a
        process by default). With `batch_key` (a configuration's key: runs of equal keys train
        in one stack), runs of other groups of the chosen group's key fill the claim after the
        chosen group's own, group by group in the order they were queued."""

        def take(conn: Connection) -> list[Run]:
            queued = runs.c.status == "queued"
            if run_ids is not None:
                queued = sa.and_(queued, runs.c.id.in_(run_ids))
            chosen_group = group
            if chosen_group is None:
                oldest = sa.select(runs.c.group_hash).where(queued)
                oldest = oldest.order_by(runs.c.created_at, runs.c.id).limit(1)
                chosen_group = conn.execute(oldest.with_for_update(skip_locked=True)).scalar()
                if chosen_group is None:
                    return []
            size = limit
            if limit_for_env is not None:
                env = conn.execute(sa.select(runs.c.env).where(runs.c.group_hash == chosen_group).limit(1)).scalar()
                size = max(1, min(limit, limit_for_env(env)))
            groups = [chosen_group]
            if batch_key is not None and size > 1:
                groups = batch_mates(conn, queued, chosen_group, batch_key)
            position = sa.case({g: i for i, g in enumerate(groups)}, value=runs.c.group_hash)  # group by group
            seeds = sa.select(runs.c.id).where(queued, runs.c.group_hash.in_(groups))
            seeds = seeds.order_by(position, runs.c.seed, runs.c.id).limit(size)
            # SKIP LOCKED lets PostgreSQL workers pass each other; SQLite ignores it, and its
            # BEGIN IMMEDIATE already makes this whole transaction the only writer
            ids = list(conn.execute(seeds.with_for_update(skip_locked=True)).scalars())
            return _mark_claimed(conn, ids, worker) if ids else []

        return self._db.write(take, what="claim runs")

    def set_status(
        self, run_id: str, status: str, *, error: str | None = None, message: str | None = None,
        claim: str | None = None,
    ) -> Run:
        """Move a run to `status`, recording an event (`message`, else `error`); with `claim`,
        only while that claim holds the run (ClaimLost otherwise)."""
        parse_statuses(status)

        def change(conn: Connection) -> Run:
            now = database_now(conn)
            check_claim(conn, run_id, claim, f"set its status to {status}")
            values: dict = {"status": status, "updated_at": now}
            if status in ENDED_STATUSES:
                values["finished_at"] = now
            if status != "running":
                values["stop_requested"] = False  # a stop request concerns one attempt only
            if error is not None:
                values["error"] = error
            if status not in ("running", "lost"):
                values["claim_token"] = None  # the attempt is over: nothing may write for it now
            conn.execute(sa.update(runs).where(runs.c.id == run_id).values(**values))
            add_events(conn, [event_row(run_id, status, now, message or error)])
            return run_record(run_row(conn, run_id), now)

        return self._db.write(change, what=f"set a run's status to {status}")

    def requeue(self, run_ids: list[str], *, stalled: bool = False) -> list[Run]:
        """Queue again the runs that are interrupted, failed or lost (effective status), and with
        `stalled` those whose live worker stopped making progress: a new claim token fences the
        old worker out, so it stops by itself if it ever wakes. Others, finished or alive and
        moving, are left alone and not returned."""
        wanted = (*RESUMABLE_STATUSES, "stalled") if stalled else RESUMABLE_STATUSES

        def requeue(conn: Connection) -> list[Run]:
            now = database_now(conn)
            query = sa.select(runs).where(runs.c.id.in_(run_ids)).with_for_update()
            by_id = {row["id"]: row for row in conn.execute(query).mappings().all()}
            was = {i: effective_status(by_id[i], now) for i in dict.fromkeys(run_ids) if i in by_id}
            ids = [i for i, status in was.items() if status in wanted]
            if not ids:
                return []
            unowned = dict(host=None, pid=None, pid_start_time=None, boot_id=None, pid_namespace=None,
                           claim_token=None, progress_at=None, stall_after=None)
            conn.execute(
                sa.update(runs)
                .where(runs.c.id.in_(ids))
                .values(status="queued", updated_at=now, finished_at=None, error=None,
                        stop_requested=False, **unowned)
            )
            resumed = [event_row(i, "queued", now, f"resume (was {was[i]})") for i in ids]
            add_events(conn, resumed)
            rows = {row["id"]: row for row in select_runs(conn, runs.c.id.in_(ids))}
            return [run_record(rows[i], now) for i in ids]

        return self._db.write(requeue, what="requeue runs")

    def request_stop(self, run_ids: list[str]) -> list[str]:
        """Ask the workers of these running runs to checkpoint and stop; returns the ids asked."""

        def ask(conn: Connection) -> list[str]:
            now = database_now(conn)
            running = sa.select(runs.c.id).where(runs.c.id.in_(run_ids), runs.c.status == "running")
            ids = list(conn.execute(running.with_for_update()).scalars())
            if ids:
                stop = sa.update(runs).where(runs.c.id.in_(ids))
                conn.execute(stop.values(stop_requested=True, updated_at=now))
                add_events(conn, [event_row(i, "running", now, "stop requested") for i in ids])
            return ids

        return self._db.write(ask, what="request a stop")

    def cancel_queued(self, run_ids: list[str]) -> list[str]:
        """Queued runs among `run_ids` become interrupted before any worker takes them (`igx stop`
        on a queued run; a command that ends with runs it never started); returns those ids."""

        def cancel(conn: Connection) -> list[str]:
            now = database_now(conn)
            queued = sa.select(runs.c.id).where(runs.c.id.in_(list(run_ids)), runs.c.status == "queued")
            ids = list(conn.execute(queued.with_for_update()).scalars())
            if ids:
                cancelled = sa.update(runs).where(runs.c.id.in_(ids), runs.c.status == "queued")
                conn.execute(cancelled.values(status="interrupted", updated_at=now, finished_at=now))
                add_events(conn, [event_row(i, "interrupted", now, "cancelled before it started") for i in ids])
            return ids

        return self._db.write(cancel, what="cancel queued runs")

    def effective_status(self, run: Run, now: datetime | None = None) -> str:
        """A run record's effective status as of `now` (default: this machine's clock)."""
        fields = {name: getattr(run, name) for name in LIVENESS_COLUMNS}
        return effective_status(fields, now or machine_now())

    def mark_lost(self, now: datetime | None = None) -> list[str]:
        """Write `lost` on running runs that are lost; their ids ([] on a read-only registry).
        Every running row is a candidate: on the owner's host a dead owner is lost at once."""
        if self._db.read_only:
            return []

        def candidates(conn: Connection) -> tuple[list[RowMapping], datetime]:
            return select_runs(conn, runs.c.status == "running"), now or database_now(conn)

        rows, now = self._db.read(candidates)
        lost = [row for row in rows if effective_status(row, now) == "lost"]
        if not lost:
            return []
        try:
            return self._db.write(lambda c: _persist_lost(c, lost, now), what="mark runs lost")
        except ReadOnlyRegistry:
            return []  # `ls` on a read-only registry still shows them lost (effective status)


def batch_mates(conn: Connection, queued: sa.ColumnElement, chosen_group: str,
                batch_key: Callable[[dict], str | None]) -> list[str]:
    """The groups with queued runs (of `queued`) whose configuration has `chosen_group`'s batch
    key: `chosen_group` first, then the others in the order of their oldest queued run; only
    `chosen_group` where its key is None (it trains with its own seeds only). Only one
    algorithm's groups can share a key, so only those configurations are read."""
    algo = conn.execute(sa.select(runs.c.algo).where(runs.c.group_hash == chosen_group).limit(1)).scalar()
    rows = conn.execute(sa.select(runs.c.group_hash, runs.c.config_json).where(queued, runs.c.algo == algo)
                        .order_by(runs.c.created_at, runs.c.id))
    configs: dict[str, dict] = {}
    for group_hash, config in rows:
        configs.setdefault(group_hash, config)
    key = batch_key(configs[chosen_group]) if chosen_group in configs else None
    if key is None:
        return [chosen_group]
    return [chosen_group, *(g for g, config in configs.items() if g != chosen_group and batch_key(config) == key)]


def _mark_claimed(conn: Connection, ids: list[str], worker: WorkerIdentity) -> list[Run]:
    now = database_now(conn)
    conn.execute(
        sa.update(runs)
        .where(runs.c.id.in_(ids), runs.c.status == "queued")
        .values(status="running", heartbeat_at=now, started_at=now, updated_at=now, progress_at=now,
                stall_after=None, finished_at=None, error=None, stop_requested=False,
                attempts=runs.c.attempts + 1, claim_token=secrets.token_hex(16), **worker.owner_columns)
    )
    message = f"claimed by {worker.host} pid {worker.pid}"
    add_events(conn, [event_row(run_id, "running", now, message) for run_id in ids])
    claimed = {row["id"]: row for row in select_runs(conn, runs.c.id.in_(ids))}
    return [run_from_row(claimed[run_id]) for run_id in ids]  # in the claim's order: group, then seed


def _persist_lost(conn: Connection, lost: list[RowMapping], now: datetime) -> list[str]:
    """Write `lost` unless the row moved on since it was read (a heartbeat, a status change)."""
    marked = []
    for row in lost:
        seen = row["heartbeat_at"]
        beat = runs.c.heartbeat_at
        same_beat = beat.is_(None) if seen is None else beat == seen
        unchanged = sa.and_(runs.c.id == row["id"], runs.c.status == "running", same_beat)
        marking = sa.update(runs).where(unchanged).values(status="lost", updated_at=now)
        if conn.execute(marking).rowcount:
            since = f"no heartbeat since {seen.isoformat() if seen else 'the claim'}"
            add_events(conn, [event_row(row["id"], "lost", now, since)])
            marked.append(row["id"])
    return marked
