"""Real worker processes (spawned, as executors start them) sharing one SQLite registry."""

from __future__ import annotations

import multiprocessing
import sqlite3
from collections import Counter

import pytest

from igx.runs.heartbeats import Progress
from igx.runs.records import Evaluation, NewRun, WorkerIdentity
from igx.runs.registry import Registry

pytestmark = pytest.mark.timeout(120)

PROCESSES = 4
STEPS = 60


def run_processes(work, args_per_process):
    """Start one spawned process per args tuple, release them together, return what each gave."""
    ctx = multiprocessing.get_context("spawn")
    start = ctx.Barrier(len(args_per_process))
    results = ctx.Queue()
    children = [
        ctx.Process(target=child_main, args=(work.__name__, start, results, *args))
        for args in args_per_process
    ]
    for child in children:
        child.start()
    collected = [results.get(timeout=90) for _ in children]
    for child in children:
        child.join(30)
    assert [child.exitcode for child in children] == [0] * len(children)
    assert [value for outcome, value in collected if outcome == "error"] == []
    return [value for _, value in collected]


def child_main(work_name, start, results, *args):
    """Entry point of a spawned child: a raised error travels back as text so the test shows it."""
    try:
        results.put(("ok", globals()[work_name](start, *args)))
    except BaseException as exc:  # noqa: BLE001 - the parent asserts on it
        results.put(("error", f"{work_name}: {type(exc).__name__}: {exc}"))


def write_many_small_transactions(start, url, run_id):
    with Registry(url) as registry:
        worker = WorkerIdentity.current()
        (run,) = registry.claim(worker, run_ids=[run_id])
        start.wait(60)
        for step in range(STEPS):
            frames = (step + 1) * 128
            registry.add_metrics(run_id, [("loss/policy", frames, step), ("loss/value", frames, -step)])
            registry.add_evaluations(run_id, [Evaluation(run_id, frames, step / STEPS, 0.0, 9.0, 0.1, 4)])
            registry.heartbeat({run_id: run.claim_token}, {run_id: Progress(frames, 1.0)})
            registry.list_runs(limit=5)  # readers among the writers
    return run_id


def claim_until_empty(start, url):
    with Registry(url) as registry:
        worker = WorkerIdentity.current()
        start.wait(60)
        claimed = []
        while batch := registry.claim(worker, limit=3):
            assert len({run.group for run in batch}) == 1
            claimed.extend(run.id for run in batch)
        return claimed


def open_fresh_registry(start, url, group):
    start.wait(60)
    with Registry(url) as registry:
        return registry.add_runs([NewRun(group, "ppo", "late_explore", 0, 1000, {})])[0].id


def test_concurrent_writers_lose_nothing(tmp_path):
    url = f"sqlite:///{tmp_path / 'registry.db'}"
    with Registry(url) as registry:
        new = [NewRun("g", "ppo", "late_explore", seed, 10_000, {}) for seed in range(PROCESSES)]
        run_ids = [run.id for run in registry.add_runs(new)]
    run_processes(write_many_small_transactions, [(url, run_id) for run_id in run_ids])
    with Registry(url) as registry:
        for run_id in run_ids:
            assert len(registry.metrics(run_id)) == 2 * STEPS
            assert len(registry.evaluations(run_id)) == STEPS
            run = registry.get(run_id)
            assert run.frames == STEPS * 128
            assert run.last_eval_return == (STEPS - 1) / STEPS


def test_racing_claims_take_every_run_exactly_once(tmp_path):
    url = f"sqlite:///{tmp_path / 'registry.db'}"
    with Registry(url) as registry:
        new = [NewRun(f"g{seed % 5}", "ppo", "late_explore", seed, 1000, {}) for seed in range(20)]
        all_ids = {run.id for run in registry.add_runs(new)}
    claimed = run_processes(claim_until_empty, [(url,)] * PROCESSES)
    counts = Counter(run_id for ids in claimed for run_id in ids)
    assert set(counts) == all_ids and set(counts.values()) == {1}
    with Registry(url) as registry:
        # claimed once each, by processes that have exited since: on this machine that is lost at once
        assert {(run.status, run.attempts) for run in registry.list_runs(limit=None)} == {("lost", 1)}


def test_processes_creating_a_fresh_registry_at_once(tmp_path):
    url = f"sqlite:///{tmp_path / 'fresh' / 'registry.db'}"
    created = run_processes(open_fresh_registry, [(url, f"g{i}") for i in range(6)])
    with sqlite3.connect(tmp_path / "fresh" / "registry.db") as conn:
        assert conn.execute("select count(*) from igx_meta where key = 'schema_version'").fetchone() == (1,)
        assert conn.execute("select count(*) from runs").fetchone() == (6,)
    assert len(set(created)) == 6

