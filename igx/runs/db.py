"""Session discipline: one short transaction per operation, on SQLite or any SQLAlchemy URL.

SQLite under many worker processes is where "database is locked" comes from (Optuna #820, MLflow
#6490). The cure here: WAL (readers never block the writer), `busy_timeout` 30 s, `BEGIN IMMEDIATE`
for every write, short transactions, and a jittered back-off that keeps retrying a locked write for
at least RETRY_SECONDS beyond the busy timeout. This module holds `Database` (those rules), its
errors, the registry's clock and the network file-system check; the URLs igx accepts are in
`db_urls.py`, the engine and its SQLite hooks in `db_engine.py`, the upserts in `db_upserts.py`.

A registry on a full disk fails its writes with `RegistryFull`, which the CLI reports with exit
status 1 (not a usage error) and the worker catches to checkpoint and stop.
"""

from __future__ import annotations

import random
import shutil
import sqlite3
import time
import warnings
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import TypeVar

import sqlalchemy as sa
from sqlalchemy.engine import Connection

from igx.errors import ConfigError, RegistryError
from igx.runs import paths
from igx.runs.db_engine import BUSY_TIMEOUT_MS, WRITE_OPTION, create_engine, dispose_in_forked_children
from igx.runs.db_engine import is_disk_full, is_lock_contention, is_read_only
from igx.runs.db_urls import VALID_URLS, missing_driver_message, registry_url, sqlite_file, without_password

T = TypeVar("T")

RETRY_SECONDS = 120.0  # after the first "locked" failure, which already waited BUSY_TIMEOUT_MS
MAX_BACKOFF_SECONDS = 5.0
NETWORK_FILESYSTEMS = ("nfs", "nfs4", "cifs", "smb3", "smbfs", "fuse.sshfs")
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
        self.sqlite_path = sqlite_file(parsed) if self.dialect == "sqlite" else None
        self.read_only = is_read_only(parsed, self.sqlite_path)
        self.on_network_fs = self.sqlite_path is not None and _on_network_fs(self.sqlite_path)
        self.engine = create_engine(parsed, self.sqlite_path, self.read_only)
        dispose_in_forked_children(self.engine)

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
            if is_disk_full(exc):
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
                    conn.execution_options(**{WRITE_OPTION: True})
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
                if not is_lock_contention(exc):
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
        raise ConfigError(missing_driver_message(url, exc)) from exc
    except sa.exc.ArgumentError as exc:  # e.g. a query argument the dialect refuses
        raise ConfigError(f"cannot use registry URL {without_password(url)}: {exc}; {VALID_URLS}") from exc
    if db.sqlite_path is not None and not db.sqlite_path.exists():
        paths.ensure_dir(db.sqlite_path.parent, what="registry directory")
    return db


def format_bytes(count: int) -> str:
    """1536 -> "1.5 KiB", 12288 -> "12 KiB": free space in a message."""
    size, unit = float(count), "B"
    for larger in ("KiB", "MiB", "GiB"):
        if size < 1024:
            break
        size, unit = size / 1024, larger
    return f"{size:.0f} {unit}" if unit == "B" or size >= 10 else f"{size:.1f} {unit}"


def machine_now() -> datetime:
    """This machine's clock, in UTC."""
    return datetime.now(timezone.utc)


def database_now(conn: Connection) -> datetime:
    """The registry's one clock (docs/decisions.md "Heartbeats, lost and stalled runs"): a
    database server's own time, so that a client whose clock is off can neither make a live run
    look lost nor a dead one alive; SQLite has no server, and every writer shares this machine's
    clock."""
    if conn.dialect.name == "postgresql":
        return conn.execute(sa.select(sa.func.now())).scalar_one().astimezone(timezone.utc)
    return machine_now()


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
