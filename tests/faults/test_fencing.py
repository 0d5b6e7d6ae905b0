"""Two writers for one run, and owners that die or hang: the claim token fences every write.

A worker paused long enough to lose its run (SIGSTOP here; a partition or a slow clock alike) and
woken after another worker took the run over and finished it writes nothing more: no metric, no
evaluation, no status, no checkpoint, no pruning of the newer worker's files. A worker killed on
this machine is lost at once, so the same `igx run` typed again resumes it at once.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from exact_resume import start_worker, wait_for
from faults.harness import CLI_RUN, differences_from_twin, leftovers, new_run, run_igx, start_igx
from igx.runs import liveness

pytestmark = [pytest.mark.faults, pytest.mark.timeout(900)]

FIRST_CHECKPOINT = 20480  # update 10 of OVERRIDES' 24


def test_a_paused_worker_whose_run_was_taken_over_writes_nothing(tmp_path, twin, fault_table, monkeypatch):
    home = tmp_path / "home"
    registry, run_id = new_run(home)
    paused = start_worker(home, run_id)
    wait_for(lambda: registry.get(run_id).checkpoint_frames == FIRST_CHECKPOINT or paused.poll() is not None,
             timeout=300, period=0.02)
    os.kill(paused.pid, signal.SIGSTOP)  # frozen mid-training, its heartbeat thread with it
    try:
        monkeypatch.setenv(liveness.STALLED_AFTER_ENV, "0")  # `igx resume --stalled` at once
        assert registry.get(run_id).status == "stalled"
        assert [run.id for run in registry.requeue([run_id], stalled=True)] == [run_id]
        taker = start_worker(home, run_id)
        assert taker.wait(timeout=300) == 0
        finished = registry.get(run_id)
        events_before = len(registry.events(run_id))
    finally:
        os.kill(paused.pid, signal.SIGCONT)
    paused.wait(timeout=120)  # it notices at its next write or look, and leaves without a trace
    found = differences_from_twin(twin, registry, run_id, home) + leftovers(home / "runs" / run_id)
    after = registry.get(run_id)
    if (after.updated_at, after.frames, after.checkpoint) != (finished.updated_at, finished.frames, finished.checkpoint):
        found.append("the woken worker wrote to the run")
    if len(registry.events(run_id)) != events_before:
        found.append("the woken worker added status events")
    log = (home / "runs" / run_id / "log.txt").read_text()
    if "the claim on this run is gone" not in log:
        found.append("the woken worker did not say why it stopped")
    fault_table.record("worker paused past a takeover, then woken (fencing)", 1, int(not found),
                       "takeover finished identical to the twin; the woken worker wrote nothing")
    assert found == []


@pytest.mark.slow  # `pytest -m faults`; tests/runs/test_registry_liveness.py holds the rule in the default suite
def test_a_worker_killed_on_this_machine_is_lost_at_once(tmp_path, twin, fault_table):
    """SIGKILL the whole `igx run` (command and workers) and type it again: the run is resumed at
    once, not "left alone" as running for a minute, and ends identical to the twin."""
    home = tmp_path / "home"
    first = start_igx(home, *CLI_RUN)
    from igx.runs.registry import Registry

    wait_for(lambda: (home / "registry.db").exists(), timeout=120)
    registry = Registry(f"sqlite:///{home / 'registry.db'}")
    wait_for(lambda: [r for r in registry.list_runs() if r.status == "running" and r.frames > 0], timeout=300,
             period=0.05)
    os.killpg(first.pid, signal.SIGKILL)
    first.wait(timeout=60)
    (run,) = registry.list_runs()
    started = time.monotonic()
    wait_for(lambda: registry.get(run.id).status == "lost", timeout=30, period=0.05)  # its pid is gone: at once
    seen_lost_after = time.monotonic() - started
    again = run_igx(home, *CLI_RUN, timeout=600)
    found = []
    if again.returncode != 0:
        found.append(f"exit {again.returncode}: {again.stderr[-500:]}")
    if "left alone" in again.stderr:
        found.append("the dead run was left alone")
    found += differences_from_twin(twin, registry, run.id, home)
    fault_table.record("igx run SIGKILLed with its workers, typed again at once", 1, int(not found),
                       f"lost within {seen_lost_after:.1f} s, resumed, identical to the twin")
    assert found == []
