"""What a worker spends beside its updates, evaluations and checkpoint files: its start and its
registry writes, measured with the worker's own code on a fresh SQLite registry.

- ``worker_start_s``: a worker process from its launch to its exit when it finds nothing to
  claim (`python -m igx.runs.worker`: the interpreter, torch's and igx's imports, the registry);
- ``group_build_s``: a group's runs built as a worker builds them once it has claimed them
  (each seed's `Trainer`: networks, optimisers, environments);
- ``evaluation_write_s``: one evaluation's registry writes as the worker's sink makes them (the
  pending metric rows of the updates since the last write, the run's progress, the evaluation
  row: three fenced transactions, each waiting for its commit);
- ``flush_write_s``: one of the sink's periodic flushes (an update's metric rows and the progress);
- ``update_record_s``: one update's record as the loop hands it to the sink (its log line's
  progress and its metric rows, buffered), each seed's, each update;
- ``checkpoint_record_s``: what a checkpoint costs beyond its files (the bench's trained groups
  time those): the sink's flush before it, the registry's record, the pruning of older files.

`igx.bench.summary.slice_projection` books them beside the training, evaluation and checkpoint
time of a real slice: a measured run spent about 30 s of 430 s on them (docs/decisions.md
"The slice projection books the worker's start and registry writes").
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from igx.bench.timing import median, timed_calls

ENV_ID = "late_explore"
# an evaluation follows 4 updates' rows (eval_every 8192, 2048 frames an update), 16 keys each
UPDATES_PER_EVALUATION = 4
METRIC_KEYS = 16


def measure_worker_costs(seeds: int, repeats: int) -> dict:
    with tempfile.TemporaryDirectory() as home:
        start = [idle_worker_seconds(Path(home)) for _ in range(repeats)]
        build = timed_calls(lambda: build_and_close(seeds), repeats)
        evaluation, flush, record, saves, files = sink_write_seconds(Path(home), repeats=max(20, 10 * repeats))
    return {"seeds": seeds, "worker_start_s": median(start), "group_build_s": median(build),
            "evaluation_write_s": median(evaluation), "flush_write_s": median(flush),
            "update_record_s": median(record), "checkpoint_record_s": max(0.0, median(saves) - median(files)),
            "samples": {"worker_start_s": start, "group_build_s": build, "evaluation_write_s": evaluation,
                        "flush_write_s": flush, "update_record_s": record, "checkpoint_save_s": saves,
                        "checkpoint_files_s": files}}


def idle_worker_seconds(home: Path) -> float:
    """A worker launched as the local executor launches one, finding no run to claim."""
    env = {**os.environ, "IGX_HOME": str(home)}
    env.pop("IGX_DATABASE_URL", None)
    env.pop("IGX_DATABASE_URL_FILE", None)
    command = [sys.executable, "-m", "igx.runs.worker", "--ids", "no-such-run", "--batch-seeds", "10"]
    began = time.perf_counter()
    subprocess.run(command, env=env, check=True, capture_output=True, timeout=300)
    return time.perf_counter() - began


def build_and_close(seeds: int) -> None:
    from igx.bench.training import build_trainers

    for trainer in build_trainers("ppo", seeds, "fp32", ENV_ID):
        trainer.close()


def sink_write_seconds(home: Path, repeats: int) -> tuple[list[float], ...]:
    """One claimed run's sink and checkpointer on a fresh registry under `home`: the seconds of
    `repeats` evaluation writes, of as many periodic flushes, of each update's record, of as many
    checkpoints saved as the worker saves them and of their files alone (a fresh PPO run's state)."""
    from igx.agents.config import resolve
    from igx.agents.evaluate import EvalResult
    from igx.agents.loop import UpdateProgress, checkpoint, TrainingRun, main_losses
    from igx.bench.training import build_trainers
    from igx.runs.checkpoints import RegistryCheckpointer, write_checkpoint_files
    from igx.runs.claims import ClaimedRegistry
    from igx.runs.records import NewRun, WorkerIdentity
    from igx.runs.registry import Registry
    from igx.runs.sink import RegistrySink

    resolved = resolve("ppo", ENV_ID, "minigrid", {})
    keys = [f"loss/term{k}" if k < 3 else f"diag/key{k}" for k in range(METRIC_KEYS)]
    log = logging.getLogger("igx.bench.worker_costs")
    log.addHandler(logging.NullHandler())
    log.propagate = False
    with Registry(f"sqlite:///{home / 'sink-registry.db'}") as registry:
        registry.add_runs([NewRun(resolved.group, "ppo", ENV_ID, 0, resolved.config["frames"],
                                  {**resolved.config, "seed": 0})])
        runs = registry.claim(WorkerIdentity.current(), limit=1)
        claims = ClaimedRegistry(registry, runs)
        sink = RegistrySink(claims, runs[0].id, log)
        sink.period = float("inf")  # flushed here only
        trainer = build_trainers("ppo", 1, "fp32", ENV_ID)[0]
        run = TrainingRun(trainer, sink, RegistryCheckpointer(claims, runs[0].id, home / "run", log, attempt=1))
        (home / "run").mkdir(exist_ok=True)
        frames, evaluation, flush, record, saves, files = 0, [], [], [], [], []

        def update_record() -> None:  # as igx.agents.loop.after_update records an update
            nonlocal frames
            frames += 2048
            values = dict.fromkeys(keys, 0.5)

            def record_update() -> None:
                sink.progress(UpdateProgress(updates=frames // 2048, frames=frames, frames_total=2**20,
                                             frames_per_second=3000.0, losses=main_losses(values)))
                sink.metrics(frames, values)

            timed_into(record, record_update)

        for _ in range(repeats):
            for _ in range(UPDATES_PER_EVALUATION):
                update_record()
            result = EvalResult(frames=frames, return_mean=0.5, return_std=0.1, episode_length_mean=20.0,
                                success_rate=0.5, episodes=512)
            timed_into(evaluation, lambda: sink.evaluation(result))
            update_record()
            timed_into(flush, sink.flush)
            trainer.frames = frames  # each checkpoint a new one, as every ten updates
            timed_into(saves, lambda: checkpoint(run))
            timed_into(files, lambda: write_checkpoint_files(home / "files.pt", trainer.state_dict()))
        trainer.close()
    return evaluation, flush, record, saves, files


def timed_into(samples: list[float], call) -> None:
    """Appends the wall seconds of one `call()` to `samples`."""
    began = time.perf_counter()
    call()
    samples.append(time.perf_counter() - began)
