"""Opening a registry: locations, versions, files that are not ours, read-only files, retries."""

from __future__ import annotations

import hashlib
import os
import sqlite3
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import pytest
import sqlalchemy as sa

from igx.errors import ConfigError, IgxError, RegistryError
from igx.runs import db as db_module
from igx.runs import migrations, paths
from igx.runs.records import Evaluation, NewRun, WorkerIdentity
from igx.runs.registry import Registry


ROOT = str(Path(__file__).resolve().parents[2])


def sqlite_url(path):
    return f"sqlite:///{path}"


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def filled_registry(path):
    """A registry with one run that has an evaluation, a metric and an event history."""
    with Registry(sqlite_url(path)) as registry:
        run = registry.add_runs([NewRun("g", "ppo", "late_explore", 0, 1000, {"lr": 0.1})])[0]
        registry.add_evaluations(run.id, [Evaluation(run.id, 8192, 0.5, 0.1, 10.0, 0.5, 8)])
        registry.add_metrics(run.id, [("loss/policy", 8192, 0.3)])
    return run.id


def test_registry_imports_no_torch():
    code = "import sys, igx.runs.registry; assert 'torch' not in sys.modules, 'torch imported'"
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "PYTHONPATH": ROOT})


def test_errors_are_igx_errors():
    for error in (ConfigError, RegistryError):
        assert issubclass(error, IgxError)


def test_paths_follow_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv("IGX_HOME", raising=False)
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    monkeypatch.chdir(tmp_path)
    assert paths.igx_home() == tmp_path.resolve() / "igx-runs"
    monkeypatch.setenv("IGX_HOME", "data")
    assert paths.igx_home() == tmp_path.resolve() / "data"
    assert paths.database_url() == f"sqlite:///{tmp_path.resolve() / 'data' / 'registry.db'}"
    assert paths.run_dir("abcd1234") == tmp_path.resolve() / "data" / "runs" / "abcd1234"
    assert not paths.run_dir("abcd1234").exists()
    assert paths.run_dir("abcd1234", create=True).is_dir()
    monkeypatch.setenv("IGX_DATABASE_URL", "postgresql://igx@db.example/igx")
    assert paths.database_url() == "postgresql://igx@db.example/igx"


@pytest.mark.parametrize("home", ["a-file", "a-file/below"])
def test_unusable_igx_home_is_a_config_error(tmp_path, monkeypatch, home):
    (tmp_path / "a-file").write_text("not a directory")
    monkeypatch.setenv("IGX_HOME", str(tmp_path / home))
    monkeypatch.delenv("IGX_DATABASE_URL", raising=False)
    with pytest.raises(ConfigError, match=f"IGX_HOME {tmp_path / home} (is not a directory|cannot be created)"):
        Registry()


def test_fresh_registry_is_wal_and_versioned(tmp_path):
    with Registry(sqlite_url(tmp_path / "sub" / "registry.db")):
        pass
    with sqlite3.connect(tmp_path / "sub" / "registry.db") as conn:
        assert conn.execute("pragma journal_mode").fetchone()[0] == "wal"
        version = conn.execute("select value from igx_meta where key = 'schema_version'").fetchone()
    assert version == (str(migrations.schema_version()),)


def test_newer_schema_is_refused_untouched(tmp_path):
    path = tmp_path / "registry.db"
    filled_registry(path)
    with sqlite3.connect(path) as conn:
        conn.execute("update igx_meta set value = '99' where key = 'schema_version'")
    before = digest(path)
    expected = f"schema version 99, newer than this igx \\({migrations.schema_version()}\\); upgrade igx"
    with pytest.raises(RegistryError, match=expected):
        Registry(sqlite_url(path))
    assert digest(path) == before


def test_foreign_sqlite_database_is_refused_untouched(tmp_path):
    path = tmp_path / "other.db"
    with sqlite3.connect(path) as conn:
        conn.execute("create table experiments (id integer primary key, name text)")
        conn.execute("insert into experiments (name) values ('x')")
    before = digest(path)
    with pytest.raises(RegistryError, match=f"{path} is not an igx registry"):
        Registry(sqlite_url(path))
    assert digest(path) == before
    assert sorted(os.listdir(tmp_path)) == ["other.db"]


def test_non_sqlite_file_is_refused_untouched(tmp_path):
    path = tmp_path / "notes.db"
    path.write_bytes(b"these are my notes, not a database\n" * 200)
    before = digest(path)
    with pytest.raises(RegistryError, match=f"{path} is not an igx registry \\(not a SQLite database"):
        Registry(sqlite_url(path))
    assert digest(path) == before


def test_older_schema_is_migrated_once(tmp_path, monkeypatch):
    path = tmp_path / "registry.db"
    run_id = filled_registry(path)
    applied = []

    def add_notes_table(conn):
        applied.append(True)
        conn.execute(sa.text("create table run_notes (run_id text, note text)"))

    monkeypatch.setattr(migrations, "MIGRATIONS", [*migrations.MIGRATIONS, add_notes_table])
    with Registry(sqlite_url(path)) as registry:
        assert registry.get(run_id).config == {"lr": 0.1}
    with Registry(sqlite_url(path)):
        pass
    assert applied == [True]
    newest = str(migrations.schema_version())
    with sqlite3.connect(path) as conn:
        assert conn.execute("select value from igx_meta where key = 'schema_version'").fetchone() == (newest,)
        assert conn.execute("select count(*) from run_notes").fetchone() == (0,)


VERSION_2_COLUMNS = ("boot_id", "pid_namespace", "progress_at", "stall_after")


def test_a_version_1_registry_gains_the_owner_machine_and_progress_columns(tmp_path):
    """A file as igx wrote it before schema version 2: the migration adds the columns, keeps every
    row, and a worker of this igx can claim and beat on it."""
    path = tmp_path / "registry.db"
    run_id = filled_registry(path)
    with sqlite3.connect(path) as conn:
        for column in VERSION_2_COLUMNS:
            conn.execute(f"alter table runs drop column {column}")
        conn.execute("drop table run_tags")  # a real version-1 file has neither table of version 3
        conn.execute("drop table run_annotations")
        conn.execute("update igx_meta set value = '1' where key = 'schema_version'")
    with Registry(sqlite_url(path)) as registry:
        assert registry.get(run_id).config == {"lr": 0.1}
        assert [e.frames for e in registry.evaluations(run_id)] == [8192]
        (claimed,) = registry.claim(WorkerIdentity.current(), run_ids=[run_id])
        assert claimed.boot_id is not None and claimed.progress_at is not None
    with sqlite3.connect(path) as conn:
        columns = {row[1] for row in conn.execute("pragma table_info(runs)")}
        assert set(VERSION_2_COLUMNS) <= columns
        assert conn.execute("select value from igx_meta where key = 'schema_version'").fetchone() == (
            str(migrations.schema_version()),)
        assert conn.execute("select count(*) from run_tags").fetchone() == (0,)


@pytest.mark.parametrize("how", ["file mode", "url"])
def test_read_only_registry_serves_reads(tmp_path, how):
    path = tmp_path / "registry.db"
    run_id = filled_registry(path)
    with Registry(sqlite_url(path)) as registry:  # and a run whose worker vanished elsewhere
        (new,) = registry.add_runs([NewRun("g", "ppo", "late_explore", 1, 1000, {})])
        (vanished,) = registry.claim(WorkerIdentity("other-node.example", 7, 1.0e9), run_ids=[new.id])
    with sqlite3.connect(path) as conn:
        conn.execute("update runs set heartbeat_at = datetime('now', '-1 hour')")
    if how == "file mode":
        path.chmod(0o444)
        url = sqlite_url(path)
    else:
        url = f"sqlite:///file:{path}?mode=ro&uri=true"
    with Registry(url) as registry:
        assert registry.read_only
        assert registry.get(run_id[:4]).config == {"lr": 0.1}
        assert [run.id for run in registry.list_runs(status="queued")] == [run_id]
        assert registry.evaluations(run_id)[0].return_mean == 0.5
        assert registry.metrics(run_id) == [("loss/policy", 8192, 0.3)]
        assert registry.events(run_id)[0].status == "queued"
        assert registry.get(vanished.id).status == "lost"
        assert registry.mark_lost() == []
        with pytest.raises(RegistryError, match=f"registry {path} is read-only: cannot add metrics"):
            registry.add_metrics(run_id, [("loss/policy", 1, 1.0)])
        with pytest.raises(RegistryError, match="read-only: cannot claim runs"):
            registry.claim(WorkerIdentity.current())
        with pytest.raises(RegistryError, match="read-only"):
            registry.add_runs([NewRun("g2", "ppo", "late_explore", 0, 1000, {})])


def test_network_file_system_warns_once(tmp_path, monkeypatch):
    monkeypatch.setattr(db_module, "filesystem_type", lambda path: "nfs4")
    url = sqlite_url(tmp_path / "registry.db")
    with pytest.warns(db_module.NetworkFilesystemWarning, match="network file system"):
        with Registry(url) as registry:
            assert registry.on_network_fs
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Registry(url).close()


def test_local_disk_has_a_file_system_type(tmp_path):
    assert db_module.filesystem_type(tmp_path) is not None
    assert not Registry(sqlite_url(tmp_path / "registry.db")).on_network_fs


def test_a_held_write_lock_is_waited_for(tmp_path):
    path = tmp_path / "registry.db"
    run_id = filled_registry(path)
    holder = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    holder.execute("begin immediate")
    threading.Timer(0.5, holder.rollback).start()
    with Registry(sqlite_url(path)) as registry:
        started = time.monotonic()
        registry.add_metrics(run_id, [("loss/policy", 1, 1.0)])
        assert time.monotonic() - started >= 0.4
    holder.close()


def locked_error():
    return sa.exc.OperationalError("BEGIN IMMEDIATE", {}, sqlite3.OperationalError("database is locked"))


def test_lock_errors_are_retried_with_back_off(tmp_path):
    database = db_module.Database(sqlite_url(tmp_path / "x.db"), retry_seconds=5)
    failures = iter([locked_error(), locked_error()])

    def flaky():
        error = next(failures, None)
        if error:
            raise error
        return "done"

    assert database._retry_locked(flaky) == "done"
    database.retry_seconds = 0.2
    with pytest.raises(RegistryError, match="stayed locked"):
        database._retry_locked(lambda: (_ for _ in ()).throw(locked_error()))
    with pytest.raises(sa.exc.OperationalError, match="no such table"):
        database._retry_locked(
            lambda: (_ for _ in ()).throw(
                sa.exc.OperationalError("x", {}, sqlite3.OperationalError("no such table: y"))
            )
        )
    database.close()
