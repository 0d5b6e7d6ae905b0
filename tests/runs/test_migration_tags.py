"""Schema version 3 (tags and notes): a version-2 registry file is migrated keeping every row."""

import sqlite3

from igx.runs import migrations
from igx.runs.records import Evaluation, NewRun, WorkerIdentity
from igx.runs.registry import Registry

VERSION_2_TABLES = ("igx_meta", "runs", "status_events", "evaluations", "metrics")


def version_2_registry(path):
    """A registry as igx wrote it at schema version 2: runs queued, running and finished, with
    events, evaluations and metrics; then the version-3 tables taken away and the stamp set back."""
    with Registry(f"sqlite:///{path}") as registry:
        added = registry.add_runs([NewRun("g1", "ppo", "example_1", seed, 2048, {"lr": 0.001}) for seed in range(3)]
                                  + [NewRun("g2", "elf", "example_1", 0, 2048, {"lr": 0.0003})])
        ids = [run.id for run in added]
        running, finished = registry.claim(WorkerIdentity.current(), run_ids=ids[:2], limit=2)
        for run in (running, finished):
            registry.add_evaluations(run.id, [Evaluation(run.id, f, 0.5, 0.1, 4.0, 0.5, 16) for f in (0, 2048)],
                                     claim=run.claim_token)
            registry.add_metrics(run.id, [("loss/ppo_clip", 2048, -0.3), ("diag/approx_kl", 2048, 0.01)],
                                 claim=run.claim_token)
        registry.set_status(finished.id, "finished", claim=finished.claim_token)
    with sqlite3.connect(path) as conn:
        conn.execute("drop table run_tags")
        conn.execute("drop table run_annotations")
        conn.execute("update igx_meta set value = '2' where key = 'schema_version'")
    return ids, running


def table_rows(path, tables) -> dict[str, list[tuple]]:
    with sqlite3.connect(path) as conn:
        return {table: sorted(conn.execute(f"select * from {table}").fetchall(), key=repr) for table in tables}


def test_a_version_2_registry_is_migrated_keeping_every_row(tmp_path):
    path = tmp_path / "registry.db"
    ids, running = version_2_registry(path)
    before = table_rows(path, VERSION_2_TABLES)
    assert len(before["runs"]) == 4 and len(before["evaluations"]) == 4 and len(before["metrics"]) == 4
    with Registry(f"sqlite:///{path}") as registry:
        assert {run.id for run in registry.list_runs(limit=None)} == set(ids)
        registry.set_tags([ids[0]], {"baseline": "yes"})
        registry.add_note(ids[1], "kept through the migration")
        assert registry.tags_for(ids) == {ids[0]: {"baseline": "yes"}, ids[1]: {}, ids[2]: {}, ids[3]: {}}
        # the run that was running when the file was written still belongs to its worker
        assert registry.heartbeat({running.id: running.claim_token}).gone == set()
    after = table_rows(path, VERSION_2_TABLES)
    meta_before = {key: value for key, value in before.pop("igx_meta")}
    meta_after = {key: value for key, value in after.pop("igx_meta")}
    assert meta_before["schema_version"] == "2" and meta_after["schema_version"] == str(migrations.schema_version())
    assert migrations.schema_version() == 3
    runs_before = {row[0]: row for row in before.pop("runs")}
    runs_after = {row[0]: row for row in after.pop("runs")}
    assert runs_before.keys() == runs_after.keys()
    for run_id in set(ids) - {running.id}:  # rows the heartbeat did not touch are byte-for-byte the same
        assert runs_after[run_id] == runs_before[run_id]
    assert after == before  # every event, evaluation and metric row
    assert table_rows(path, ("run_tags",))["run_tags"] == [(ids[0], "baseline", "yes")]


def test_the_version_3_step_is_idempotent_on_a_file_that_has_the_tables(tmp_path):
    """A file whose version-3 tables already exist (a migration interrupted after creating them)
    is stamped without losing its tags."""
    path = tmp_path / "registry.db"
    with Registry(f"sqlite:///{path}") as registry:
        (run,) = registry.add_runs([NewRun("g", "ppo", "example_1", 0, 2048, {})])
        registry.set_tags([run.id], {"keep": "me"})
    with sqlite3.connect(path) as conn:
        conn.execute("update igx_meta set value = '2' where key = 'schema_version'")
    with Registry(f"sqlite:///{path}") as registry:
        assert registry.tags_for([run.id]) == {run.id: {"keep": "me"}}
