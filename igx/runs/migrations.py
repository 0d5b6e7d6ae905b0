"""Schema versions: create a fresh registry, upgrade an older one, refuse anything else untouched.

The version lives in the `igx_meta` table (key `schema_version`), which works on every dialect.
A fresh registry is built from `schema.metadata` and stamped with SCHEMA_VERSION directly, so the
ordered `MIGRATIONS` only ever run on existing files: `MIGRATIONS[i]` upgrades version i+1 to i+2.
To change the schema: edit `schema.py`, then append one function that brings a file of the previous
version to the new shape (ALTER TABLE, backfill) — never edit a step that has shipped.

Every check happens before anything is written: a newer, foreign or non-SQLite file is left
byte-identical, and creation or migration runs under the write lock after re-checking there,
so several processes opening a fresh registry at once create it exactly once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sqlalchemy as sa
from sqlalchemy.engine import Connection

import igx
from igx.errors import RegistryError
from igx.runs import schema
from igx.runs.db import Database
from igx.runs.db_upserts import upsert

MigrationStep = Callable[[Connection], None]



def _v2_owner_machine_and_progress(conn: Connection) -> None:
    """Version 2: a run's owner names its machine (boot id, pid namespace), and the heartbeat
    records when progress last moved (`stalled`). Columns a file already has are kept."""
    present = {column["name"] for column in sa.inspect(conn).get_columns(schema.runs.name)}
    for name in ("boot_id", "pid_namespace", "progress_at", "stall_after"):
        if name not in present:
            column = schema.runs.c[name]
            kind = column.type.compile(dialect=conn.dialect)
            conn.execute(sa.text(f"ALTER TABLE {schema.runs.name} ADD COLUMN {name} {kind}"))


def _v3_tags_and_notes(conn: Connection) -> None:
    """Version 3: `igx tag` and `igx note` (two new tables; no existing row changes)."""
    for table in (schema.run_tags, schema.run_annotations):
        table.create(conn, checkfirst=True)


MIGRATIONS: list[MigrationStep] = [_v2_owner_machine_and_progress, _v3_tags_and_notes]

VERSION_KEY = "schema_version"
_PG_SCHEMA_LOCK = 0x1C5_0001  # pg_advisory_xact_lock key: "igx schema"


def schema_version() -> int:
    """The version this igx writes: 1 plus one per migration step."""
    return 1 + len(MIGRATIONS)


@dataclass(frozen=True)
class SchemaState:
    kind: str  # "empty" | "igx" | "foreign"
    version: int | None = None


def open_schema(db: Database) -> None:
    """Make `db` usable by this igx: create, migrate or refuse (RegistryError)."""
    state = _read_state(db)
    _refuse_unusable(state, db)
    if state.kind == "igx" and state.version == schema_version():
        db.enable_wal()
        return
    if db.read_only:
        doing = "create" if state.kind == "empty" else f"migrate (version {state.version})"
        raise RegistryError(f"registry {db.location} is read-only: cannot {doing} its schema")
    db.enable_wal()
    db.write(lambda conn: _create_or_migrate(conn, db), what="create or migrate its schema")


def _read_state(db: Database) -> SchemaState:
    try:
        return db.read(inspect_state)
    except sa.exc.OperationalError as exc:
        raise RegistryError(f"cannot open registry {db.location}: {exc.orig}") from exc
    except sa.exc.DatabaseError as exc:  # sqlite3: "file is not a database"
        raise RegistryError(
            f"{db.location} is not an igx registry (not a SQLite database: {exc.orig})"
        ) from exc


def inspect_state(conn: Connection) -> SchemaState:
    names = set(sa.inspect(conn).get_table_names())
    if schema.meta.name not in names:
        # A SQLite file is igx's alone, so any table makes it foreign; a server database may hold
        # other applications' tables, so there only igx's own names count.
        ours = names if conn.dialect.name == "sqlite" else names & schema.IGX_TABLES
        return SchemaState("foreign") if ours else SchemaState("empty")
    value = conn.execute(
        sa.select(schema.meta.c.value).where(schema.meta.c.key == VERSION_KEY)
    ).scalar_one_or_none()
    if value is None or not value.isdigit():
        return SchemaState("foreign")
    return SchemaState("igx", int(value))


def _refuse_unusable(state: SchemaState, db: Database) -> None:
    if state.kind == "foreign":
        raise RegistryError(
            f"{db.location} is not an igx registry (it has tables but no igx schema version);"
            " point IGX_HOME or IGX_DATABASE_URL elsewhere"
        )
    if state.kind == "igx" and state.version is not None and state.version > schema_version():
        raise RegistryError(
            f"registry at {db.display_url} has schema version {state.version}, newer than this igx"
            f" ({schema_version()}); upgrade igx"
        )


def _create_or_migrate(conn: Connection, db: Database) -> None:
    if conn.dialect.name == "postgresql":
        # SQLite's BEGIN IMMEDIATE already holds the write lock; a server needs an explicit one.
        conn.execute(sa.select(sa.func.pg_advisory_xact_lock(_PG_SCHEMA_LOCK)))
    state = inspect_state(conn)  # again, inside the lock: another process may have done it
    _refuse_unusable(state, db)
    if state.kind == "empty":
        schema.metadata.create_all(conn)
    elif state.version is not None and state.version < schema_version():
        for step in MIGRATIONS[state.version - 1 :]:
            step(conn)
    else:
        return  # already current
    _stamp(conn, schema_version())


def _stamp(conn: Connection, version: int) -> None:
    rows = [
        {"key": VERSION_KEY, "value": str(version)},
        {"key": "igx_version", "value": igx.__version__},  # the igx that last shaped the schema
    ]
    upsert(conn, schema.meta, rows, keys=["key"])
