"""What a worker reports about the runs it holds: heartbeats, progress, stop requests seen, and
where a run's checkpoint and log are.

A heartbeat is the proof of life that keeps a running run from reading `lost` (liveness.py); its
progress sets the stall limit. Every write here is fenced by the run's claim when one is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import sqlalchemy as sa
from sqlalchemy.engine import Connection

from igx.errors import UnknownRun
from igx.runs.db import Database, database_now
from igx.runs.faults import fault_point
from igx.runs.liveness import STALL_FACTOR
from igx.runs.schema import add_events, event_row, runs
from igx.runs.transitions import check_claim, fenced


@dataclass(frozen=True)
class Progress:
    """What a heartbeat reports of one run: frames done, and the longest time between two
    progress steps its worker has seen (a multiple of it is the run's stall limit)."""

    frames: int
    longest_gap_seconds: float


@dataclass(frozen=True)
class Beat:
    """A heartbeat's (or a between-updates look's) answer: runs asked to stop, runs no longer held."""

    stop: set[str]
    gone: set[str]


class WorkerReports:
    """The registry's methods a worker calls while it trains its runs (part of `Registry`)."""

    _db: Database  # set by Registry.__init__

    def heartbeat(self, claims: dict[str, str], progress: dict[str, Progress] | None = None) -> Beat:
        """Refresh the heartbeat of the runs whose claims (run id -> claim token) still hold, with
        their progress (frames, and the longest gap between progress steps seen, which sets the
        stall limit). Returns the ids whose stop was requested and those whose claim is gone
        (requeued, taken over, deleted). A run marked lost by mistake (a long pause, a partition)
        and not requeued since comes back to running."""

        def beat(conn: Connection) -> Beat:
            now = database_now(conn)
            columns = (runs.c.id, runs.c.status, runs.c.stop_requested, runs.c.frames, runs.c.claim_token)
            query = sa.select(*columns).where(runs.c.id.in_(list(claims)), runs.c.status.in_(("running", "lost")))
            rows = [row for row in conn.execute(query).mappings().all() if row["claim_token"] == claims[row["id"]]]
            stop: set[str] = set()
            for row in rows:
                values: dict = {"heartbeat_at": now, "updated_at": now, "status": "running"}
                mine = (progress or {}).get(row["id"])
                if mine is not None:
                    values.update(stall_after=STALL_FACTOR * mine.longest_gap_seconds)
                    if int(mine.frames) != row["frames"]:
                        values.update(frames=int(mine.frames), progress_at=now)
                conn.execute(sa.update(runs).where(runs.c.id == row["id"]).values(**values))
                if row["status"] == "lost":
                    add_events(conn, [event_row(row["id"], "running", now, "heartbeat resumed")])
                if row["stop_requested"]:
                    stop.add(row["id"])
            return Beat(stop=stop, gone=set(claims) - {row["id"] for row in rows})

        return self._db.write(beat, what="record a heartbeat")

    def stop_requests(self, claims: dict[str, str]) -> Beat:
        """What a worker checks between updates (one short read): which of its runs were asked to
        stop, and which it no longer holds."""

        def look(conn: Connection) -> Beat:
            query = sa.select(runs.c.id, runs.c.claim_token, runs.c.stop_requested)
            rows = {row["id"]: row for row in conn.execute(query.where(runs.c.id.in_(list(claims)))).mappings()}
            gone = {rid for rid, token in claims.items() if rid not in rows or rows[rid]["claim_token"] != token}
            stop = {rid for rid, row in rows.items() if rid not in gone and row["stop_requested"]}
            return Beat(stop=stop, gone=gone)

        return self._db.read(look)

    def update_progress(
        self, run_id: str, *, frames: int, last_eval_return: float | None = None, claim: str | None = None
    ) -> None:
        """The run's frames (and last evaluation's return). Frames that moved move `progress_at`
        as a heartbeat's do: the sink's flushes write the frames more often than heartbeats, and a
        heartbeat then sees nothing new, so a run written only here would read stalled while it
        trains."""
        values: dict = {"frames": int(frames)}
        if last_eval_return is not None:
            values["last_eval_return"] = float(last_eval_return)
        self._update(run_id, values, what="record progress", claim=claim, progress=True)

    def record_checkpoint(self, run_id: str, *, path: str, sha256: str, frames: int,
                          claim: str | None = None) -> None:
        """Point the run at a checkpoint already written durably (docs/decisions.md "Checkpoints")."""
        values = dict(checkpoint_path=path, checkpoint_sha256=sha256, checkpoint_frames=int(frames))
        self._update(run_id, values, what="record a checkpoint", claim=claim)
        fault_point("checkpoint_recorded")

    def set_log_path(self, run_id: str, path: str, claim: str | None = None) -> None:
        self._update(run_id, {"log_path": path}, what="record a log path", claim=claim)

    def _update(self, run_id: str, values: dict, *, what: str, claim: str | None = None,
                progress: bool = False) -> None:
        statement = sa.update(runs).where(fenced(run_id, claim))

        def apply(conn: Connection) -> None:
            now = database_now(conn)
            moved = {"progress_at": sa.case((runs.c.frames != values["frames"], now), else_=runs.c.progress_at)} \
                if progress else {}
            if conn.execute(statement.values(**values, **moved, updated_at=now)).rowcount == 0:
                check_claim(conn, run_id, claim, what)  # says which: no such run, or the claim is gone
                raise UnknownRun(f"no run with id '{run_id}'")

        self._db.write(apply, what=what)
