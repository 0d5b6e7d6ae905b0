"""Runs carried between registries: every stored row of a run read as it is, and runs written
back under the ids they already have (`igx export bundle` / `igx import`).

A run is the same run in two registries when its id and its definition (group, algo, env, seed,
frame budget, configuration, creation time) agree; its results may then differ only by one
holding points the other has not reached yet. Importing adds what is missing; a definition or a
point that differs is a conflict, and the whole import is refused in its one transaction.

An attempt in progress does not travel: a run that was `running` (or `lost`) in its source has no
worker here, so its claim token is dropped and it arrives `interrupted` when its checkpoint came
along (`igx resume` continues it from there) or `lost` when not (its checkpoint path is cleared:
`igx resume` trains it again from the start, which reproduces the same points).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from datetime import datetime

import sqlalchemy as sa
from sqlalchemy.engine import Connection

from igx.errors import IgxError
from igx.runs.db import database_now
from igx.runs.records import ENDED_STATUSES, iso_utc
from igx.runs.schema import evaluations, metrics, run_annotations, run_tags, runs, status_events
from igx.runs.schema import effective_status

READ_CHUNK = 50  # runs read per transaction: a run may hold tens of thousands of metric rows
IDENTITY = ("name", "group_hash", "algo", "env", "seed", "frames_total", "config_json", "created_at")
EVALUATION_FIELDS = ("return_mean", "return_std", "episode_length_mean", "success_rate", "episodes")
UNFINISHED = ("running", "lost")  # stored statuses of an attempt that had not ended
LIVE_HERE = ("running", "stalled")  # effective statuses of a run a worker here still holds


class ImportConflict(IgxError):
    """The bundle and the registry disagree about a run: nothing was imported."""


@dataclass
class RunData:
    """One run with everything the registry holds about it, as plain values."""

    row: dict  # the `runs` row, every column
    events: list[dict] = field(default_factory=list)  # status, at, message; oldest first
    evaluations: list[dict] = field(default_factory=list)  # frames and EVALUATION_FIELDS, by frames
    metrics: list[tuple[str, int, float | None]] = field(default_factory=list)  # by key, frames
    tags: dict[str, str] = field(default_factory=dict)
    notes: list[dict] = field(default_factory=list)  # at, text; oldest first
    effective_status: str | None = None  # as its registry read it when it was exported

    @property
    def id(self) -> str:
        return self.row["id"]


@dataclass
class ImportReport:
    created: list[str] = field(default_factory=list)
    extended: list[str] = field(default_factory=list)  # already here, the bundle added points
    unchanged: list[str] = field(default_factory=list)
    tags_kept: list[tuple[str, str]] = field(default_factory=list)  # (run, key) where ours differed


# -- reading ---------------------------------------------------------------------------------


def read_runs(registry, run_ids: list[str], *, with_metrics: bool = True) -> Iterator[RunData]:
    """The runs of `run_ids` in that order, READ_CHUNK at a time, each chunk one snapshot; without
    their training metrics (most of a run's rows) where `with_metrics` is false."""
    for start in range(0, len(run_ids), READ_CHUNK):
        chunk = run_ids[start:start + READ_CHUNK]

        def read(conn: Connection) -> list[RunData]:
            now = database_now(conn)
            rows = {row["id"]: dict(row) for row in conn.execute(sa.select(runs).where(runs.c.id.in_(chunk))).mappings()}
            found = {run_id: RunData(row, effective_status=effective_status(row, now)) for run_id, row in rows.items()}
            _read_children(conn, found, with_metrics)
            return [found[run_id] for run_id in chunk if run_id in found]

        yield from registry._db.read(read)


def _read_children(conn: Connection, found: dict[str, RunData], with_metrics: bool) -> None:
    ids = list(found)
    events = sa.select(status_events).where(status_events.c.run_id.in_(ids))
    for row in conn.execute(events.order_by(status_events.c.at, status_events.c.id)).mappings():
        found[row["run_id"]].events.append({"status": row["status"], "at": row["at"], "message": row["message"]})
    points = sa.select(evaluations).where(evaluations.c.run_id.in_(ids)).order_by(evaluations.c.frames)
    for row in conn.execute(points).mappings():
        found[row["run_id"]].evaluations.append({name: row[name] for name in ("frames", *EVALUATION_FIELDS)})
    if with_metrics:
        series = sa.select(metrics).where(metrics.c.run_id.in_(ids)).order_by(metrics.c.key, metrics.c.frames)
        for row in conn.execute(series).mappings():
            found[row["run_id"]].metrics.append((row["key"], row["frames"], _number(row["value"])))
    for row in conn.execute(sa.select(run_tags).where(run_tags.c.run_id.in_(ids)).order_by(run_tags.c.key)).mappings():
        found[row["run_id"]].tags[row["key"]] = row["value"]
    notes = sa.select(run_annotations).where(run_annotations.c.run_id.in_(ids))
    for row in conn.execute(notes.order_by(run_annotations.c.at, run_annotations.c.id)).mappings():
        found[row["run_id"]].notes.append({"at": row["at"], "text": row["text"]})


def _number(value: float | None) -> float | None:
    """A metric value: NaN and NULL are one (SQLite stores a NaN as NULL)."""
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value


# -- arriving --------------------------------------------------------------------------------


def arriving_row(data: RunData, checkpoint_here: str | None, source: str = "a bundle") -> tuple[dict, str | None]:
    """The row a run arrives with, and the history line saying why it differs from its source's
    (None when it does not): an unfinished attempt keeps no claim and no worker."""
    row = dict(data.row, claim_token=None, stop_requested=False)
    if checkpoint_here is not None:
        row["checkpoint_path"] = checkpoint_here
    if row["status"] not in UNFINISHED:
        return row, None
    was = data.effective_status or row["status"]
    where = f" on {row['host']}" if row.get("host") else ""
    if checkpoint_here is not None:
        row.update(status="interrupted", finished_at=row["updated_at"])
        return row, (f"imported from {source}: it was {was}{where} at {row['frames']} frames when exported; its checkpoint"
                     f" came along, so `igx resume {row['id']}` continues it here")
    row.update(status="lost", checkpoint_path=None, checkpoint_sha256=None, checkpoint_frames=None)
    return row, (f"imported from {source}: it was {was}{where} at {row['frames']} frames when exported, without its"
                 f" checkpoint; `igx resume {row['id']}` trains it again from the start")


# -- writing ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Arrival:
    """A run of a bundle and where its checkpoint now lies in this registry's storage (if it came)."""

    data: RunData
    checkpoint_here: str | None = None


def import_runs(registry, arrivals: Callable[[], Iterable[Arrival]], source: str = "a bundle") -> ImportReport:
    """Write every arriving run in one transaction; ImportConflict (nothing written) on the first
    disagreement. `arrivals` is called afresh if the transaction has to be retried; `source`
    names the bundle in the runs' history."""

    def work(conn: Connection) -> ImportReport:
        now = database_now(conn)
        report = ImportReport()
        for arrival in arrivals():
            _import_one(conn, arrival, now, report, source)
        return report

    return registry._db.write(work, what="import runs")


def _import_one(conn: Connection, arrival: Arrival, now: datetime, report: ImportReport, source: str) -> None:
    data = arrival.data
    row, history = arriving_row(data, arrival.checkpoint_here, source)
    stored = conn.execute(sa.select(runs).where(runs.c.id == data.id)).mappings().first()
    if stored is None:
        _refuse_seed_clash(conn, row)
        conn.execute(sa.insert(runs).values(**row))
        _add_children(conn, data, data.events, data.evaluations, data.metrics, data.notes)
        _add_tags(conn, data.id, data.tags, {}, report)
        _add_history(conn, data.id, row["status"], now, history or f"imported from {source}")
        report.created.append(data.id)
        return
    _refuse_other_definition(data.id, row, stored)
    new_points = _new_evaluations(conn, data), _new_metrics(conn, data)
    newer = _row_is_newer(row, stored)
    if not (newer or any(new_points)):
        _add_tags(conn, data.id, data.tags, _stored_tags(conn, data.id), report)
        report.unchanged.append(data.id)
        return
    if effective_status(stored, now) in LIVE_HERE:
        raise ImportConflict(f"run {data.id} is being trained in this registry ({stored['status']}) and the bundle"
                             " holds newer results for it: import again once it has ended (or `igx stop` it);"
                             " nothing imported")
    events = [e for e in data.events if _event_key(e) not in _stored_events(conn, data.id)]
    notes = [n for n in data.notes if (n["at"], n["text"]) not in _stored_notes(conn, data.id)]
    _add_children(conn, data, events, *new_points, notes)
    _add_tags(conn, data.id, data.tags, _stored_tags(conn, data.id), report)
    if newer:
        changed = {name: value for name, value in row.items() if name != "id" and name not in IDENTITY}
        conn.execute(sa.update(runs).where(runs.c.id == data.id).values(**changed))
    status = row["status"] if newer else stored["status"]
    _add_history(conn, data.id, status, now, history or f"newer results imported from {source}")
    report.extended.append(data.id)


def _refuse_seed_clash(conn: Connection, row: dict) -> None:
    query = sa.select(runs.c.id).where(runs.c.group_hash == row["group_hash"], runs.c.seed == row["seed"])
    other = conn.execute(query).scalar()
    if other is not None:
        raise ImportConflict(
            f"run {row['id']} ({row['name']}, group {row['group_hash']}) is the seed {row['seed']} that this"
            f" registry already holds as run {other}: both were trained, so one must go first (`igx rm {other}`,"
            f" or export without {row['id']}); nothing imported")


def _refuse_other_definition(run_id: str, row: dict, stored) -> None:
    differing = [name for name in IDENTITY if row[name] != stored[name]]
    if differing:
        raise ImportConflict(f"run {run_id} in the bundle is not this registry's run {run_id}: its"
                             f" {', '.join(differing)} differ; nothing imported")


def _new_evaluations(conn: Connection, data: RunData) -> list[dict]:
    query = sa.select(evaluations).where(evaluations.c.run_id == data.id)
    stored = {row["frames"]: row for row in conn.execute(query).mappings()}
    fresh = []
    for point in data.evaluations:
        here = stored.get(point["frames"])
        if here is None:
            fresh.append(point)
        elif any(here[name] != point[name] for name in EVALUATION_FIELDS):
            raise ImportConflict(f"run {data.id}: the bundle's evaluation at {point['frames']} frames differs from"
                                 " this registry's; nothing imported")
    return fresh


def _new_metrics(conn: Connection, data: RunData) -> list[tuple[str, int, float | None]]:
    query = sa.select(metrics.c.key, metrics.c.frames, metrics.c.value).where(metrics.c.run_id == data.id)
    stored = {(key, frames): _number(value) for key, frames, value in conn.execute(query)}
    fresh = []
    for key, frames, value in data.metrics:
        if (key, frames) not in stored:
            fresh.append((key, frames, value))
        elif stored[(key, frames)] != _number(value):
            raise ImportConflict(f"run {data.id}: the bundle's metric {key} at {frames} frames differs from this"
                                 " registry's; nothing imported")
    return fresh


def _row_is_newer(row: dict, stored) -> bool:
    """Whether the arriving row is further along than the stored one (more frames, or ended
    where the stored one had not)."""
    if row["frames"] != stored["frames"]:
        return row["frames"] > stored["frames"]
    return row["status"] in ENDED_STATUSES and stored["status"] not in ENDED_STATUSES


def _add_children(conn: Connection, data: RunData, events, points, series, notes) -> None:
    run_id = data.id
    if events:
        conn.execute(sa.insert(status_events), [{"run_id": run_id, **event} for event in events])
    if points:
        conn.execute(sa.insert(evaluations), [{"run_id": run_id, **point} for point in points])
    if series:
        rows = [{"run_id": run_id, "key": key, "frames": frames, "value": value} for key, frames, value in series]
        conn.execute(sa.insert(metrics), rows)
    if notes:
        conn.execute(sa.insert(run_annotations), [{"run_id": run_id, **note} for note in notes])


def _add_tags(conn: Connection, run_id: str, tags: dict, stored: dict, report: ImportReport) -> None:
    """Tags are people's labels: one this registry lacks is added, one it has keeps its value here."""
    missing = [{"run_id": run_id, "key": key, "value": value} for key, value in tags.items() if key not in stored]
    report.tags_kept.extend((run_id, key) for key, value in tags.items() if key in stored and stored[key] != value)
    if missing:
        conn.execute(sa.insert(run_tags), missing)


def _add_history(conn: Connection, run_id: str, status: str, now: datetime, message: str) -> None:
    conn.execute(sa.insert(status_events).values(run_id=run_id, status=status, at=now, message=message))


def _stored_tags(conn: Connection, run_id: str) -> dict:
    query = sa.select(run_tags.c.key, run_tags.c.value).where(run_tags.c.run_id == run_id)
    return dict(conn.execute(query).all())


def _stored_events(conn: Connection, run_id: str) -> set[tuple]:
    query = sa.select(status_events).where(status_events.c.run_id == run_id)
    return {_event_key(row) for row in conn.execute(query).mappings()}


def _event_key(event) -> tuple:
    return event["status"], iso_utc(event["at"]), event["message"]


def _stored_notes(conn: Connection, run_id: str) -> set[tuple]:
    query = sa.select(run_annotations.c.at, run_annotations.c.text).where(run_annotations.c.run_id == run_id)
    return {(at, text) for at, text in conn.execute(query)}
