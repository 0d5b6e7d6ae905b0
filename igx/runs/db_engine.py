"""The SQLAlchemy engine behind a registry, and every SQLite specific of igx's session discipline.

SQLite under many worker processes is where "database is locked" comes from (Optuna #820, MLflow
#6490). The hooks here set `busy_timeout` and `BEGIN IMMEDIATE` for every write (a deferred
transaction that later upgrades to a write lock fails at once instead of waiting); `db.Database`
adds the short transactions and the retries. Beside them: read-only files opened as such, no
connection reused across a fork, and how each driver says "locked" or "disk full".
"""

from __future__ import annotations

import os
import sqlite3
import urllib.parse
import weakref
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.engine import Connection, Engine

BUSY_TIMEOUT_MS = 30_000
WRITE_OPTION = "igx_write"  # execution option that turns the next BEGIN into BEGIN IMMEDIATE


def create_engine(parsed: sa.URL, path: Path | None, read_only: bool) -> Engine:
    if parsed.get_backend_name() != "sqlite":
        return sa.create_engine(parsed, pool_pre_ping=True)
    if path is not None and read_only:
        parsed = _read_only_sqlite_url(path)
    engine = sa.create_engine(parsed)
    _install_sqlite_hooks(engine)
    return engine


def _install_sqlite_hooks(engine: Engine) -> None:
    """SQLAlchemy's recipe for taking transaction control away from the sqlite3 module."""

    @sa.event.listens_for(engine, "connect")
    def on_connect(dbapi_connection, _record) -> None:  # type: ignore[no-untyped-def]
        dbapi_connection.isolation_level = None  # sqlite3 emits no BEGIN of its own
        cursor = dbapi_connection.cursor()
        cursor.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys=ON")  # per connection; the cascades depend on it
        # FULL: every commit is fsynced before it returns. Under WAL, NORMAL lets the last commits
        # roll back after a power loss while the checkpoints they describe (fsynced) survive. The
        # cost, one fsync a commit, is what `python -m igx.bench.registry_load --writes-only` measures.
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.close()

    @sa.event.listens_for(engine, "begin")
    def on_begin(conn: Connection) -> None:
        write = conn.get_execution_options().get(WRITE_OPTION, False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")


def is_read_only(parsed: sa.URL, path: Path | None) -> bool:
    if parsed.query.get("mode") == "ro":
        return True
    if path is None or not path.exists():
        return False
    # root passes every permission check, but a file with no write bit at all was made read-only
    # on purpose (archived results), so honour that too.
    return not os.access(path, os.W_OK) or not (path.stat().st_mode & 0o222)


def _read_only_sqlite_url(path: Path) -> sa.URL:
    query = {"mode": "ro", "uri": "true"}
    wal_present = Path(f"{path}-wal").exists() and Path(f"{path}-shm").exists()
    if not os.access(path.parent, os.W_OK) and not wal_present:
        # A WAL reader must create the -shm file; where it cannot, read the file as a snapshot.
        query["immutable"] = "1"
    return sa.URL.create("sqlite", database="file:" + urllib.parse.quote(str(path)), query=query)


def is_lock_contention(exc: Exception) -> bool:
    text = str(getattr(exc, "orig", exc)).lower()
    if "locked" in text or "busy" in text:
        return True
    # PostgreSQL: serialization failure, deadlock, lock not available
    orig = getattr(exc, "orig", exc)
    code = getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)
    return code in ("40001", "40P01", "55P03")


def is_disk_full(exc: sa.exc.DBAPIError) -> bool:
    """SQLITE_FULL ("database or disk is full"), or PostgreSQL's disk_full (SQLSTATE 53100)."""
    orig = getattr(exc, "orig", exc)
    if getattr(orig, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL:
        return True
    if "database or disk is full" in str(orig).lower():
        return True
    return (getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)) == "53100"


def dispose_in_forked_children(engine: Engine) -> None:
    """A forked child must not reuse its parent's SQLite connections (that corrupts locks)."""
    if not hasattr(os, "register_at_fork"):
        return
    ref = weakref.ref(engine)

    def drop_inherited_connections() -> None:
        inherited = ref()
        if inherited is not None:
            inherited.dispose(close=False)

    os.register_at_fork(after_in_child=drop_inherited_connections)
