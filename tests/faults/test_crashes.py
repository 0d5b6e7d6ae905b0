"""Crashes: a worker SIGKILLed at 20 moments (random ones, which land mid-rollout, mid-update or
mid-evaluation, and deliberate ones mid-checkpoint-write and mid-transaction through IGX_FAULT)
resumes, and every run ends bit-identical (CPU) to its uninterrupted twin: the same evaluation
rows (none missing, none twice), the same metric rows, the same final weights."""

from __future__ import annotations

import random
from collections import Counter

import pytest

from exact_resume import declare_lost_and_requeue, kill_after_evaluations, start_worker
from faults.harness import differences_from_twin, leftovers, new_run, start_faulty_worker
from igx.runs.checkpoints import checkpoints_in, frames_of

pytestmark = [pytest.mark.slow, pytest.mark.faults, pytest.mark.timeout(1200)]

UPDATES, FRAMES_PER_UPDATE, EVAL_EVERY_UPDATES = 24, 2048, 2
CHECKPOINT_UPDATES = (10, 20, 24)
# Two kills per run, then an uninterrupted finish: 7 random, 4 checkpoint, 5 metric, 4 evaluation.
RUNS = [
    ("random", "checkpoint_write"), ("random", "metric_transaction"),
    ("random", "evaluation_transaction"), ("checkpoint_write", "random"),
    ("metric_transaction", "random"), ("evaluation_transaction", "random"),
    ("random", "metric_transaction"), ("checkpoint_write", "evaluation_transaction"),
    ("metric_transaction", "checkpoint_write"), ("evaluation_transaction", "metric_transaction"),
]
LAST_RANDOM_EVALUATION = 10  # of 13 (frame 0's first): leaves the worker a few seconds to be killed in
# the latest occurrence a first kill may pick: checkpoint 1 is at update 10 (6 evaluations done, frame 0's first)
FIRST_KILL_LIMIT = {"checkpoint_write": 1, "metric_transaction": 8, "evaluation_transaction": 8}
DESCRIPTIONS = {
    "random": "SIGKILL at a random moment (rollout/update/evaluation)",
    "checkpoint_write": "SIGKILL mid-checkpoint-write",
    "metric_transaction": "SIGKILL mid-metric-transaction",
    "evaluation_transaction": "SIGKILL mid-evaluation-transaction",
}


def resume_update(run_dir) -> int:
    """The update a resumed worker starts from: its newest checkpoint's (0 without one)."""
    found = checkpoints_in(run_dir) if run_dir.is_dir() else []
    return frames_of(found[0]) // FRAMES_PER_UPDATE if found else 0


def reachable(point: str, start: int) -> int:
    """How often a worker starting at update `start` passes `point` before it finishes."""
    if point == "checkpoint_write":
        return sum(1 for update in CHECKPOINT_UPDATES if update > start)
    return (UPDATES - start) // EVAL_EVERY_UPDATES  # one evaluation, one metric flush at least, each


def kill_once(kind: str, first: bool, home, registry, run_id, draw: random.Random) -> str | None:
    """Kill one attempt of the run at a moment of `kind`; the moment, or None if it never came."""
    if kind == "random":
        done = len(registry.evaluations(run_id))
        count, delay = draw.randint(done + 1, LAST_RANDOM_EVALUATION), draw.uniform(0.0, 0.6)
        killed = kill_after_evaluations(start_worker(home, run_id), registry, run_id, count, delay)
        return f"eval {count}+{delay:.2f}s" if killed else None
    limit = reachable(kind, resume_update(home / "runs" / run_id))
    if first:  # leave evaluations for a random kill after it (see LAST_RANDOM_EVALUATION)
        limit = min(limit, FIRST_KILL_LIMIT[kind])
    nth = draw.randint(1, limit)
    worker = start_faulty_worker(home, run_id, f"{kind}:{nth}")
    return f"{kind}:{nth}" if worker.wait(timeout=300) == -9 else None


def test_sigkill_at_20_moments_then_every_run_resumes_exactly(tmp_path, twin, fault_table):
    draw = random.Random(20230501)
    tries, survived, moments, problems = Counter(), Counter(), [], []
    for index, kinds in enumerate(RUNS):
        home = tmp_path / f"run{index}"
        registry, run_id = new_run(home)
        hit = []
        for position, kind in enumerate(kinds):
            moment = kill_once(kind, position == 0, home, registry, run_id, draw)
            hit.append(moment)
            if moment is not None:
                declare_lost_and_requeue(registry, run_id)
        assert start_worker(home, run_id).wait(timeout=300) == 0
        found = differences_from_twin(twin, registry, run_id, home) + leftovers(home / "runs" / run_id)
        if registry.get(run_id).attempts != 3:
            found.append(f"{registry.get(run_id).attempts} attempts")
        found += [f"{kind} moment never reached" for kind, moment in zip(kinds, hit) if moment is None]
        for kind, moment in zip(kinds, hit):
            tries[kind] += 1
            survived[kind] += int(not found)
        moments.append(f"run {index}: {', '.join(str(m) for m in hit)}")
        problems += [f"run {index}: {problem}" for problem in found]
    for kind, description in DESCRIPTIONS.items():
        fault_table.record(description, tries[kind], survived[kind],
                           "resumed; evaluations, metrics, weights identical to the twin")
    print("\n".join(moments))
    assert sum(tries.values()) == 20
    assert problems == []
