"""A checkpoint is never ahead of the registry: at the default evaluation schedule (every 8192
frames, 4 updates) checkpoints (every 10 updates) fall between evaluations, where the sink still
buffers the rows of the last updates. A SIGKILL right after such a checkpoint is recorded, then
resume, must end with every metric row of the uninterrupted twin, not only its evaluations and
weights."""

from __future__ import annotations

import pytest

from exact_resume import declare_lost_and_requeue, start_worker
from faults.harness import differences_from_twin, leftovers, start_faulty_worker, train_twin
from igx.runs.sink import FLUSH_SECONDS_ENV

pytestmark = [pytest.mark.slow, pytest.mark.faults, pytest.mark.timeout(900)]  # `pytest -m faults`

# The default evaluation schedule: 8192 frames; fewer episodes to keep it quick (not the schedule).
DEFAULT_SCHEDULE = {"frames": 49152, "eval_every": 8192, "eval_episodes": 32}
EVALUATIONS = list(range(0, 49153, 8192))


@pytest.fixture(scope="module")
def default_schedule_twin(tmp_path_factory):
    return train_twin(tmp_path_factory.mktemp("twin-default-schedule"), DEFAULT_SCHEDULE)


def test_a_kill_right_after_a_checkpoint_loses_no_metric_row(tmp_path, default_schedule_twin, fault_table,
                                                            monkeypatch):
    from exact_resume import enqueue
    import faults.harness as harness

    home = tmp_path / "home"
    registry, run_id = enqueue(home, "ppo", "late_explore", "minigrid", harness.SEED, DEFAULT_SCHEDULE)
    # rows wait in the sink for the next evaluation or checkpoint, however slow the machine is
    monkeypatch.setenv(FLUSH_SECONDS_ENV, "3600")
    killed = start_faulty_worker(home, run_id, "checkpoint_recorded:1").wait(timeout=300)
    assert killed == -9, "the worker was not killed at the checkpoint"
    assert registry.get(run_id).checkpoint_frames == 20480  # update 10, between the evaluations at 16384 and 24576
    declare_lost_and_requeue(registry, run_id)
    assert start_worker(home, run_id).wait(timeout=300) == 0
    monkeypatch.setattr(harness, "EVALUATION_FRAMES", EVALUATIONS)
    found = differences_from_twin(default_schedule_twin, registry, run_id, home) + leftovers(home / "runs" / run_id)
    fault_table.record("SIGKILL right after a checkpoint between evaluations (default schedule)", 1,
                       int(not found), "resumed; metric rows, evaluations, weights identical to the twin")
    assert found == []
