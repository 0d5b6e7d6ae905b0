"""Runs of known content, written through the registry's public API as a worker writes them
(claim, evaluations, metrics, progress, status)."""

from __future__ import annotations

import math

import pytest

from igx.runs.records import Evaluation, NewRun, WorkerIdentity


def require(module: str, extra: str):
    try:
        return __import__(module)
    except ImportError:
        pytest.fail(f"{module} is not installed: pip install '.[{extra}]' (the export tests need it)", pytrace=False)


def add_group(registry, *, env: str, algo: str, seeds, group: str | None = None, config: dict | None = None,
              points: int = 4, every: int = 2048, status: str = "finished", metrics: bool = True) -> list[str]:
    """Runs of one group, `points` evaluations each (every `every` frames from 0) with values
    that differ by seed and point, training metrics at every update (a NaN among them), moved to
    `status` as a worker would. Returns their ids by seed."""
    group = group or f"{env}-{algo}"
    settings = {"algo": algo, "env": env, "lr": 0.001, "frames": every * (points - 1), **(config or {})}
    frames_total = every * (points - 1)
    new = [NewRun(group, algo, env, seed, frames_total, {**settings, "seed": seed}) for seed in seeds]
    runs = registry.add_runs(new)
    if status == "queued":
        return [run.id for run in runs]
    registry.claim(WorkerIdentity.current(), run_ids=[run.id for run in runs], limit=len(runs))
    for run in runs:
        write_points(registry, run.id, run.seed, range(points), every, metrics)
        registry.update_progress(run.id, frames=every * (points - 1))
        if status != "running":
            registry.set_status(run.id, status, message=f"{status} at the end")
    return [run.id for run in runs]


def write_points(registry, run_id: str, seed: int, indices, every: int, metrics: bool = True) -> None:
    """Evaluation `k` of `indices` at k*every frames, and the metric rows of the updates up to it."""
    evaluations = [Evaluation(run_id, k * every, 0.1 * k + 0.01 * seed, 0.05 + 0.001 * k, 10.0 - k / 3,
                              min(1.0, 0.2 * k + 0.01 * seed), 64 + k) for k in indices]
    registry.add_evaluations(run_id, evaluations)
    if metrics:
        rows = [(key, k * every, value) for k in indices if k > 0
                for key, value in (("loss/ppo_clip", 1.0 / (k + seed + 1)), ("diag/approx_kl", 0.001 * k + seed),
                                   ("train/return_mean", math.nan if k == 2 else 0.3 * k))]
        registry.add_metrics(run_id, rows)


def contents(registry) -> dict:
    """Everything the registry holds, run by run (igx.runs.imports.RunData by id)."""
    from igx.runs.imports import read_runs

    return {data.id: data for data in read_runs(registry, sorted(registry.list_run_ids(limit=None)))}


def table_sizes(registry) -> dict[str, int]:
    """Rows per table over all runs: an import that duplicated anything shows here."""
    found = contents(registry).values()
    return {"runs": len(found), "events": sum(len(d.events) for d in found),
            "evaluations": sum(len(d.evaluations) for d in found), "metrics": sum(len(d.metrics) for d in found),
            "tags": sum(len(d.tags) for d in found), "notes": sum(len(d.notes) for d in found)}


def same_run(a, b, *, extra_events: int = 0) -> None:
    """Two registries' copies of one run agree on everything they hold (b may have import events)."""
    assert a.row == b.row
    assert a.evaluations == b.evaluations
    assert [(k, f) for k, f, _ in a.metrics] == [(k, f) for k, f, _ in b.metrics]
    assert all(x == y or (x is None and y is None) for (_, _, x), (_, _, y) in zip(a.metrics, b.metrics))
    assert a.events == b.events[:len(a.events)] and len(b.events) == len(a.events) + extra_events
    assert a.tags == b.tags and a.notes == b.notes


def fill_source(registry) -> list[str]:
    ids = add_group(registry, env="example_1", algo="ppo", seeds=[0, 1, 2], points=5)
    ids += add_group(registry, env="late_explore", algo="bc", seeds=[0], status="failed")
    ids += add_group(registry, env="late_explore", algo="bc", seeds=[1], status="queued")
    registry.set_tags(ids[:2], {"baseline": "yes", "owner": "ana"})
    registry.add_note(ids[0], "the one with the [red] spike")
    return ids
