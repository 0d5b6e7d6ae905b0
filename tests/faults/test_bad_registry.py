"""Bad registries (default suite): a file that is not SQLite, a SQLite file that is not an igx
registry, a registry from a newer igx -> every command says so in one line and exits 2, and the
file stays byte-identical. A read-only registry still serves ls, show and compare; commands that
would write to it say so in one line and exit 2, nothing written."""

from __future__ import annotations

import hashlib
import sqlite3

import pytest

from clitools import igx
from igx.runs.records import Evaluation, NewRun
from igx.runs.registry import Registry

pytestmark = pytest.mark.faults

# `run` gets valid arguments: only the registry can stop it, before anything trains.
RUN = ("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
       "--set", "eval_episodes=16")


def filled(path) -> tuple[str, str]:
    """A registry with a finished run (with an evaluation) and an interrupted one."""
    with Registry(f"sqlite:///{path}") as registry:
        done, stopped = registry.add_runs([NewRun("g", "ppo", "example_1", s, 2048, {"lr": 0.1}) for s in (0, 1)])
        registry.add_evaluations(done.id, [Evaluation(done.id, 2048, 0.9, 0.1, 3.0, 0.9, 16)])
        registry.set_status(done.id, "finished")
        registry.set_status(stopped.id, "interrupted")
    return done.id, stopped.id


def not_sqlite(path):
    path.write_bytes(b"my lab notes, certainly not a database\n" * 100)


def foreign_sqlite(path):
    with sqlite3.connect(path) as conn:
        conn.execute("create table experiments (id integer primary key, name text)")
    conn.close()


def newer_igx(path):
    filled(path)
    with sqlite3.connect(path) as conn:
        conn.execute("update igx_meta set value = '99' where key = 'schema_version'")
    conn.close()


BROKEN = {
    "not SQLite": (not_sqlite, "is not an igx registry (not a SQLite database"),
    "foreign SQLite": (foreign_sqlite, "is not an igx registry (it has tables but no igx schema version)"),
    "newer igx": (newer_igx, "has schema version 99, newer than this igx"),
}
COMMANDS = [("ls",), ("ls", "--all", "--json"), ("show", "deadbeef"), ("compare",), RUN, ("stop", "deadbeef"),
            ("rm", "deadbeef", "--yes"), ("resume",)]


def snapshot(home) -> dict[str, str]:
    """Every file under IGX_HOME and its sha256: 'nothing written' means this does not change.
    Left out: what SQLite itself creates to read a WAL database, even read-only, and that holds no
    data: the shared-memory index (-shm) and an empty write-ahead log (-wal)."""
    return {str(p.relative_to(home)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(home.rglob("*")) if p.is_file() and not sqlite_scaffolding(p)}


def sqlite_scaffolding(path) -> bool:
    return path.name.endswith("-shm") or (path.name.endswith("-wal") and path.stat().st_size == 0)


def one_line_error(result) -> str | None:
    """The single `error: ...` line a user error prints (None when there is more or less)."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    return lines[0] if len(lines) == 1 and lines[0].startswith("error: ") else None


@pytest.mark.parametrize("kind", BROKEN)
def test_a_broken_registry_is_named_in_one_line_and_left_untouched(igx_home, kind, fault_table):
    make, message = BROKEN[kind]
    igx_home.mkdir()
    make(igx_home / "registry.db")
    before = snapshot(igx_home)
    results = [igx(*command) for command in COMMANDS]
    clean = [r for r in results if r.exit_code == 2 and one_line_error(r) and message in r.stderr
             and "Traceback" not in r.output]
    fault_table.record(f"bad registry: {kind}", len(COMMANDS), len(clean), "one line, exit 2, file untouched")
    for command, result in zip(COMMANDS, results):
        assert result.exit_code == 2, (command, result.output)
        assert one_line_error(result) and message in result.stderr, (command, result.stderr)
    assert snapshot(igx_home) == before


@pytest.fixture
def read_only_home(igx_home):
    igx_home.mkdir()
    done, stopped = filled(igx_home / "registry.db")
    (igx_home / "registry.db").chmod(0o444)  # archived results: no write bit (root included)
    yield igx_home, done, stopped
    (igx_home / "registry.db").chmod(0o644)


def test_a_read_only_registry_serves_reads(read_only_home, fault_table):
    home, done, stopped = read_only_home
    before = snapshot(home)
    listed, shown = igx("ls", "--all", "-q"), igx("show", done, "--json")
    compared = igx("compare", "--json", "--resamples", "50")
    served = [r.exit_code == 0 for r in (listed, shown, compared)]
    fault_table.record("read-only registry: reads", 3, sum(served), "ls, show, compare work")
    assert listed.exit_code == 0 and sorted(listed.stdout.split()) == sorted([done, stopped])
    assert shown.exit_code == 0 and '"return_mean": 0.9' in shown.stdout
    assert compared.exit_code == 0, compared.output
    assert snapshot(home) == before


def test_a_read_only_registry_refuses_writes_in_one_line(read_only_home, fault_table):
    home, done, stopped = read_only_home
    before = snapshot(home)
    writes = [RUN, ("stop", done), ("rm", done, "--yes"), ("resume",), ("resume", stopped)]
    results = [igx(*command) for command in writes]
    refused = [r for r in results if r.exit_code == 2 and one_line_error(r) and "is read-only" in r.stderr]
    fault_table.record("read-only registry: writes", len(writes), len(refused), "one line, exit 2, nothing written")
    for command, result in zip(writes, results):
        assert result.exit_code == 2 and one_line_error(result), (command, result.output)
        assert "is read-only" in result.stderr, (command, result.stderr)
    assert snapshot(home) == before
