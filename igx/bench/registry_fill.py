"""Registries of known runs, filled through the registry's public API as workers would fill them.

`add_run` writes one run with given evaluation points and moves it to a status (claim, write
evaluations, finish); `fill_figure2_registry` writes the full Figure-2 grid (8 maps x 9 algorithms
x 10 seeds). The report's and the CLI's tests build their registries with these, and the report
timing (`compare_timing.py`) fills its registry with them.
"""

from __future__ import annotations

import numpy as np

from igx.report import grid
from igx.runs.records import Evaluation, NewRun, WorkerIdentity

EPISODES = 512


def add_run(registry, *, env: str, algo: str, seed: int, frames: list[int], returns, success=None,
            group: str | None = None, status: str = "finished", frames_total: int | None = None,
            config: dict | None = None, return_std: float = 0.0, episodes: int | None = None):
    """One run with these evaluation points, moved to `status` as a worker would (claim, write
    evaluations, finish); returns the Run as the registry now holds it. `config` adds to its
    (minimal) configuration; `return_std` and `episodes` are every point's episode spread and count."""
    group = group or f"{env}-{algo}"
    total = frames_total or (frames[-1] if frames else 0)
    run = registry.add_runs([NewRun(group, algo, env, seed, total,
                                    {"algo": algo, "env": env, **(config or {}), "seed": seed})])[0]
    if status == "queued":
        return run
    registry.claim(WorkerIdentity.current(), run_ids=[run.id])
    success = returns if success is None else success
    points = [Evaluation(run.id, int(f), float(r), float(return_std), 10.0, float(s), episodes or EPISODES)
              for f, r, s in zip(frames, returns, success)]
    if points:
        registry.add_evaluations(run.id, points)
    if status != "running":
        registry.set_status(run.id, status)
    return registry.get(run.id)


def learning_curve(rng: np.random.Generator, points: int, ceiling: float) -> np.ndarray:
    """A noisy saturating curve from 0 toward `ceiling`, clipped to [0, 1]."""
    x = np.linspace(0.0, 1.0, points)
    rate = rng.uniform(2.0, 8.0)
    return np.clip(ceiling * (1.0 - np.exp(-rate * x)) + rng.normal(0.0, 0.03, points), 0.0, 1.0)


def fill_figure2_registry(registry, *, seeds: int = 10, points: int = 128, every: int = 8192, seed: int = 0) -> int:
    """8 maps x 9 algorithms x `seeds` finished runs of `points` evaluations; returns the count.

    Runs of a group are claimed together, as a worker with --batch-seeds does.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    frames = [every * (i + 1) for i in range(points)]
    maps = [panel.id for panel in grid.figure2_panels() if panel.family == grid.MINIGRID]
    worker = WorkerIdentity.current()
    count = 0
    for env in maps:
        for algo in grid.grid_algorithm_ids():
            group = f"{env}-{algo}"
            config = {"algo": algo, "env": env}
            runs = registry.add_runs([NewRun(group, algo, env, s, frames[-1], {**config, "seed": s})
                                      for s in range(seeds)])
            registry.claim(worker, run_ids=[r.id for r in runs], limit=seeds)
            ceiling = rng.uniform(0.3, 0.95)
            for run in runs:
                curve = learning_curve(rng, points, ceiling)
                registry.add_evaluations(run.id, [Evaluation(run.id, f, float(v), 0.0, 10.0, float(v), EPISODES)
                                                  for f, v in zip(frames, curve)])
                registry.set_status(run.id, "finished")
                count += 1
    return count
