"""Concurrency: worker processes writing into one SQLite registry while `igx ls` and `igx compare`
read in a loop -> no "database is locked" reaches anyone, no row is lost (counted); the same with
the registry held locked by another program for 30 s (the writers wait and retry); two `igx run`
of one group started at once -> each run is claimed exactly once.

The 3-second lock with four writers is the default suite's quick guard of the same promise."""

from __future__ import annotations

import sqlite3
from collections import Counter

import pytest

from faults.children import METRIC_KEYS
from faults.harness import run_igx, start_igx
from faults.swarm import queued_runs, run_swarm

pytestmark = pytest.mark.faults

READERS = (("ls", "--all", "--json"), ("compare", "--json", "--include-running", "--resamples", "20"))


def stored_rows(home) -> dict[str, int]:
    with sqlite3.connect(home / "registry.db") as conn:
        counts = {table: conn.execute(f"select count(*) from {table}").fetchone()[0]
                  for table in ("metrics", "evaluations")}
        counts["finished"] = conn.execute("select count(*) from runs where status = 'finished'").fetchone()[0]
    conn.close()
    return counts


def check_swarm(home, writers: int, batches: int, lock_seconds: float, fault_table, scenario: str):
    """Run the swarm, record its row, return (swarm, what was lost, what readers saw fail)."""
    run_ids = queued_runs(home, writers)
    swarm = run_swarm(home, run_ids, batches, lock_seconds, READERS)
    expected = {"metrics": writers * batches * len(METRIC_KEYS), "evaluations": writers * (batches // 5),
                "finished": writers}
    stored = stored_rows(home)
    lost = {table: expected[table] - stored[table] for table in expected if stored[table] != expected[table]}
    reader_failures = [failure for reader in swarm.readers for failure in reader.failures]
    reads = sum(len(reader.outcomes) for reader in swarm.readers)
    survived = len(swarm.outcomes) if not lost else 0
    fault_table.record(scenario, writers, survived,
                       f"{expected['metrics']} metric rows, {len(lost)} tables short; "
                       f"{reads} ls/compare runs, {len(reader_failures)} failed; {swarm.seconds:.0f} s")
    return swarm, lost, reader_failures


def test_a_registry_locked_for_3_s_is_waited_for(igx_home, fault_table):
    igx_home.mkdir()
    swarm, lost, reader_failures = check_swarm(igx_home, 4, 10, 3.0, fault_table, "registry locked 3 s, 4 writers (fast)")
    assert swarm.errors == [] and lost == {} and reader_failures == []
    assert max(outcome["slowest"] for outcome in swarm.outcomes) >= 2.5  # they did wait for it


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_32_writers_and_readers_lose_nothing(igx_home, fault_table):
    igx_home.mkdir()
    swarm, lost, reader_failures = check_swarm(igx_home, 32, 40, 0.0, fault_table, "32 writers + ls/compare loop")
    assert swarm.errors == [] and lost == {} and reader_failures == []
    assert all(len(reader.outcomes) >= 2 for reader in swarm.readers)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_32_writers_wait_out_a_registry_locked_for_30_s(igx_home, fault_table):
    igx_home.mkdir()
    swarm, lost, reader_failures = check_swarm(igx_home, 32, 20, 30.0, fault_table,
                                               "registry locked 30 s, 32 writers + readers")
    assert swarm.errors == [] and lost == {} and reader_failures == []
    assert max(outcome["slowest"] for outcome in swarm.outcomes) >= 25  # the lock was really held


TWICE = ("run", "--algo", "ppo", "--env", "example_1", "--seeds", "4", "--frames", "16384",
         "--eval-every", "4096", "--set", "eval_episodes=16", "--jobs", "2")


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_same_igx_run_started_twice_claims_each_run_once(igx_home, fault_table):
    first, second = start_igx(igx_home, *TWICE), start_igx(igx_home, *TWICE)
    codes = [process.wait(timeout=600) for process in (first, second)]
    errors = [process.stderr.read().decode() for process in (first, second)]
    with sqlite3.connect(igx_home / "registry.db") as conn:
        runs = conn.execute("select id, status, attempts from runs").fetchall()
        claims = Counter(row[0] for row in conn.execute(
            "select run_id from status_events where message like 'claimed by %'"))
    conn.close()
    once = [run_id for run_id, status, attempts in runs if status == "finished" and attempts == 1 and claims[run_id] == 1]
    fault_table.record("same igx run started twice", len(runs), len(once), f"exit codes {codes}")
    assert codes == [0, 0], errors
    assert len(runs) == 4 and len(once) == 4, (runs, claims)
    listed = run_igx(igx_home, "ls", "--json")
    assert listed.returncode == 0 and listed.stdout.count('"status": "finished"') == 4
