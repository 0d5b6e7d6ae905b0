"""The registry test suite of tests/runs, run again against a real PostgreSQL server.

The backend-neutral tests of test_registry_core, test_registry_liveness and
test_registry_concurrency are imported as they are and collected here, where the `registry`
fixture hands out a fresh PostgreSQL database instead of a SQLite file. Their few SQLite-only
helpers are swapped for dialect-neutral ones; tests that read the SQLite file itself have a
PostgreSQL twin below.
"""

from __future__ import annotations

import importlib
from collections import Counter
from datetime import datetime, timedelta, timezone

import pytest
import sqlalchemy as sa

from igx.runs.records import NewRun, WorkerIdentity
from igx.runs.registry import Registry

core = importlib.import_module("runs.test_registry_core")
liveness = importlib.import_module("runs.test_registry_liveness")
concurrency = importlib.import_module("runs.test_registry_concurrency")

SQLITE_ONLY = {"test_default_location_is_igx_home", "test_claim_token_changes_per_claim",
               "test_lost_is_shown_without_writing_and_filters_apply"}
BACKEND_FREE = {"test_heartbeat_constants", "test_process_start_time_of_this_process",
                "test_a_reused_pid_is_not_the_owner"}  # no registry in them: once is enough
for module in (core, liveness):
    for name in dir(module):
        if name.startswith("test_") and name not in SQLITE_ONLY | BACKEND_FREE:
            globals()[name] = getattr(module, name)
dead_process = liveness.dead_process  # module fixture: a reaped process's (pid, start time)


@pytest.fixture
def registry(pg_url, monkeypatch):
    monkeypatch.setattr(core, "table_count", table_count)
    with Registry(pg_url) as opened:
        yield opened


def execute(registry, statement, **params):
    engine = sa.create_engine(registry.url)
    try:
        with engine.begin() as conn:
            result = conn.execute(sa.text(statement), params)
            return result.fetchall() if result.returns_rows else []
    finally:
        engine.dispose()


def table_count(registry, table, run_id):
    return execute(registry, f"select count(*) from {table} where run_id = :run_id", run_id=run_id)[0][0]


def test_igx_database_url_selects_postgresql(pg_url, monkeypatch, tmp_path):
    monkeypatch.setenv("IGX_HOME", str(tmp_path / "unused-home"))
    monkeypatch.setenv("IGX_DATABASE_URL", pg_url)
    with Registry() as opened:
        assert opened.url == pg_url
        assert opened.add_runs(core.new_runs(seeds=[0]))[0].status == "queued"
    assert not (tmp_path / "unused-home").exists()  # a server registry needs no data directory


def test_a_bare_postgresql_url_uses_psycopg(pg_url):
    bare = pg_url.replace("postgresql+psycopg://", "postgresql://")
    with Registry(bare) as opened:
        assert opened.add_runs(core.new_runs(seeds=[0]))[0].status == "queued"


def test_claim_token_changes_per_claim(registry):
    run = registry.add_runs(core.new_runs(seeds=[0]))[0]
    me = WorkerIdentity.current()

    def token():
        return execute(registry, "select claim_token from runs where id = :id", id=run.id)[0][0]

    registry.claim(me)
    first = token()
    registry.set_status(run.id, "interrupted")
    registry.requeue([run.id])
    assert token() is None
    registry.claim(me)
    assert token() not in (None, first)


def test_lost_is_shown_without_writing_and_filters_apply(registry):
    lost = liveness.running_run(registry, WorkerIdentity("other-node.example", 4242, 1.0e9), seed=0)
    alive = liveness.running_run(registry, WorkerIdentity.current(), seed=1)
    an_hour_ago = datetime.now(timezone.utc).replace(tzinfo=None) - timedelta(hours=1)
    execute(registry, "update runs set heartbeat_at = :at", at=an_hour_ago)
    assert registry.get(lost.id).status == "lost"
    assert [r.id for r in registry.list_runs(status="lost")] == [lost.id]
    assert [r.id for r in registry.list_runs(status="running")] == [alive.id]
    assert execute(registry, "select status from runs where id = :id", id=lost.id)[0][0] == "running"


# -- concurrency: the same spawned writers as tests/runs, on one PostgreSQL database ---------------

CONCURRENT = pytest.mark.timeout(120)


@CONCURRENT
def test_concurrent_writers_lose_nothing(pg_url):
    steps = concurrency.STEPS
    with Registry(pg_url) as registry:
        new = [NewRun("g", "ppo", "late_explore", seed, 10_000, {}) for seed in range(concurrency.PROCESSES)]
        run_ids = [run.id for run in registry.add_runs(new)]
    concurrency.run_processes(concurrency.write_many_small_transactions, [(pg_url, rid) for rid in run_ids])
    with Registry(pg_url) as registry:
        for run_id in run_ids:
            assert len(registry.metrics(run_id)) == 2 * steps
            assert len(registry.evaluations(run_id)) == steps
            run = registry.get(run_id)
            assert run.frames == steps * 128 and run.last_eval_return == (steps - 1) / steps


@CONCURRENT
def test_racing_claims_take_every_run_exactly_once(pg_url):
    with Registry(pg_url) as registry:
        new = [NewRun(f"g{seed % 5}", "ppo", "late_explore", seed, 1000, {}) for seed in range(20)]
        all_ids = {run.id for run in registry.add_runs(new)}
    claimed = concurrency.run_processes(concurrency.claim_until_empty, [(pg_url,)] * concurrency.PROCESSES)
    counts = Counter(run_id for ids in claimed for run_id in ids)
    assert set(counts) == all_ids and set(counts.values()) == {1}
    with Registry(pg_url) as registry:
        # claimed once each, by processes that have exited since: on this machine that is lost at once
        assert {(run.status, run.attempts) for run in registry.list_runs(limit=None)} == {("lost", 1)}


@CONCURRENT
def test_processes_creating_a_fresh_registry_at_once(pg_url):
    created = concurrency.run_processes(concurrency.open_fresh_registry, [(pg_url, f"g{i}") for i in range(6)])
    with Registry(pg_url) as registry:
        assert execute(registry, "select count(*) from igx_meta where key = 'schema_version'") == [(1,)]
        assert execute(registry, "select count(*) from runs") == [(6,)]
    assert len(set(created)) == 6


@CONCURRENT
def test_racing_enqueues_of_one_sweep_create_each_run_once(pg_url):
    """Two `igx run` commands of the same sweep at once: ON CONFLICT keeps one row per seed."""
    with Registry(pg_url):
        pass
    created = concurrency.run_processes(concurrency.open_fresh_registry, [(pg_url, "same-group")] * 4)
    assert len(set(created)) == 1
    with Registry(pg_url) as registry:
        (run,) = registry.list_runs(limit=None)
        assert [event.message for event in registry.events(run.id)] == ["created"]
