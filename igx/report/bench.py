"""`python -m igx.report.bench`: time `igx compare --figure 2` and `igx ls` on a full Figure-2 registry.

Fills a temporary registry through the public API (add_runs, claim, add_evaluations, set_status)
with 720 runs (8 maps x 9 algorithms x 10 seeds) of 128 evaluation points each, then times:
the Figure-2 pipeline in this process (what the command does after start-up, default 2,000
resamples), and the commands as a user starts them (`python -m igx ...`, interpreter start and
imports included). Targets: compare --figure 2 under 5 s, ls under 0.5 s.

The filling helpers are also what the report's tests use to build registries of known runs.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from igx.report import grid
from igx.runs.records import Evaluation, NewRun, WorkerIdentity

COMPARE_TARGET_S, LS_TARGET_S = 5.0, 0.5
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


def time_command(args: list[str], env: dict[str, str]) -> tuple[float, float, int, str]:
    """(wall, CPU seconds) of `python -m igx ARGS` started as a user would, its exit code, stderr."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "igx", *args], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.returncode, done.stderr.strip()


def time_pipeline(registry, home: Path, resamples: int) -> tuple[float, float]:
    """(wall, CPU seconds) of the Figure-2 pipeline in this process."""
    from igx.report.pipeline import Query, figure2
    from igx.report.stats import Bootstrap

    start, cpu = time.perf_counter(), time.process_time()
    figure2(registry, Query(), band="ci", bootstrap=Bootstrap(resamples=resamples),
            out=home / "bench-figure", home=home)
    return time.perf_counter() - start, time.process_time() - cpu


def report(label: str, wall: float, cpu: float, target: float) -> None:
    """One line; CPU time is printed too because a busy machine inflates the wall time."""
    verdict = "ok" if wall < target else "over target"
    print(f"{label:<46} {wall:6.2f} s wall, {cpu:6.2f} s CPU   (target < {target:g} s: {verdict})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m igx.report.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per (map, algorithm)")
    parser.add_argument("--points", type=int, default=128, help="evaluation points per run")
    parser.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
    args = parser.parse_args(argv)
    from igx.runs.registry import Registry

    with tempfile.TemporaryDirectory(prefix="igx-bench-") as tmp:
        home = Path(tmp)
        env = {**os.environ, "IGX_HOME": str(home)}
        env.pop("IGX_DATABASE_URL", None)
        with Registry(f"sqlite:///{home / 'registry.db'}") as registry:
            start = time.perf_counter()
            count = fill_figure2_registry(registry, seeds=args.seeds, points=args.points)
            print(f"filled {count} runs x {args.points} evaluation points in {time.perf_counter() - start:.1f} s")
            wall, cpu = time_pipeline(registry, home, args.resamples)
            report(f"figure 2 pipeline, in process ({args.resamples} resamples)", wall, cpu, COMPARE_TARGET_S)
        wall, cpu, code, err = time_command(["compare", "--figure", "2", "--out", str(home / "cli-figure"),
                                             "--resamples", str(args.resamples)], env)
        if code == 0:
            report("igx compare --figure 2 (new process)", wall, cpu, COMPARE_TARGET_S)
        elif "No such command" in err:
            print("igx compare --figure 2 (new process): `compare` is not wired into igx.cli.app yet")
        else:
            print(f"igx compare --figure 2 (new process) failed with exit {code}:\n{err}")
        for args_ in (["ls"], ["ls", "--all"]):
            wall, cpu, code, err = time_command(args_, env)
            label = f"igx {' '.join(args_)} (new process)" + ("" if code == 0 else f" exit {code}")
            report(label, wall, cpu, LS_TARGET_S)
    return 0


if __name__ == "__main__":
    sys.exit(main())
