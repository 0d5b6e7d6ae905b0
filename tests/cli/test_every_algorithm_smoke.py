"""Every algorithm through real workers and the registry, on a Minigrid map and a graph example:
a few updates, metric rows present and finite, evaluations recorded."""

import math

import pytest

from igx.agents import spec
from igx.agents.config import resolve
from igx.cli.run import execute
from igx.runs.records import NewRun
from igx.runs.registry import Registry

TINY = {"frames": 2048, "eval_every": 1024, "eval_episodes": 16, "num_envs": 4, "steps_per_env": 64,
        "minibatch_size": 64}


@pytest.mark.slow  # the default suite trains and resumes every algorithm in tests/agents/test_every_algorithm.py
def test_every_algorithm_writes_metrics_and_evaluations(igx_home):
    igx_home.mkdir(parents=True)
    registry = Registry()
    new = []
    for env, family in (("late_explore", "minigrid"), ("example_2", "graph")):
        for algo in spec.algorithm_ids():
            resolved = resolve(algo, env, family, TINY)
            new.append(NewRun(group=resolved.group, algo=algo, env=env, seed=0, frames_total=2048,
                              config={**resolved.config, "seed": 0}))
    runs = registry.add_runs(new)
    assert execute(registry, [r.id for r in runs], jobs=2, batch_seeds=1, threads=1) == 0
    for run in runs:
        done = registry.get(run.id)
        assert done.status == "finished", (run.name, done.error)
        rows = registry.metrics(run.id)
        keys = {key for key, _, _ in rows}
        assert rows and all(math.isfinite(value) for _, _, value in rows), run.name
        algo = spec.get_algorithm(run.algo)
        prefix = "" if len(algo.streams) == 1 else f"{algo.streams[-1].name}/"
        assert any(k.startswith(f"{prefix}loss/") for k in keys), (run.name, keys)
        assert [e.frames for e in registry.evaluations(run.id)] == [0, 1024, 2048]
