"""The run registry: the only channel between the CLI and the workers.

Every public method is one short transaction (see `db.py`) and returns frozen records, never rows.
Runs handed out carry their *effective* status: a `running` row whose heartbeat is stale and whose
owner is gone reads `lost` even where nobody could write that down (a read-only registry).
Mutators take full ids; `get` and `resolve_ids` turn what a person typed (a prefix) into them.
"""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Callable

import sqlalchemy as sa
from sqlalchemy.engine import Connection, RowMapping

from igx.errors import UnknownRun
from igx.runs import migrations, paths
from igx.runs.db import RETRY_SECONDS, ReadOnlyRegistry, insert_ignoring_conflicts, open_database
from igx.runs.db import upsert
from igx.runs.faults import fault_point
from igx.runs.liveness import HEARTBEAT_SECONDS, LOST_AFTER_SECONDS, STALL_FACTOR
from igx.runs.records import ENDED_STATUSES, RESUMABLE_STATUSES, ClaimLost, Evaluation, NewRun, Run
from igx.runs.records import StatusEvent, WorkerIdentity, parse_statuses
from igx.runs.schema import LIVENESS_COLUMNS, add_events, effective_status, evaluation_from_row
from igx.runs.schema import evaluation_values
from igx.runs.schema import evaluations, event_from_row, event_row, run_row, fresh_run_ids
from igx.runs.schema import metrics, new_run_row, resolve_run_id, run_from_row, run_record, runs
from igx.runs.schema import runs_by_group_seed, select_runs, status_events
from igx.runs.tags import RunFinding, tag_filter

__all__ = ["HEARTBEAT_SECONDS", "LOST_AFTER_SECONDS", "Registry"]


def _now() -> datetime:
    return datetime.now(timezone.utc)


def database_now(conn: Connection) -> datetime:
    """The registry's one clock (docs/decisions.md "Heartbeats, lost and stalled runs"): a
    database server's own time, so that a client
    whose clock is off can neither make a live run look lost nor a dead one alive; SQLite has no
    server, and every writer shares this machine's clock."""
    if conn.dialect.name == "postgresql":
        return conn.execute(sa.select(sa.func.now())).scalar_one().astimezone(timezone.utc)
    return _now()


def _fenced(run_id: str, claim: str | None) -> sa.ColumnElement:
    """The row of `run_id`, and with a claim token only while that claim still holds it."""
    where = runs.c.id == run_id
    return where if claim is None else sa.and_(where, runs.c.claim_token == claim)


def _check_claim(conn: Connection, run_id: str, claim: str | None, what: str) -> None:
    """UnknownRun for a missing run; ClaimLost when `claim` no longer holds it (requeued, taken
    over, deleted): the fence every write of a running run goes through."""
    if claim is None:
        run_row(conn, run_id)
        return
    held = conn.execute(sa.select(runs.c.id).where(_fenced(run_id, claim))).first()
    if held is None:
        raise ClaimLost(run_id, what)


class Registry(RunFinding):  # tags, notes, group prefixes: igx/runs/tags.py
    def __init__(self, url: str | None = None, *, retry_seconds: float = RETRY_SECONDS) -> None:
        """Open (creating or migrating) the registry at `url`, default `paths.database_url()`."""
        if url is None and not paths.url_is_explicit():
            if not (paths.igx_home() / paths.REGISTRY_FILE).exists():
                paths.ensure_home()  # a new registry needs a writable IGX_HOME
        self._db = open_database(url or paths.database_url(), retry_seconds=retry_seconds)
        try:
            self._db.warn_if_network_fs()
            migrations.open_schema(self._db)
        except BaseException:
            self._db.close()
            raise

    @property
    def url(self) -> str:
        return self._db.url

    @property
    def read_only(self) -> bool:
        return self._db.read_only

    @property
    def on_network_fs(self) -> bool:
        return self._db.on_network_fs

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "Registry":
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- enqueue and look up ------------------------------------------------------------------

    def add_runs(self, new: list[NewRun]) -> list[Run]:
        """Queue `new`; a (group, seed) already present comes back unchanged, not duplicated."""
        groups = {item.group for item in new}

        def add(conn: Connection) -> list[Run]:
            now = database_now(conn)
            present = runs_by_group_seed(conn, groups)
            unique = {(item.group, item.seed): item for item in new}
            missing = [item for key, item in unique.items() if key not in present]
            ids = fresh_run_ids(conn, len(missing))
            rows = [new_run_row(run_id, item, now) for run_id, item in zip(ids, missing)]
            # on PostgreSQL a concurrent enqueue of the same (group, seed) may win: keep its row
            insert_ignoring_conflicts(conn, runs, rows, keys=["group_hash", "seed"])
            stored = runs_by_group_seed(conn, groups)
            created = [row["id"] for row in stored.values() if row["id"] in set(ids)]
            add_events(conn, [event_row(run_id, "queued", now, "created") for run_id in created])
            return [run_record(stored[(item.group, item.seed)], now) for item in new]

        added = self._db.write(add, what="add runs")
        self._db.refresh_planner_statistics(runs.name)  # the queue grew: see db.py
        return added

    def get(self, run_id: str) -> Run:
        """The run with id `run_id`, or with a unique id prefix of at least 4 characters."""

        def fetch(conn: Connection) -> Run:
            return run_record(run_row(conn, resolve_run_id(conn, run_id)), database_now(conn))

        return self._db.read(fetch)

    def resolve_ids(self, ids: list[str]) -> list[str]:
        """Full ids for ids or prefixes, in order, once each; UnknownRun names a bad one."""

        def resolve(conn: Connection) -> list[str]:
            return list(dict.fromkeys(resolve_run_id(conn, text) for text in ids))

        return self._db.read(resolve)

    def list_runs(
        self,
        *,
        status: str | list[str] | None = None,
        algo: str | None = None,
        env: str | None = None,
        group: str | None = None,
        limit: int | None = 50,
        tags: dict[str, str] | None = None,
    ) -> list[Run]:
        """Most recent first; `status` (one or several) matches the effective status; `tags`
        keeps the runs that carry every one of those key=value tags."""
        listed = self._listed_rows(list(runs.c), status, algo, env, group, limit, tags)
        return [run_from_row(row, status=effective) for row, effective in listed]

    def list_run_ids(
        self,
        *,
        status: str | list[str] | None = None,
        algo: str | None = None,
        env: str | None = None,
        group: str | None = None,
        limit: int | None = 50,
        tags: dict[str, str] | None = None,
    ) -> list[str]:
        """The ids `list_runs` returns, in its order, without reading whole rows: decoding every
        run's configuration is most of the time `list_runs` takes on 100,000 runs (`igx ls -q`)."""
        columns = [runs.c.id, *(runs.c[name] for name in LIVENESS_COLUMNS)]
        return [row["id"] for row, _ in self._listed_rows(columns, status, algo, env, group, limit, tags)]

    def _listed_rows(self, columns, status, algo, env, group, limit, tags=None) -> list[tuple[RowMapping, str]]:
        """(row, effective status) of the runs the filters select, most recent first."""
        wanted = parse_statuses(status)
        query = sa.select(*columns).order_by(runs.c.created_at.desc(), runs.c.id)
        for column, value in ((runs.c.algo, algo), (runs.c.env, env), (runs.c.group_hash, group)):
            if value is not None:
                query = query.where(column == value)
        query = query.where(*tag_filter(tags or {}))
        # running, stalled and lost are told apart only after reading, so then the limit must wait
        derived = {"running", "stalled", "lost"}
        limit_after_reading = wanted is not None and bool(wanted & derived)
        if wanted is not None:
            stored = wanted - {"stalled"} | ({"running"} if wanted & derived else set())
            query = query.where(runs.c.status.in_(sorted(stored)))
        if limit is not None and not limit_after_reading:
            query = query.limit(limit)
        rows, now = self._db.read(lambda conn: (conn.execute(query).mappings().all(), database_now(conn)))
        found = [(row, effective_status(row, now)) for row in rows]
        found = [(row, effective) for row, effective in found if wanted is None or effective in wanted]
        return found if limit is None else found[:limit]

    def group_runs(self, group: str) -> list[Run]:
        """The runs of one seed group, by seed."""
        query = sa.select(runs).where(runs.c.group_hash == group)
        return self._read_runs(query.order_by(runs.c.seed, runs.c.id))

    # -- the worker's side --------------------------------------------------------------------

    def claim(
        self,
        worker: WorkerIdentity,
        *,
        run_ids: list[str] | None = None,
        group: str | None = None,
        limit: int = 1,
        limit_for_env: Callable[[str], int] | None = None,
    ) -> list[Run]:
        """Atomically take up to `limit` queued runs of one group (the oldest queued run's group
        unless `group` says which), optionally only among `run_ids`; ordered by seed.
        `limit_for_env` lowers the limit by the group's environment (ViZDoom trains one seed a
        process by default)."""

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
            batch = sa.select(runs.c.id).where(queued, runs.c.group_hash == chosen_group)
            batch = batch.order_by(runs.c.seed, runs.c.id).limit(size)
            # SKIP LOCKED lets PostgreSQL workers pass each other; SQLite ignores it, and its
            # BEGIN IMMEDIATE already makes this whole transaction the only writer
            ids = list(conn.execute(batch.with_for_update(skip_locked=True)).scalars())
            return _mark_claimed(conn, ids, worker) if ids else []

        return self._db.write(take, what="claim runs")

    def heartbeat(self, claims: dict[str, str], progress: dict[str, "Progress"] | None = None) -> "Beat":
        """Refresh the heartbeat of the runs whose claims (run id -> claim token) still hold, with
        their progress (frames, and the longest gap between progress steps seen, which sets the
        stall limit). Returns the ids whose stop was requested and those whose claim is gone
        (requeued, taken over, deleted). A run marked lost by mistake (a long pause, a partition)
        and not requeued since comes back to running."""

        def beat(conn: Connection) -> Beat:
            now = database_now(conn)
            columns = (runs.c.id, runs.c.status, runs.c.stop_requested, runs.c.frames, runs.c.claim_token)
            query = sa.select(*columns).where(runs.c.id.in_(list(claims)), runs.c.status.in_(("running", "lost")))
            rows = [row for row in conn.execute(query).mappings().all() if row["claim_token"] == claims[row["id"]]]
            stop: set[str] = set()
            for row in rows:
                values: dict = {"heartbeat_at": now, "updated_at": now, "status": "running"}
                mine = (progress or {}).get(row["id"])
                if mine is not None:
                    values.update(stall_after=STALL_FACTOR * mine.longest_gap_seconds)
                    if int(mine.frames) != row["frames"]:
                        values.update(frames=int(mine.frames), progress_at=now)
                conn.execute(sa.update(runs).where(runs.c.id == row["id"]).values(**values))
                if row["status"] == "lost":
                    add_events(conn, [event_row(row["id"], "running", now, "heartbeat resumed")])
                if row["stop_requested"]:
                    stop.add(row["id"])
            return Beat(stop=stop, gone=set(claims) - {row["id"] for row in rows})

        return self._db.write(beat, what="record a heartbeat")

    def stop_requests(self, claims: dict[str, str]) -> "Beat":
        """What a worker checks between updates (one short read): which of its runs were asked to
        stop, and which it no longer holds."""

        def look(conn: Connection) -> Beat:
            query = sa.select(runs.c.id, runs.c.claim_token, runs.c.stop_requested)
            rows = {row["id"]: row for row in conn.execute(query.where(runs.c.id.in_(list(claims)))).mappings()}
            gone = {rid for rid, token in claims.items() if rid not in rows or rows[rid]["claim_token"] != token}
            stop = {rid for rid, row in rows.items() if rid not in gone and row["stop_requested"]}
            return Beat(stop=stop, gone=gone)

        return self._db.read(look)

    def update_progress(
        self, run_id: str, *, frames: int, last_eval_return: float | None = None, claim: str | None = None
    ) -> None:
        values: dict = {"frames": int(frames)}
        if last_eval_return is not None:
            values["last_eval_return"] = float(last_eval_return)
        self._update(run_id, values, what="record progress", claim=claim)

    def set_status(
        self, run_id: str, status: str, *, error: str | None = None, message: str | None = None,
        claim: str | None = None,
    ) -> Run:
        """Move a run to `status`, recording an event (`message`, else `error`); with `claim`,
        only while that claim holds the run (ClaimLost otherwise)."""
        parse_statuses(status)

        def change(conn: Connection) -> Run:
            now = database_now(conn)
            _check_claim(conn, run_id, claim, f"set its status to {status}")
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

    def record_checkpoint(self, run_id: str, *, path: str, sha256: str, frames: int,
                          claim: str | None = None) -> None:
        """Point the run at a checkpoint already written durably (docs/decisions.md "Checkpoints")."""
        values = dict(checkpoint_path=path, checkpoint_sha256=sha256, checkpoint_frames=int(frames))
        self._update(run_id, values, what="record a checkpoint", claim=claim)
        fault_point("checkpoint_recorded")

    def set_log_path(self, run_id: str, path: str, claim: str | None = None) -> None:
        self._update(run_id, {"log_path": path}, what="record a log path", claim=claim)

    # -- results ------------------------------------------------------------------------------

    def add_evaluations(self, run_id: str, rows: list[Evaluation], claim: str | None = None) -> None:
        """Upsert on (run, frames); the run's last_eval_return becomes the latest point's mean."""
        values = list({row.frames: evaluation_values(run_id, row) for row in rows}.values())
        latest = (
            sa.select(evaluations.c.return_mean)
            .where(evaluations.c.run_id == run_id)
            .order_by(evaluations.c.frames.desc())
            .limit(1)
            .scalar_subquery()
        )

        def add(conn: Connection) -> None:
            _check_claim(conn, run_id, claim, "add evaluations")
            upsert(conn, evaluations, values, keys=["run_id", "frames"])
            update = sa.update(runs).where(runs.c.id == run_id)
            conn.execute(update.values(last_eval_return=latest, updated_at=database_now(conn)))
            fault_point("evaluation_transaction")

        self._db.write(add, what="add evaluations")

    def evaluations(self, run_id: str) -> list[Evaluation]:
        """A run's evaluation points by frames (empty for a run without any)."""
        return self.evaluations_for([run_id])[run_id]

    def evaluations_for(self, run_ids: list[str]) -> dict[str, list[Evaluation]]:
        """Evaluation points of many runs in one query, each list by frames."""
        query = (
            sa.select(evaluations)
            .where(evaluations.c.run_id.in_(list(run_ids)))
            .order_by(evaluations.c.run_id, evaluations.c.frames)
        )
        found: dict[str, list[Evaluation]] = {run_id: [] for run_id in run_ids}
        for row in self._db.read(lambda conn: conn.execute(query).mappings().all()):
            found[row["run_id"]].append(evaluation_from_row(row))
        return found

    def add_metrics(self, run_id: str, rows: list[tuple[str, int, float]], claim: str | None = None) -> None:
        """Upsert (key, frames, value) rows in one transaction: a replay after resume is a no-op."""
        # last one wins within a batch; PostgreSQL refuses one statement updating a row twice
        latest = {(key, int(frames)): float(value) for key, frames, value in rows}
        values = [
            {"run_id": run_id, "key": key, "frames": frames, "value": value}
            for (key, frames), value in latest.items()
        ]

        def add(conn: Connection) -> None:
            _check_claim(conn, run_id, claim, "add metrics")
            upsert(conn, metrics, values, keys=["run_id", "key", "frames"])
            fault_point("metric_transaction")

        self._db.write(add, what="add metrics")

    def metrics(self, run_id: str, key: str | None = None) -> list[tuple[str, int, float]]:
        """(key, frames, value) rows by key then frames; a NaN logged reads back as NaN."""
        query = sa.select(metrics.c.key, metrics.c.frames, metrics.c.value)
        query = query.where(metrics.c.run_id == run_id).order_by(metrics.c.key, metrics.c.frames)
        if key is not None:
            query = query.where(metrics.c.key == key)
        rows = self._db.read(lambda conn: conn.execute(query).all())
        return [(k, frames, float("nan") if v is None else v) for k, frames, v in rows]

    def events(self, run_id: str) -> list[StatusEvent]:
        """A run's status history, oldest first."""
        query = sa.select(status_events).where(status_events.c.run_id == run_id)
        query = query.order_by(status_events.c.at, status_events.c.id)
        rows = self._db.read(lambda conn: conn.execute(query).mappings().all())
        return [event_from_row(row) for row in rows]

    def delete_runs(self, run_ids: list[str]) -> None:
        """Delete runs with their events, evaluations and metrics (absent ids are ignored)."""
        statement = sa.delete(runs).where(runs.c.id.in_(list(run_ids)))
        self._db.write(lambda conn: conn.execute(statement), what="delete runs")

    # -- liveness -----------------------------------------------------------------------------

    def effective_status(self, run: Run, now: datetime | None = None) -> str:
        """A run record's effective status as of `now` (default: this machine's clock)."""
        fields = {name: getattr(run, name) for name in LIVENESS_COLUMNS}
        return effective_status(fields, now or _now())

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

    def _read_runs(self, query: sa.Select) -> list[Run]:
        rows, now = self._db.read(lambda conn: (conn.execute(query).mappings().all(), database_now(conn)))
        return [run_record(row, now) for row in rows]

    def _update(self, run_id: str, values: dict, *, what: str, claim: str | None = None) -> None:
        statement = sa.update(runs).where(_fenced(run_id, claim))

        def apply(conn: Connection) -> None:
            if conn.execute(statement.values(**values, updated_at=database_now(conn))).rowcount == 0:
                _check_claim(conn, run_id, claim, what)  # says which: no such run, or the claim is gone
                raise UnknownRun(f"no run with id '{run_id}'")

        self._db.write(apply, what=what)


@dataclass(frozen=True)
class Progress:
    """What a heartbeat reports of one run: frames done, and the longest time between two
    progress steps its worker has seen (a multiple of it is the run's stall limit)."""

    frames: int
    longest_gap_seconds: float


@dataclass(frozen=True)
class Beat:
    """A heartbeat's (or a between-updates look's) answer: runs asked to stop, runs no longer held."""

    stop: set[str]
    gone: set[str]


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
    claimed = select_runs(conn, runs.c.id.in_(ids))
    return [run_from_row(row) for row in sorted(claimed, key=lambda r: (r["seed"], r["id"]))]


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
