"""Schema creation and migration on PostgreSQL: the same path as SQLite (tests/runs/
test_registry_schema.py), on a server database that may also hold other applications' tables."""

from __future__ import annotations

import pytest
import sqlalchemy as sa

from igx.errors import RegistryError
from igx.runs import migrations
from igx.runs.records import Evaluation, NewRun
from igx.runs.registry import Registry


def sql(url, statement):
    engine = sa.create_engine(url)
    try:
        with engine.begin() as conn:
            result = conn.execute(sa.text(statement))
            return result.fetchall() if result.returns_rows else []
    finally:
        engine.dispose()


def table_names(url):
    engine = sa.create_engine(url)
    try:
        return set(sa.inspect(engine).get_table_names())
    finally:
        engine.dispose()


def stored_version(url):
    return sql(url, "select value from igx_meta where key = 'schema_version'")


def snapshot(url):
    """Every igx row, to show a refused database was left untouched."""
    tables = ("igx_meta", "runs", "status_events", "evaluations", "metrics")
    return {table: sorted(map(repr, sql(url, f"select * from {table}"))) for table in tables}


def filled_registry(url):
    with Registry(url) as registry:
        run = registry.add_runs([NewRun("g", "ppo", "late_explore", 0, 1000, {"lr": 0.1})])[0]
        registry.add_evaluations(run.id, [Evaluation(run.id, 8192, 0.5, 0.1, 10.0, 0.5, 8)])
        registry.add_metrics(run.id, [("loss/policy", 8192, 0.3)])
    return run.id


def test_fresh_database_gets_the_current_schema(pg_url):
    with Registry(pg_url):
        pass
    assert stored_version(pg_url) == [(str(migrations.schema_version()),)]
    assert {"igx_meta", "runs", "status_events", "evaluations", "metrics"} <= table_names(pg_url)


def test_older_schema_is_migrated_once(pg_url, monkeypatch):
    run_id = filled_registry(pg_url)
    applied = []

    def add_notes_table(conn):
        applied.append(True)
        conn.execute(sa.text("create table run_notes (run_id text, note text)"))

    monkeypatch.setattr(migrations, "MIGRATIONS", [*migrations.MIGRATIONS, add_notes_table])
    with Registry(pg_url) as registry:
        assert registry.get(run_id).config == {"lr": 0.1}
        assert registry.evaluations(run_id)[0].return_mean == 0.5
    with Registry(pg_url):
        pass
    assert applied == [True]
    assert stored_version(pg_url) == [(str(migrations.schema_version()),)]
    assert sql(pg_url, "select count(*) from run_notes") == [(0,)]


def test_newer_schema_is_refused_untouched(pg_url):
    filled_registry(pg_url)
    sql(pg_url, "update igx_meta set value = '99' where key = 'schema_version'")
    before = snapshot(pg_url)
    expected = f"schema version 99, newer than this igx \\({migrations.schema_version()}\\); upgrade igx"
    with pytest.raises(RegistryError, match=expected):
        Registry(pg_url)
    assert snapshot(pg_url) == before


def test_other_applications_tables_do_not_make_it_foreign(pg_url):
    sql(pg_url, "create table experiments (id serial primary key, name text)")
    sql(pg_url, "insert into experiments (name) values ('theirs')")
    filled_registry(pg_url)
    assert sql(pg_url, "select name from experiments") == [("theirs",)]


def test_igx_table_names_without_a_version_are_refused(pg_url):
    sql(pg_url, "create table runs (id text primary key)")
    with pytest.raises(RegistryError, match="is not an igx registry"):
        Registry(pg_url)
    assert table_names(pg_url) == {"runs"}
