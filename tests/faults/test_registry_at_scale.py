"""What the load benchmark (`python -m igx.bench.registry_load`) found, guarded in the default suite:
`igx ls -q` must not decode every run's configuration (list_run_ids), and a claim among given ids
must not walk every older queued run (planner statistics after enqueueing)."""

from __future__ import annotations

import sqlite3

import pytest
import sqlalchemy as sa

from igx.runs.records import NewRun, WorkerIdentity
from igx.runs.registry import Registry

pytestmark = pytest.mark.faults


def queue(registry: Registry, group: str, count: int) -> list[str]:
    return [run.id for run in registry.add_runs([NewRun(group, "ppo", "example_1", s, 10, {"lr": 0.1})
                                                 for s in range(count)])]


def test_list_run_ids_is_list_runs_without_the_rows(tmp_path):
    path = tmp_path / "registry.db"
    with Registry(f"sqlite:///{path}") as registry:
        ids = queue(registry, "a", 6) + queue(registry, "b", 4)
        registry.claim(WorkerIdentity("elsewhere.example", 7, 1.0), run_ids=ids[:3], limit=3)
        registry.claim(WorkerIdentity.current(), run_ids=ids[3:4], limit=1)
        registry.set_status(ids[4], "failed", error="boom")
        with sqlite3.connect(path) as conn:  # the other host's runs went quiet an hour ago: lost
            conn.execute("update runs set heartbeat_at = datetime('now', '-1 hour') where host != ?",
                         (WorkerIdentity.current().host,))
        conn.close()
        assert set(registry.list_run_ids(status="lost", limit=None)) == set(ids[:3])
        assert registry.list_run_ids(status="running") == [ids[3]]  # its owner (this process) is alive
        for selection in ({}, {"status": "lost"}, {"status": "running"}, {"status": ["queued", "failed"]},
                          {"group": "b"}, {"status": "lost", "limit": 2}, {"limit": 3}, {"limit": None}):
            assert registry.list_run_ids(**selection) == [r.id for r in registry.list_runs(**selection)]


def vm_steps_of_a_claim(registry: Registry, run_ids: list[str]) -> int:
    """SQLite virtual-machine steps (in thousands) one claim takes: how much it read."""
    steps = [0]
    engine = registry._db.engine
    engine.dispose()  # new connections, each counting

    @sa.event.listens_for(engine, "connect")
    def count(dbapi_connection, _record):
        dbapi_connection.set_progress_handler(lambda: steps.__setitem__(0, steps[0] + 1) or 0, 1000)

    registry.claim(WorkerIdentity.current(), run_ids=run_ids, limit=len(run_ids))
    sa.event.remove(engine, "connect", count)
    engine.dispose()
    return steps[0]


def test_a_claim_does_not_read_the_older_queue(tmp_path):
    """A worker may claim only its command's runs; runs queued before them by other commands
    (here 5,000) must not make each claim read them all."""
    costs = []
    for older in (50, 5000):
        with Registry(f"sqlite:///{tmp_path / f'registry-{older}.db'}") as registry:
            for start in range(0, older, 1000):
                queue(registry, f"old{start}", min(1000, older - start))
            mine = queue(registry, "mine", 10)
            costs.append(vm_steps_of_a_claim(registry, mine))
    assert costs[1] <= 3 * costs[0] + 5, costs  # without statistics: about 100 times as much
