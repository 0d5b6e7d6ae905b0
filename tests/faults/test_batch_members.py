"""One seed of a worker's batch stopped or deleted: that seed leaves the batch at the next update
boundary (not at the next 10 s heartbeat), its batch-mates train on and end bit-identical to an
undisturbed run, and the worker does not die."""

from __future__ import annotations

import time

import pytest

from exact_resume import wait_for
from faults.harness import CLI_RUN, differences_from_twin, run_igx, start_igx
from igx.runs.registry import Registry

pytestmark = [pytest.mark.slow, pytest.mark.faults, pytest.mark.timeout(900)]  # `pytest -m faults`

THREE_SEEDS = (*CLI_RUN, "--seeds", "3", "--batch-seeds", "3")


def test_stop_one_seed_and_delete_another_while_their_batch_trains(tmp_path, twin, fault_table):
    home = tmp_path / "home"
    command = start_igx(home, *THREE_SEEDS)
    wait_for(lambda: (home / "registry.db").exists(), timeout=120)
    registry = Registry(f"sqlite:///{home / 'registry.db'}")
    wait_for(lambda: len([r for r in registry.list_runs() if r.status == "running" and r.frames > 0]) == 3,
             timeout=300, period=0.05)
    by_seed = {run.seed: run for run in registry.list_runs()}
    stopped, deleted = by_seed[1].id, by_seed[2].id
    asked_at = time.monotonic()
    assert run_igx(home, "stop", stopped).returncode == 0
    wait_for(lambda: registry.get(stopped).status == "interrupted", timeout=120, period=0.02)
    seen_after = time.monotonic() - asked_at
    removed = run_igx(home, "rm", "--force", "--yes", deleted)
    assert removed.returncode == 0, removed.stderr
    out, err = command.communicate(timeout=600)
    found = []
    if b"Traceback" in err or b"error:" in err:
        found.append("igx run complained: " + err.decode()[-400:])
    if command.returncode != 130:  # seed 0 finished, seed 1 interrupted, seed 2 deleted: not counted
        found.append(f"igx run exit {command.returncode}")
    found += differences_from_twin(twin, registry, by_seed[0].id, home)  # seed 0 trained on, undisturbed
    interrupted = registry.get(stopped)
    if not 0 < interrupted.checkpoint_frames < interrupted.frames_total:
        found.append(f"the stopped seed has no checkpoint before its end ({interrupted.checkpoint_frames})")
    if [r.id for r in registry.list_runs(limit=None) if r.id == deleted]:
        found.append("the deleted run is back")
    if (home / "runs" / deleted).exists():
        found.append("the deleted run's files were written again")
    resumed = run_igx(home, "resume", stopped, timeout=600)
    if resumed.returncode != 0 or registry.get(stopped).status != "finished":
        found.append(f"resume of the stopped seed: exit {resumed.returncode} {resumed.stderr[-300:]}")
    fault_table.record("one seed of a batch stopped, another deleted (--force)", 1, int(not found),
                       f"stop seen in {seen_after:.1f} s; batch-mate identical to the twin; no traceback")
    assert found == []
