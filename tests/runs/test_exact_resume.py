"""Resume is exact: a run SIGKILLed at random moments and resumed ends with the same evaluation
rows and the same final weights as the same seed trained without interruption (CPU)."""

import random

import pytest

from exact_resume import (assert_same_weights, declare_lost_and_requeue, enqueue, evaluation_rows,
                          final_weights, kill_after_evaluations, start_worker, train_uninterrupted)
from igx.runs.paths import run_dir

# 24 updates: checkpoints at updates 10 and 20 and the end, evaluations at frame 0 and every 2 updates.
OVERRIDES = {"frames": 49152, "eval_every": 4096, "eval_episodes": 64}


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    home = tmp_path_factory.mktemp("uninterrupted")
    registry, run_id = enqueue(home, "ppo", "late_explore", "minigrid", 3, OVERRIDES)
    train_uninterrupted(home, run_id)
    return evaluation_rows(registry, run_id), final_weights(run_dir(run_id))


@pytest.mark.slow  # the default suite keeps exact resume per algorithm (tests/agents/test_every_algorithm.py)
# and the fault suite's crash tests; this one kills at random moments, for minutes
def test_sigkill_at_random_moments_then_resume_is_exact(tmp_path, twin, monkeypatch):
    rows, weights = twin
    home = tmp_path / "killed"
    registry, run_id = enqueue(home, "ppo", "late_explore", "minigrid", 3, OVERRIDES)
    monkeypatch.setenv("IGX_HOME", str(home))
    moments = random.Random(20230501)
    kills = 0
    for count in sorted(moments.sample(range(1, 12), 4)):  # 13 evaluations in all, frame 0's first
        if not kill_after_evaluations(start_worker(home, run_id), registry, run_id, count, moments.uniform(0.0, 0.6)):
            break
        kills += 1
        declare_lost_and_requeue(registry, run_id)
    if registry.get(run_id).status != "finished":
        worker = start_worker(home, run_id)
        assert worker.wait(timeout=600) == 0
    assert kills >= 3, "the worker finished before it could be killed; the test proved nothing"
    assert registry.get(run_id).status == "finished"
    assert evaluation_rows(registry, run_id) == rows
    assert [r["frames"] for r in rows] == list(range(0, 49153, 4096))
    assert_same_weights(final_weights(run_dir(run_id)), weights)
    attempts = registry.get(run_id).attempts
    assert attempts == kills + 1
