"""One clock: on PostgreSQL, heartbeats and liveness use the server's `now()`, so a client whose
clock is off can neither make a live run look lost nor a dead one look alive."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import pytest

from igx.runs import db as db_module
from igx.runs.heartbeats import Progress
from igx.runs.records import NewRun, WorkerIdentity
from igx.runs.registry import Registry

ELSEWHERE = WorkerIdentity("other-node.example", 4242, 1.0e9)  # liveness can only go by the heartbeat


def clock_off_by(monkeypatch, seconds: float) -> None:
    monkeypatch.setattr(db_module, "machine_now", lambda: datetime.now(timezone.utc) + timedelta(seconds=seconds))


@pytest.mark.parametrize("skew", [-90.0, 90.0])
def test_a_client_clock_that_is_off_changes_no_verdict(pg_url, monkeypatch, skew):
    with Registry(pg_url) as registry:
        registry.add_runs([NewRun("g", "ppo", "late_explore", 0, 1000, {})])
        clock_off_by(monkeypatch, skew)  # the worker's machine: its clock is 90 s behind, or ahead
        (run,) = registry.claim(ELSEWHERE, group="g")
        registry.heartbeat({run.id: run.claim_token}, {run.id: Progress(2048, 1.0)})
        assert registry.get(run.id).status == "running"
        clock_off_by(monkeypatch, -skew)  # a reader whose clock is off the other way
        assert registry.get(run.id).status == "running"
        assert registry.mark_lost() == []
        monkeypatch.undo()
        beat = registry.get(run.id).heartbeat_at
        assert abs((beat - datetime.now(timezone.utc)).total_seconds()) < 30  # the server's time


def test_a_dead_run_is_lost_whatever_the_client_clock_says(pg_url, monkeypatch):
    with Registry(pg_url) as registry:
        registry.add_runs([NewRun("g", "ppo", "late_explore", 0, 1000, {})])
        (run,) = registry.claim(ELSEWHERE, group="g")
        with registry._db.engine.begin() as conn:  # its last heartbeat: two minutes ago, server time
            conn.exec_driver_sql("update runs set heartbeat_at = (now() at time zone 'utc') - interval '2 minutes'")
        clock_off_by(monkeypatch, -3600.0)  # a reader an hour behind would think it just beat
        assert registry.get(run.id).status == "lost"
        assert registry.mark_lost() == [run.id]
