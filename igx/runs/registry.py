"""The run registry: the only channel between the CLI and the workers.

Every public method is one short transaction (see `db.py`) and returns frozen records, never rows.
Runs handed out carry their *effective* status: a `running` row whose heartbeat is stale and whose
owner is gone reads `lost` even where nobody could write that down (a read-only registry).
Mutators take full ids; `get` and `resolve_ids` turn what a person typed (a prefix) into them.

`Registry` is here with opening, enqueueing, looking runs up, listing and deleting them; its other
methods come from the module of what they are about: claims and status changes
(`transitions.py`), what a worker reports while it trains (`heartbeats.py`), evaluations, metrics
and status history (`results.py`), tags, notes and prefixes (`tags.py`).
"""

from __future__ import annotations

import sqlalchemy as sa
from sqlalchemy.engine import Connection, RowMapping

from igx.runs import migrations, paths
from igx.runs.db import RETRY_SECONDS, database_now, open_database
from igx.runs.db_upserts import insert_ignoring_conflicts
from igx.runs.heartbeats import WorkerReports
from igx.runs.liveness import HEARTBEAT_SECONDS, LOST_AFTER_SECONDS
from igx.runs.records import NewRun, Run, parse_statuses
from igx.runs.results import RunResults
from igx.runs.schema import LIVENESS_COLUMNS, add_events, effective_status, event_row, fresh_run_ids
from igx.runs.schema import new_run_row, resolve_run_id, run_from_row, run_record, run_row, runs
from igx.runs.schema import runs_by_group_seed
from igx.runs.tags import RunFinding, tag_filter
from igx.runs.transitions import StatusTransitions

__all__ = ["HEARTBEAT_SECONDS", "LOST_AFTER_SECONDS", "Registry"]


class Registry(StatusTransitions, WorkerReports, RunResults, RunFinding):
    """The registry at one URL; a context manager that closes its engine."""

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

    def delete_runs(self, run_ids: list[str]) -> None:
        """Delete runs with their events, evaluations and metrics (absent ids are ignored)."""
        statement = sa.delete(runs).where(runs.c.id.in_(list(run_ids)))
        self._db.write(lambda conn: conn.execute(statement), what="delete runs")

    def _read_runs(self, query: sa.Select) -> list[Run]:
        rows, now = self._db.read(lambda conn: (conn.execute(query).mappings().all(), database_now(conn)))
        return [run_record(row, now) for row in rows]
