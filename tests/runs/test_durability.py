"""The registry's commits survive a power loss: SQLite runs with `synchronous=FULL` on every
connection (under WAL, NORMAL may roll back the last commits while the checkpoints they describe,
fsynced, survive). The load benchmark measures what that costs in metric-write throughput."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from igx.runs.registry import Registry

SQLITE_SYNCHRONOUS_FULL = 2  # PRAGMA synchronous: 0 OFF, 1 NORMAL, 2 FULL, 3 EXTRA


def test_every_registry_connection_fsyncs_each_commit(tmp_path):
    with Registry(f"sqlite:///{tmp_path / 'registry.db'}") as registry:
        engine = registry._db.engine
        for _ in range(2):  # a pooled connection and a fresh one
            with engine.connect() as conn:
                assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == SQLITE_SYNCHRONOUS_FULL
            engine.dispose()
        with engine.connect() as conn:
            assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"


def test_the_load_benchmark_reports_write_throughput(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    done = subprocess.run([sys.executable, "-m", "igx.bench.registry_load", "--path", str(tmp_path / "bench"),
                           "--writes-only", "--writers", "2", "--flushes", "3", "--rows-per-flush", "16"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    writes = json.loads(done.stdout)["writes"]
    assert (writes["writers"], writes["flushes_per_writer"], writes["rows_per_flush"]) == (2, 3, 16)
    assert writes["rows_per_second"] > 0 and writes["commits_per_second"] > 0
    assert 0 < writes["flush_median_ms"] <= writes["flush_p99_ms"]
    with Registry(f"sqlite:///{tmp_path / 'bench-writes' / 'registry.db'}") as registry:
        runs = registry.list_runs(limit=None)
        assert sorted(len(registry.metrics(run.id)) for run in runs) == [48, 48]  # every row landed
        assert {run.frames for run in runs} == {128 * 3 * 2}
    assert "metric rows/s" in done.stderr
