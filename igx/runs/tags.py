"""Finding runs again and telling them apart: tags, notes, group-hash prefixes, id candidates.

`RunFinding` is part of `Registry` (it uses the registry's `_db`): every method is one short
transaction, like the rest of the registry. Tags and notes live in their own tables
(`schema.run_tags`, `schema.run_annotations`): writing them never touches a `runs` row, so it can
neither move a running run's status nor invalidate its worker's claim token.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import datetime

import sqlalchemy as sa
from sqlalchemy.engine import Connection

from igx.errors import ConfigError, UnknownRun
from igx.runs.db import Database, database_now
from igx.runs.db_upserts import upsert
from igx.runs.records import iso_utc
from igx.runs.schema import run_annotations, run_tags, runs

MAX_TAG_KEY = 64  # the column's width
# SQLite allows 32,766 bound parameters a statement: ids are looked up in slices well below that.
IDS_PER_QUERY = 500
_HEX_DIGITS = frozenset("0123456789abcdef")


@dataclass(frozen=True)
class Note:
    run_id: str
    at: datetime
    text: str

    def to_json(self) -> dict:
        return {"at": iso_utc(self.at), "text": self.text}


def tag_filter(tags: dict[str, str]) -> list[sa.ColumnElement]:
    """WHERE clauses on `runs` keeping the runs that carry every (key, value) of `tags`."""
    return [runs.c.id.in_(sa.select(run_tags.c.run_id).where(run_tags.c.key == key, run_tags.c.value == value))
            for key, value in tags.items()]


def _slices(ids: list[str]) -> Iterator[list[str]]:
    for start in range(0, len(ids), IDS_PER_QUERY):
        yield ids[start:start + IDS_PER_QUERY]


def _check_runs_exist(conn: Connection, run_ids: Iterable[str]) -> None:
    """UnknownRun for an id that is gone (deleted since the person's prefix was resolved)."""
    wanted = list(dict.fromkeys(run_ids))
    present = set(conn.execute(sa.select(runs.c.id).where(runs.c.id.in_(wanted))).scalars())
    missing = [run_id for run_id in wanted if run_id not in present]
    if missing:
        raise UnknownRun(f"no run with id '{missing[0]}'")


class RunFinding:
    """The registry's methods for tags, notes, group prefixes and completion candidates."""

    _db: Database  # set by Registry.__init__

    def set_tags(self, run_ids: list[str], tags: dict[str, str], remove: Iterable[str] = ()) -> dict[str, dict]:
        """Set `tags` (key -> value, replacing a key's old value) and remove the keys in `remove`
        on each run of `run_ids` (full ids); returns every run's tags afterwards."""
        removed = sorted(set(remove))
        rows = [{"run_id": run_id, "key": key, "value": value} for run_id in run_ids for key, value in tags.items()]

        def write(conn: Connection) -> dict[str, dict]:
            _check_runs_exist(conn, run_ids)
            if removed:
                conn.execute(sa.delete(run_tags).where(run_tags.c.run_id.in_(list(run_ids)),
                                                       run_tags.c.key.in_(removed)))
            upsert(conn, run_tags, rows, keys=["run_id", "key"])
            return _tags_of(conn, list(run_ids))

        return self._db.write(write, what="write tags")

    def add_note(self, run_id: str, text: str) -> Note:
        """Append a note to the run `run_id` (a full id), stamped with the registry's clock."""

        def write(conn: Connection) -> Note:
            _check_runs_exist(conn, [run_id])
            at = database_now(conn)
            conn.execute(sa.insert(run_annotations).values(run_id=run_id, at=at, text=text))
            return Note(run_id, at, text)

        return self._db.write(write, what="add a note")

    def tags_for(self, run_ids: list[str]) -> dict[str, dict[str, str]]:
        """Each run's tags (key -> value, by key); {} for a run without any."""
        return self._db.read(lambda conn: _tags_of(conn, run_ids))

    def notes_for(self, run_ids: list[str]) -> dict[str, list[Note]]:
        """Each run's notes, oldest first; [] for a run without any."""

        def read(conn: Connection) -> dict[str, list[Note]]:
            found: dict[str, list[Note]] = {run_id: [] for run_id in run_ids}
            for chunk in _slices(list(dict.fromkeys(run_ids))):
                query = sa.select(run_annotations).where(run_annotations.c.run_id.in_(chunk))
                for row in conn.execute(query.order_by(run_annotations.c.at, run_annotations.c.id)).mappings():
                    found[row["run_id"]].append(Note(row["run_id"], row["at"], row["text"]))
            return found

        return self._db.read(read)

    def resolve_group(self, text: str) -> str | None:
        """The group hash that `text` is, or is the unique prefix of; None when no group matches;
        ConfigError naming the candidates when several do."""
        prefix = text.strip().lower()
        if not prefix or not set(prefix) <= _HEX_DIGITS:  # hashes are hex; LIKE stays literal
            return None
        matches = [group for group, _ in self.group_candidates(prefix, limit=6)]
        if prefix in matches or len(matches) == 1:
            return prefix if prefix in matches else matches[0]
        if len(matches) > 1:
            shown = ", ".join(matches[:5]) + (", ..." if len(matches) > 5 else "")
            raise ConfigError(f"--group {text} is ambiguous: it is the prefix of groups {shown}; type more of the hash")
        return None

    def group_candidates(self, prefix: str, limit: int = 50) -> list[tuple[str, str]]:
        """(group hash, 'env algo') of the groups whose hash starts with `prefix`, by hash."""
        if not set(prefix) <= _HEX_DIGITS:
            return []
        query = (sa.select(runs.c.group_hash, sa.func.min(runs.c.env), sa.func.min(runs.c.algo))
                 .where(runs.c.group_hash.like(prefix + "%")).group_by(runs.c.group_hash)
                 .order_by(runs.c.group_hash).limit(limit))
        rows = self._db.read(lambda conn: conn.execute(query).all())
        return [(group, f"{env} {algo}") for group, env, algo in rows]

    def id_candidates(self, prefix: str, limit: int = 50) -> list[tuple[str, str]]:
        """(id, name) of the runs whose id starts with `prefix`, most recent first."""
        prefix = prefix.strip().lower()
        if not set(prefix) <= _HEX_DIGITS:
            return []
        query = (sa.select(runs.c.id, runs.c.name).where(runs.c.id.like(prefix + "%"))
                 .order_by(runs.c.created_at.desc(), runs.c.id).limit(limit))
        return [tuple(row) for row in self._db.read(lambda conn: conn.execute(query).all())]


def _tags_of(conn: Connection, run_ids: list[str]) -> dict[str, dict[str, str]]:
    found: dict[str, dict[str, str]] = {run_id: {} for run_id in run_ids}
    for chunk in _slices(list(dict.fromkeys(run_ids))):
        query = sa.select(run_tags).where(run_tags.c.run_id.in_(chunk)).order_by(run_tags.c.run_id, run_tags.c.key)
        for row in conn.execute(query).mappings():
            found[row["run_id"]][row["key"]] = row["value"]
    return found
