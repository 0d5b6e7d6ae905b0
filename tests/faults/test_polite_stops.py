"""Polite stops: SIGINT/SIGTERM to `igx run`, and straight to a worker, at a random moment ->
a checkpoint at the frames reached, the run `interrupted`, exit 130 (SIGINT) or 143 (SIGTERM);
the resumed run then ends bit-identical to its uninterrupted twin."""

from __future__ import annotations

import random
import signal
import time

import pytest

from exact_resume import start_worker, wait_for
from faults.harness import CLI_RUN, SEED, differences_from_twin, new_run, start_igx
from igx.runs.registry import Registry

pytestmark = [pytest.mark.slow, pytest.mark.faults, pytest.mark.timeout(900)]

CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
MOMENTS = random.Random(143)


def signal_after_evaluations(process, registry: Registry, run_id: str, signum: int) -> None:
    count, delay = MOMENTS.randint(1, 9), MOMENTS.uniform(0.0, 0.6)
    wait_for(lambda: len(registry.evaluations(run_id)) >= count or process.poll() is not None, timeout=300)
    time.sleep(delay)
    process.send_signal(signum)


def stopped_cleanly(registry: Registry, run_id: str, code: int, expected: int) -> list[str]:
    run = registry.get(run_id)
    problems = [] if code == expected else [f"exit {code}, not {expected}"]
    if run.status != "interrupted":
        problems.append(f"status {run.status}")
    if run.checkpoint_frames != run.frames or run.frames in (0, run.frames_total):
        problems.append(f"checkpoint at {run.checkpoint_frames} of {run.frames} frames")
    return problems


@pytest.mark.parametrize("signum", CODES, ids=lambda s: signal.Signals(s).name)
def test_a_signal_to_igx_run_checkpoints_interrupts_and_resumes_exactly(tmp_path, twin, signum, fault_table):
    home = tmp_path / "home"
    cli = start_igx(home, *CLI_RUN)
    wait_for(lambda: (home / "registry.db").exists(), timeout=120)
    registry = Registry(f"sqlite:///{home / 'registry.db'}")
    run_id = wait_for(lambda: [r.id for r in registry.list_runs() if r.status == "running"], timeout=120)[0]
    signal_after_evaluations(cli, registry, run_id, signum)  # the CLI alone: it forwards to its worker
    problems = stopped_cleanly(registry, run_id, cli.wait(timeout=300), CODES[signum])
    resumed = start_igx(home, *CLI_RUN)
    if resumed.wait(timeout=600) != 0:
        problems.append(f"resume exited {resumed.returncode}: {resumed.stderr.read().decode()[-500:]}")
    problems += differences_from_twin(twin, registry, run_id, home)
    name = signal.Signals(signum).name
    fault_table.record(f"{name} to igx run", 1, int(not problems), f"exit {CODES[signum]}, resumed exactly")
    assert (registry.get(run_id).group, registry.get(run_id).seed) == (twin.group, SEED)
    assert problems == []


@pytest.mark.parametrize("signum", CODES, ids=lambda s: signal.Signals(s).name)
def test_a_signal_to_a_worker_checkpoints_interrupts_and_resumes_exactly(tmp_path, twin, signum, fault_table):
    home = tmp_path / "home"
    registry, run_id = new_run(home)
    worker = start_worker(home, run_id)
    signal_after_evaluations(worker, registry, run_id, signum)
    problems = stopped_cleanly(registry, run_id, worker.wait(timeout=300), CODES[signum])
    assert [run.id for run in registry.requeue([run_id])] == [run_id]
    if start_worker(home, run_id).wait(timeout=600) != 0:
        problems.append("the resumed worker failed")
    problems += differences_from_twin(twin, registry, run_id, home)
    name = signal.Signals(signum).name
    fault_table.record(f"{name} to a worker", 1, int(not problems), f"exit {CODES[signum]}, resumed exactly")
    assert problems == []
