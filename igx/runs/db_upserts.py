"""`INSERT ... ON CONFLICT` on both supported dialects: the idempotent writes of the registry.

Metric rows, evaluations, tags and the schema's meta rows are upserted on their keys, so a replay
after a resume writes nothing twice; new runs are inserted skipping those a concurrent enqueue
already added.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import Connection

from igx.errors import RegistryError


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
