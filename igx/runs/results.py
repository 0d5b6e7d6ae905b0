"""What runs leave behind: evaluation points, metric rows and status history.

Evaluations are keyed by (run, frames) and metrics by (run, key, frames), both upserted, so a
replay after a resume writes nothing twice; a worker's writes are fenced by its claim.
"""

from __future__ import annotations

import sqlalchemy as sa
from sqlalchemy.engine import Connection

from igx.runs.db import Database, database_now
from igx.runs.db_upserts import upsert
from igx.runs.faults import fault_point
from igx.runs.records import Evaluation, StatusEvent
from igx.runs.schema import evaluation_from_row, evaluation_values, evaluations, event_from_row, metrics, runs
from igx.runs.schema import status_events
from igx.runs.transitions import check_claim


class RunResults:
    """The registry's methods for evaluations, metrics and status events (part of `Registry`)."""

    _db: Database  # set by Registry.__init__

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
            check_claim(conn, run_id, claim, "add evaluations")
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
            check_claim(conn, run_id, claim, "add metrics")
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
