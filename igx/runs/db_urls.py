"""Registry URLs: which ones igx can use, and the one-line messages for those it cannot.

Only a SQLite *file* or PostgreSQL can be a registry: an in-memory SQLite database exists inside
one process, and the CLI and every worker are separate processes, each of which would see its own
empty registry. A URL is named in messages without its password (`paths.hide_passwords`).
"""

from __future__ import annotations

import urllib.parse
from pathlib import Path

import sqlalchemy as sa

from igx.errors import ConfigError
from igx.runs import paths

VALID_URLS = "use a SQLite file (sqlite:////abs/path/registry.db) or PostgreSQL (postgresql://user@host/db)"
SUPPORTED_BACKENDS = ("sqlite", "postgresql")


def registry_url(url: str) -> sa.URL:
    """`url` parsed, with igx's default driver; ConfigError, naming the URL without its password
    and what is valid, for one that cannot be parsed, names another database, or is in memory."""
    shown = without_password(url)
    try:
        parsed = with_default_driver(sa.make_url(url))
    except sa.exc.ArgumentError:
        raise ConfigError(f"registry URL {shown} is not a database URL; {VALID_URLS}") from None
    except ValueError as exc:  # SQLAlchemy turns the port into an int without checking it
        raise ConfigError(f"registry URL {shown} cannot be parsed ({_parse_problem(url, exc)}); {VALID_URLS}") from None
    backend = parsed.get_backend_name()
    if backend not in SUPPORTED_BACKENDS:
        raise ConfigError(f"registry URL {shown}: the registry supports SQLite and PostgreSQL, not {backend}; {VALID_URLS}")
    if backend == "sqlite" and sqlite_file(parsed) is None:
        raise ConfigError(f"registry URL {shown} is an in-memory SQLite database, which every igx process"
                          f" (the command, each worker) would see empty; {VALID_URLS}")
    return parsed


def _parse_problem(url: str, exc: ValueError) -> str:
    try:
        urllib.parse.urlsplit(url).port
    except ValueError:
        return "its port is not a number"
    return str(exc)


def with_default_driver(parsed: sa.URL) -> sa.URL:
    """A bare `postgresql://` URL means psycopg (3), the driver `igx[postgres]` installs;
    SQLAlchemy's own default would be psycopg2. An explicit `postgresql+driver://` is kept."""
    if parsed.drivername == "postgresql":
        return parsed.set(drivername="postgresql+psycopg")
    return parsed


def sqlite_file(parsed: sa.URL) -> Path | None:
    """The database file of a SQLite URL (plain or `file:` URI form); None for in-memory."""
    database = parsed.database or ""
    if database.startswith("file:"):
        database = urllib.parse.unquote(urllib.parse.urlsplit(database).path)
    if database in ("", ":memory:") or parsed.query.get("mode") == "memory":
        return None
    return Path(database).expanduser().absolute()


def missing_driver_message(url: str, exc: ImportError) -> str:
    """What to install when the driver a URL names cannot be imported."""
    shown = without_password(url)
    if url.startswith("postgresql"):
        driver = exc.name or "psycopg"
        return f"registry URL {shown} needs the PostgreSQL driver {driver}: pip install 'igx[postgres]'"
    return f"cannot use registry URL {shown}: {exc}"


def without_password(url: str) -> str:
    """`url` as messages show it; a pattern, not SQLAlchemy, so that it works on URLs that fail
    to parse too (a bad port is exactly such a URL)."""
    return paths.hide_passwords(url)
