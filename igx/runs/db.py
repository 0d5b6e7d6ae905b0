"""Session discipline: one short transaction per operation, on SQLite or any SQLAlchemy URL.

SQLite under many worker processes is where "database is locked" comes from (Optuna #820, MLflow
#6490). The cure here: WAL (readers never block the writer), `busy_timeout` 30 s, `BEGIN IMMEDIATE`
for every write (a deferred transaction that later upgrades to a write lock fails at once instead of
waiting), short transactions, and a jittered back-off that keeps retrying a locked write for at
least RETRY_SECONDS beyond the busy timeout. All SQLite specifics live in the dialect hooks below.

Only a SQLite *file* or PostgreSQL can be a registry: an in-memory SQLite database exists inside
one process, and the CLI and every worker are separate processes, each of which would see its own
empty registry. A URL is named in messages without its password (`paths.hide_passwords`).

A registry on a full disk fails its writes with `RegistryFull`, which the CLI reports with exit
status 1 (not a usage error) and the worker catches to checkpoint and stop.
"""

from __future__ import annotations

import os
import random
import shutil
import sqlite3
import time
import urllib.parse
import warnings
import weakref
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

import sqlalchemy as sa
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import Connection, Engine

from igx.errors import ConfigError, RegistryError
from igx.runs import paths

T = TypeVar("T")

BUSY_TIMEOUT_MS = 30_000
RETRY_SECONDS = 120.0  # after the first "locked" failure, which already waited BUSY_TIMEOUT_MS
MAX_BACKOFF_SECONDS = 5.0
NETWORK_FILESYSTEMS = ("nfs", "nfs4", "cifs", "smb3", "smbfs", "fuse.sshfs")
_WRITE = "igx_write"  # execution option that turns the next BEGIN into BEGIN IMMEDIATE
_warned_paths: set[str] = set()


class ReadOnlyRegistry(RegistryError):
    """A write was asked of a registry that can only be read."""


class RegistryFull(RegistryError):
    """A write failed because the disk (or the database server's disk) holding the registry is full."""


class NetworkFilesystemWarning(UserWarning):
    """SQLite's locks are unreliable on network file systems; the registry may be corrupted."""


class Database:
    """An engine plus the rules for using it: `read(fn)` and `write(fn, what=...)` run `fn(conn)`
    inside one transaction, retried as a whole while the database is locked."""

    def __init__(self, url: str, *, retry_seconds: float = RETRY_SECONDS) -> None:
        self.url = url
        parsed = registry_url(url)
        self.display_url = paths.hide_passwords(parsed.render_as_string(hide_password=True))
        self.dialect = parsed.get_backend_name()
        self.retry_seconds = retry_seconds
        self.sqlite_path = _sqlite_file(parsed) if self.dialect == "sqlite" else None
        self.read_only = _is_read_only(parsed, self.sqlite_path)
        self.on_network_fs = self.sqlite_path is not None and _on_network_fs(self.sqlite_path)
        self.engine = _create_engine(parsed, self.sqlite_path, self.read_only)
        _dispose_in_forked_children(self.engine)

    @property
    def location(self) -> str:
        """What error messages name: the file for SQLite, else the URL without its password."""
        return str(self.sqlite_path) if self.sqlite_path else self.display_url

    def read(self, work: Callable[[Connection], T]) -> T:
        return self._with_retry(work, write=False)

    def write(self, work: Callable[[Connection], T], *, what: str) -> T:
        """Run `work` in a write transaction; `what` ("add runs") names it in errors."""
        message = f"registry {self.location} is read-only: cannot {what}"
        if self.read_only:
            raise ReadOnlyRegistry(message)
        try:
            return self._with_retry(work, write=True)
        except sa.exc.DBAPIError as exc:
            if isinstance(exc, sa.exc.OperationalError) and "readonly" in str(exc.orig).lower():
                raise ReadOnlyRegistry(message) from exc  # e.g. a read-only mount we did not detect
            if _is_disk_full(exc):
                raise RegistryFull(self._disk_full_message(what)) from exc
            raise

    def _disk_full_message(self, what: str) -> str:
        if self.sqlite_path is None:
            return (f"registry {self.location}: the database server's disk is full, cannot {what};"
                    " free space on the server, then igx resume")
        try:
            free = f"{format_bytes(shutil.disk_usage(self.sqlite_path.parent).free)} free"
        except OSError:
            free = "free space unknown"
        return f"registry {self.location}: the disk is full ({free}), cannot {what}; free space, then igx resume"

    def enable_wal(self) -> None:
        """Switch a writable SQLite file to WAL (persistent in the file; a no-op once set).

        Runs on the raw DBAPI connection because the mode cannot change inside a transaction.
        """
        if self.sqlite_path is None or self.read_only:
            return

        def switch() -> None:
            raw = self.engine.raw_connection()
            try:
                raw.cursor().execute("PRAGMA journal_mode=WAL").fetchall()
            finally:
                raw.close()

        self._retry_locked(switch)

    def refresh_planner_statistics(self, table: str) -> None:
        """SQLite only: ANALYZE `table`, so the planner knows how its index keys spread. Without
        statistics it takes `status = 'queued'` for selective, and a claim among given ids walks
        the queue in creation order reading every older queued row (O(queue) per claim: most of a
        second behind 100,000 queued runs). PostgreSQL's autovacuum keeps statistics by itself."""
        if self.sqlite_path is None or self.read_only:
            return
        self.write(lambda conn: conn.exec_driver_sql(f"ANALYZE {table}"), what="refresh statistics")

    def warn_if_network_fs(self) -> None:
        if not self.on_network_fs or str(self.sqlite_path) in _warned_paths:
            return
        _warned_paths.add(str(self.sqlite_path))
        warnings.warn(
            f"registry {self.sqlite_path} is on a network file system; SQLite's locking is"
            " unreliable there and the registry can be corrupted: use a local disk, or PostgreSQL"
            " through IGX_DATABASE_URL",
            NetworkFilesystemWarning,
            stacklevel=3,
        )

    def close(self) -> None:
        self.engine.dispose()

    def _with_retry(self, work: Callable[[Connection], T], *, write: bool) -> T:
        def one_transaction() -> T:
            with self.engine.connect() as conn:
                if write:
                    conn.execution_options(**{_WRITE: True})
                with conn.begin():
                    return work(conn)

        return self._retry_locked(one_transaction)

    def _retry_locked(self, attempt: Callable[[], T]) -> T:
        delay = 0.02
        first_failure: float | None = None
        while True:
            try:
                return attempt()
            except (sa.exc.OperationalError, sqlite3.OperationalError) as exc:
                # raw DBAPI calls (the WAL switch while other processes create the file) raise
                # sqlite3's own error, unwrapped: it is the same contention, retried the same way
                if not _is_lock_contention(exc):
                    raise
                now = time.monotonic()
                first_failure = first_failure if first_failure is not None else now
                if now - first_failure >= self.retry_seconds:
                    raise RegistryError(
                        f"registry {self.location} stayed locked for"
                        f" {BUSY_TIMEOUT_MS // 1000 + self.retry_seconds:.0f} s; giving up"
                    ) from exc
                time.sleep(delay * (0.5 + random.random()))  # jitter: workers do not retry in step
                delay = min(delay * 2, MAX_BACKOFF_SECONDS)


def open_database(url: str, *, retry_seconds: float = RETRY_SECONDS) -> Database:
    """A `Database` for `url`; ConfigError for a URL or driver that cannot be used, or a SQLite
    file whose directory cannot be created."""
    try:
        db = Database(url, retry_seconds=retry_seconds)
    except ImportError as exc:
        raise ConfigError(_missing_driver(url, exc)) from exc
    except sa.exc.ArgumentError as exc:  # e.g. a query argument the dialect refuses
        raise ConfigError(f"cannot use registry URL {_without_password(url)}: {exc}; {VALID_URLS}") from exc
    if db.sqlite_path is not None and not db.sqlite_path.exists():
        paths.ensure_dir(db.sqlite_path.parent, what="registry directory")
    return db


VALID_URLS = "use a SQLite file (sqlite:////abs/path/registry.db) or PostgreSQL (postgresql://user@host/db)"
SUPPORTED_BACKENDS = ("sqlite", "postgresql")


def registry_url(url: str) -> sa.URL:
    """`url` parsed, with igx's default driver; ConfigError, naming the URL without its password
    and what is valid, for one that cannot be parsed, names another database, or is in memory."""
    shown = _without_password(url)
    try:
        parsed = with_default_driver(sa.make_url(url))
    except sa.exc.ArgumentError:
        raise ConfigError(f"registry URL {shown} is not a database URL; {VALID_URLS}") from None
    except ValueError as exc:  # SQLAlchemy turns the port into an int without checking it
        raise ConfigError(f"registry URL {shown} cannot be parsed ({_parse_problem(url, exc)}); {VALID_URLS}") from None
    backend = parsed.get_backend_name()
    if backend not in SUPPORTED_BACKENDS:
        raise ConfigError(f"registry URL {shown}: the registry supports SQLite and PostgreSQL, not {backend}; {VALID_URLS}")
    if backend == "sqlite" and _sqlite_file(parsed) is None:
        raise ConfigError(f"registry URL {shown} is an in-memory SQLite database, which every igx process"
                          f" (the command, each worker) would see empty; {VALID_URLS}")
    return parsed


def _parse_problem(url: str, exc: ValueError) -> str:
    try:
        urllib.parse.urlsplit(url).port
    except ValueError:
        return "its port is not a number"
    return str(exc)


def format_bytes(count: int) -> str:
    """1536 -> "1.5 KiB", 12288 -> "12 KiB": free space in a message."""
    size, unit = float(count), "B"
    for larger in ("KiB", "MiB", "GiB"):
        if size < 1024:
            break
        size, unit = size / 1024, larger
    return f"{size:.0f} {unit}" if unit == "B" or size >= 10 else f"{size:.1f} {unit}"


def with_default_driver(parsed: sa.URL) -> sa.URL:
    """A bare `postgresql://` URL means psycopg (3), the driver `igx[postgres]` installs;
    SQLAlchemy's own default would be psycopg2. An explicit `postgresql+driver://` is kept."""
    if parsed.drivername == "postgresql":
        return parsed.set(drivername="postgresql+psycopg")
    return parsed


def _missing_driver(url: str, exc: ImportError) -> str:
    shown = _without_password(url)
    if url.startswith("postgresql"):
        driver = exc.name or "psycopg"
        return f"registry URL {shown} needs the PostgreSQL driver {driver}: pip install 'igx[postgres]'"
    return f"cannot use registry URL {shown}: {exc}"


def _without_password(url: str) -> str:
    """`url` as messages show it; a pattern, not SQLAlchemy, so that it works on URLs that fail
    to parse too (a bad port is exactly such a URL)."""
    return paths.hide_passwords(url)


def upsert(conn: Connection, table: sa.Table, rows: Sequence[dict], keys: Sequence[str]) -> None:
    """Insert `rows`, overwriting the non-key columns of rows whose `keys` already exist."""
    if not rows:
        return
    statement = _dialect_insert(conn, table)
    updated = {name: statement.excluded[name] for name in rows[0] if name not in keys}
    statement = statement.on_conflict_do_update(index_elements=list(keys), set_=updated)
    conn.execute(statement, list(rows))


def insert_ignoring_conflicts(
    conn: Connection, table: sa.Table, rows: Sequence[dict], keys: Sequence[str]
) -> None:
    """Insert `rows`, skipping those whose `keys` already exist (a concurrent enqueue won)."""
    if rows:
        statement = _dialect_insert(conn, table).on_conflict_do_nothing(index_elements=list(keys))
        conn.execute(statement, list(rows))


def _dialect_insert(conn: Connection, table: sa.Table):  # type: ignore[no-untyped-def]
    """`INSERT ... ON CONFLICT` exists in both supported dialects, each with its own construct."""
    inserts = {"sqlite": sqlite.insert, "postgresql": postgresql.insert}
    if conn.dialect.name not in inserts:
        raise RegistryError(f"the registry supports SQLite and PostgreSQL, not {conn.dialect.name}")
    return inserts[conn.dialect.name](table)


def _create_engine(parsed: sa.URL, path: Path | None, read_only: bool) -> Engine:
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
        write = conn.get_execution_options().get(_WRITE, False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")


def _sqlite_file(parsed: sa.URL) -> Path | None:
    """The database file of a SQLite URL (plain or `file:` URI form); None for in-memory."""
    database = parsed.database or ""
    if database.startswith("file:"):
        database = urllib.parse.unquote(urllib.parse.urlsplit(database).path)
    if database in ("", ":memory:") or parsed.query.get("mode") == "memory":
        return None
    return Path(database).expanduser().absolute()


def _is_read_only(parsed: sa.URL, path: Path | None) -> bool:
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


def _is_lock_contention(exc: Exception) -> bool:
    text = str(getattr(exc, "orig", exc)).lower()
    if "locked" in text or "busy" in text:
        return True
    # PostgreSQL: serialization failure, deadlock, lock not available
    orig = getattr(exc, "orig", exc)
    code = getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)
    return code in ("40001", "40P01", "55P03")


def _is_disk_full(exc: sa.exc.DBAPIError) -> bool:
    """SQLITE_FULL ("database or disk is full"), or PostgreSQL's disk_full (SQLSTATE 53100)."""
    orig = getattr(exc, "orig", exc)
    if getattr(orig, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL:
        return True
    if "database or disk is full" in str(orig).lower():
        return True
    return (getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)) == "53100"


def _on_network_fs(path: Path) -> bool:
    fstype = filesystem_type(path)
    return fstype is not None and fstype.lower() in NETWORK_FILESYSTEMS


def filesystem_type(path: Path) -> str | None:
    """The file-system type holding `path`, from /proc/mounts (None where there is none)."""
    try:
        with open("/proc/mounts", encoding="utf-8", errors="replace") as handle:
            mounts = [line.split()[1:3] for line in handle if len(line.split()) >= 3]
    except OSError:
        return None
    target = path if path.exists() else path.parent
    target = target.resolve()
    best: tuple[int, str] | None = None
    for mount_point, fstype in mounts:
        mount = Path(mount_point.replace("\\040", " "))  # /proc/mounts escapes spaces as \040
        if target == mount or mount in target.parents:
            depth = len(mount.parts)
            if best is None or depth >= best[0]:
                best = (depth, fstype)
    return best[1] if best else None


def _dispose_in_forked_children(engine: Engine) -> None:
    """A forked child must not reuse its parent's SQLite connections (that corrupts locks)."""
    if not hasattr(os, "register_at_fork"):
        return
    ref = weakref.ref(engine)

    def drop_inherited_connections() -> None:
        inherited = ref()
        if inherited is not None:
            inherited.dispose(close=False)

    os.register_at_fork(after_in_child=drop_inherited_connections)
