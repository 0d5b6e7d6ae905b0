"""Lost and stalled runs: on the owner's machine (host, boot id, pid namespace) a gone process is lost
at once; elsewhere a stale heartbeat decides; a live owner whose frames stand still is stalled."""

from __future__ import annotations

import multiprocessing
import os
import sqlite3
import time
from datetime import timedelta

import pytest

from igx.runs import liveness
from igx.runs.heartbeats import Beat, Progress
from igx.runs.liveness import LOST_AFTER_SECONDS
from igx.runs.records import NewRun, WorkerIdentity
from igx.runs.registry import Registry

STALE = timedelta(seconds=LOST_AFTER_SECONDS + 1)


def wait_for(event):
    event.wait(30)


@pytest.fixture
def registry(tmp_path):
    with Registry(f"sqlite:///{tmp_path / 'registry.db'}") as opened:
        yield opened


@pytest.fixture(scope="module")
def dead_process():
    """(pid, start time) of a real process that has exited and been reaped."""
    ctx = multiprocessing.get_context("spawn")
    release = ctx.Event()
    child = ctx.Process(target=wait_for, args=(release,))
    child.start()
    started = liveness.process_start_time(child.pid)
    assert liveness.process_alive(liveness.current_host(), child.pid, started) is True
    release.set()
    child.join(30)
    assert child.exitcode == 0
    return child.pid, started


def running_run(registry, worker, seed=0):
    registry.add_runs([NewRun("g", "ppo", "late_explore", seed, 1000, {})])
    (run,) = registry.claim(worker, group="g")
    return run


def test_process_start_time_of_this_process():
    started = liveness.process_start_time(os.getpid())
    assert started is not None and time.time() - 3600 < started <= time.time()
    assert liveness.process_start_time(os.getpid()) == pytest.approx(started, abs=1)
    me = WorkerIdentity.current()
    assert (me.pid, me.host) == (os.getpid(), liveness.current_host())
    assert liveness.process_alive(me.host, me.pid, me.pid_start_time) is True
    assert liveness.process_alive("elsewhere.example", me.pid, me.pid_start_time) is None


def test_a_reused_pid_is_not_the_owner():
    me = WorkerIdentity.current()
    assert liveness.process_alive(me.host, me.pid, me.pid_start_time - 3600) is False


def test_dead_process_with_stale_heartbeat_is_lost(registry, dead_process):
    pid, started = dead_process
    assert liveness.process_start_time(pid) is None
    run = running_run(registry, WorkerIdentity(liveness.current_host(), pid, started))
    fresh_now = run.heartbeat_at + timedelta(seconds=LOST_AFTER_SECONDS - 1)
    assert registry.effective_status(run, now=fresh_now) == "running"  # gone, but not stale yet
    later = run.heartbeat_at + STALE
    assert registry.effective_status(run, now=later) == "lost"
    assert registry.mark_lost(now=fresh_now) == []
    assert registry.mark_lost(now=later) == [run.id]
    assert registry.get(run.id).status == "lost"
    assert registry.events(run.id)[-1].status == "lost"
    assert [r.id for r in registry.requeue([run.id])] == [run.id]


def test_live_process_with_stale_heartbeat_is_not_lost_but_stalled(registry):
    run = running_run(registry, WorkerIdentity.current())
    later = run.heartbeat_at + timedelta(hours=1)
    assert registry.effective_status(run, now=later) == "stalled"  # alive, no progress for an hour
    assert registry.mark_lost(now=later) == []
    assert registry.requeue([run.id]) == []  # alive: left alone unless stalled ones are asked for


def test_dead_owner_on_this_machine_is_lost_at_once(registry, dead_process):
    pid, started = dead_process
    here = WorkerIdentity.current()
    owner = WorkerIdentity(here.host, pid, started, here.boot_id, here.pid_namespace)
    run = running_run(registry, owner)
    assert registry.get(run.id).status == "lost"  # the heartbeat is fresh: the dead pid decides
    assert registry.mark_lost() == [run.id]
    assert [r.id for r in registry.requeue([run.id])] == [run.id]


@pytest.mark.parametrize("elsewhere", ["boot id", "pid namespace"])
def test_same_host_name_on_another_machine_is_judged_by_its_heartbeat(registry, dead_process, elsewhere):
    """Containers share host names, and a pid means something only in its namespace: a dead pid
    here says nothing of a process that lives on another kernel or in another namespace."""
    pid, started = dead_process
    here = WorkerIdentity.current()
    boot, namespace = here.boot_id, here.pid_namespace
    if elsewhere == "boot id":
        boot = "another-kernel"
    else:
        namespace = "pid:[1]"
    run = running_run(registry, WorkerIdentity(here.host, pid, started, boot, namespace))
    assert registry.effective_status(run, now=run.heartbeat_at + timedelta(seconds=30)) == "running"
    assert registry.effective_status(run, now=run.heartbeat_at + STALE) == "lost"


def test_progress_that_stands_still_reads_stalled(registry, monkeypatch):
    here = WorkerIdentity.current()
    run = running_run(registry, here)
    claims = {run.id: run.claim_token}
    registry.heartbeat(claims, {run.id: Progress(2048, longest_gap_seconds=120.0)})
    moved = registry.get(run.id)
    assert moved.frames == 2048 and moved.stall_after == 1200.0  # 10 x the longest gap seen
    assert registry.effective_status(moved, now=moved.progress_at + timedelta(seconds=1100)) == "running"
    assert registry.effective_status(moved, now=moved.progress_at + timedelta(seconds=1300)) == "stalled"
    registry.heartbeat(claims, {run.id: Progress(2048, longest_gap_seconds=120.0)})  # beats, no progress
    assert registry.get(run.id).progress_at == moved.progress_at
    monkeypatch.setenv(liveness.STALLED_AFTER_ENV, "5")
    assert registry.effective_status(moved, now=moved.progress_at + timedelta(seconds=6)) == "stalled"
    assert [r.id for r in registry.list_runs(status="stalled")] == []  # live and just moved
    assert [r.id for r in registry.requeue([run.id], stalled=True)] == []
    monkeypatch.setenv(liveness.STALLED_AFTER_ENV, "0")
    assert [r.id for r in registry.list_runs(status="stalled")] == [run.id]
    (requeued,) = registry.requeue([run.id], stalled=True)
    assert requeued.status == "queued" and requeued.claim_token is None
    assert registry.heartbeat(claims, {run.id: Progress(4096, 1.0)}).gone == {run.id}  # fenced out


def test_a_minimum_stall_limit_of_ten_minutes(registry):
    run = running_run(registry, WorkerIdentity.current())
    registry.heartbeat({run.id: run.claim_token}, {run.id: Progress(2048, longest_gap_seconds=1.0)})
    moved = registry.get(run.id)
    assert registry.effective_status(moved, now=moved.progress_at + timedelta(seconds=590)) == "running"
    assert registry.effective_status(moved, now=moved.progress_at + timedelta(seconds=610)) == "stalled"


def test_stale_heartbeat_from_another_host_is_lost(registry):
    run = running_run(registry, WorkerIdentity("other-node.example", 4242, 1.0e9))
    assert registry.effective_status(run, now=run.heartbeat_at + timedelta(seconds=30)) == "running"
    assert registry.effective_status(run, now=run.heartbeat_at + STALE) == "lost"
    assert registry.mark_lost(now=run.heartbeat_at + STALE) == [run.id]


def test_lost_is_shown_without_writing_and_filters_apply(registry, tmp_path):
    lost = running_run(registry, WorkerIdentity("other-node.example", 4242, 1.0e9), seed=0)
    alive = running_run(registry, WorkerIdentity.current(), seed=1)
    with sqlite3.connect(tmp_path / "registry.db") as conn:  # both heartbeats an hour old
        conn.execute("update runs set heartbeat_at = datetime('now', '-1 hour')")
    assert registry.get(lost.id).status == "lost"
    assert [r.id for r in registry.list_runs(status="lost")] == [lost.id]
    assert [r.id for r in registry.list_runs(status="running")] == [alive.id]
    with sqlite3.connect(tmp_path / "registry.db") as conn:
        assert conn.execute("select status from runs where id = ?", (lost.id,)).fetchone()[0] == "running"


def test_a_worker_that_was_marked_lost_by_mistake_comes_back(registry):
    worker = WorkerIdentity("other-node.example", 4242, 1.0e9)
    run = running_run(registry, worker)
    assert registry.mark_lost(now=run.heartbeat_at + STALE) == [run.id]
    assert registry.heartbeat({run.id: run.claim_token}, {run.id: Progress(10, 1.0)}) == Beat(set(), set())
    assert registry.get(run.id).status == "running"
    registry.requeue([run.id])  # not lost any more: stays running
    assert registry.get(run.id).status == "running"


def test_frames_the_sink_writes_move_the_progress_too(registry):
    """The sink's flushes write a run's frames more often than heartbeats: a heartbeat after them
    sees no change, so the flush itself must move `progress_at`, or a training run reads stalled."""
    here = WorkerIdentity.current()
    run = running_run(registry, here)
    claims = {run.id: run.claim_token}
    registry.heartbeat(claims, {run.id: Progress(2048, longest_gap_seconds=1.0)})
    first = registry.get(run.id)
    registry.update_progress(run.id, frames=4096, claim=run.claim_token)
    flushed = registry.get(run.id)
    assert flushed.frames == 4096 and flushed.progress_at > first.progress_at
    registry.heartbeat(claims, {run.id: Progress(4096, longest_gap_seconds=1.0)})  # nothing new to it
    assert registry.get(run.id).progress_at == flushed.progress_at
    registry.update_progress(run.id, frames=4096, last_eval_return=0.5, claim=run.claim_token)  # no move
    assert registry.get(run.id).progress_at == flushed.progress_at
