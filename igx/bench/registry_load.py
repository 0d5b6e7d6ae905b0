"""Registry load benchmark: 100,000 runs and 10 million metric rows, then igx's listings timed.

A registry of that size is filled, then the listing commands are timed as a user runs them.

    python -m igx.bench.registry_load [--path /tmp/igx-loadbench] [--refill] [--repeats 3] [--writes-only]

The registry is filled through the public API only (add_runs, claim, set_status, add_evaluations,
add_metrics in chunks) and kept under --path between invocations: filling takes minutes, timing
seconds. Targets: `igx ls` under 1 s, `igx ls --all -q` under 3 s, `igx show` under
0.5 s, `igx compare` over 720 runs under 5 s. Each command is timed as a fresh process (what a
user waits for) and beside it the same command on an empty registry (interpreter and imports), so
the part that grows with the registry can be told apart.

Beside the reads, the write throughput (`registry_writes`): --writers processes, each flushing
metric rows the way a worker's sink does, all at once; --writes-only measures nothing else.

The commands are timed through `igx` itself (`python -m igx ...`, and `igx.cli.app` in this
process): a benchmark of the CLI may import it, while `igx.runs` never does (docs/design.md
"Dependency rules").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from igx.bench.registry_writes import FLUSHES, METRIC_KEYS, ROWS_PER_FLUSH, WRITERS, write_throughput

RUNS = 100_000
METRIC_ROWS = 10_000_000
SEEDS_PER_GROUP = 10
COMPARE_ENV, COMPARE_SEEDS = "late_explore", 80  # 9 algorithms x 80 seeds = the 720 compared
EVALUATION_POINTS = 16
OTHER_RUNS_WITH_EVALUATIONS = 10_000
METRIC_CHUNK = 4_000  # rows per add_metrics call: 500 updates of 8 keys, a long run's history
ADD_CHUNK = 1_000
DEAD_OWNER = (3_999_999, 1.0)  # a pid and start time no live process has: its runs read `lost`
TARGETS = {"ls": 1.0, "ls --all -q": 3.0, "show": 0.5, "compare (720 runs)": 5.0}


@dataclass(frozen=True)
class Population:
    runs: int = RUNS
    metric_rows: int = METRIC_ROWS
    compare_runs: int = 9 * COMPARE_SEEDS


def status_of(index: int) -> str:
    """The mix of a registry in long use: mostly finished, some failed, stopped, waiting, lost."""
    return {0: "running", 1: "failed", 2: "interrupted", 3: "queued"}.get(index % 20, "finished")


def planned_groups(population: Population):
    """(algo, env, overrides, seeds) per group: the compared grid last, so it is the most recent."""
    from igx.algorithms import figure2_ids

    algos = figure2_ids()
    envs = ["single_branch", "backtrack_1", "backtrack_2", "early_explore_1", "early_explore_2",
            "early_explore_3", "open", "example_1", "example_2", "example_3", "example_4"]
    others = (population.runs - population.compare_runs) // SEEDS_PER_GROUP
    for index in range(others):
        lr = 1e-4 * (1 + index // (len(algos) * len(envs)))  # a learning-rate sweep: new groups
        yield algos[index % len(algos)], envs[(index // len(algos)) % len(envs)], {"lr": lr}, SEEDS_PER_GROUP
    for algo in algos:
        yield algo, COMPARE_ENV, {}, COMPARE_SEEDS


def enqueue_everything(registry, population: Population) -> list:
    from igx.agents.config import resolve
    from igx.runs.records import NewRun

    family = {COMPARE_ENV: "minigrid"}
    new = []
    for algo, env, overrides, seeds in planned_groups(population):
        resolved = resolve(algo, env, family.get(env, "graph" if env.startswith("example") else "minigrid"),
                           {"frames": 65536, **overrides})
        new += [NewRun(resolved.group, algo, env, seed, 65536, {**resolved.config, "seed": seed})
                for seed in range(seeds)]
    runs = []
    for start in range(0, len(new), ADD_CHUNK):
        runs += registry.add_runs(new[start:start + ADD_CHUNK])
    return runs


def settle_statuses(registry, runs: list) -> None:
    """Claim every run that is not to stay queued (the to-be-lost ones first: their heartbeats must
    be stale when timing starts), then end each as its planned status says."""
    from igx.runs.liveness import current_host
    from igx.runs.records import WorkerIdentity

    owner = WorkerIdentity(current_host(), *DEAD_OWNER)
    compared = {run.id for run in runs if run.env == COMPARE_ENV}
    planned = {run.id: "finished" if run.id in compared else status_of(i) for i, run in enumerate(runs)}
    for wanted in ("running", "finished", "failed", "interrupted"):
        ids = [run_id for run_id, status in planned.items() if status == wanted]
        for start in range(0, len(ids), ADD_CHUNK):
            claim_all(registry, owner, ids[start:start + ADD_CHUNK])
    for run_id, status in planned.items():
        if status in ("finished", "failed", "interrupted"):
            registry.set_status(run_id, status, error="RuntimeError: diverged" if status == "failed" else None)


def claim_all(registry, owner, ids: list[str]) -> None:
    """`claim` takes one group at a time: repeat until these ids are all taken."""
    while registry.claim(owner, run_ids=ids, limit=len(ids)):
        pass


def add_results(registry, runs: list, population: Population) -> int:
    """Evaluation points for the compared runs and 10,000 others; metric rows, 4,000 to a call, for
    as many finished runs as `metric_rows` needs. Returns the metric rows written."""
    from igx.runs.records import Evaluation

    finished = [run for run in runs if run.env == COMPARE_ENV]
    finished += [run for i, run in enumerate(runs) if run.env != COMPARE_ENV and status_of(i) == "finished"][
        :OTHER_RUNS_WITH_EVALUATIONS]
    for run in finished:
        points = [Evaluation(run.id, 4096 * (k + 1), 0.5 + 0.03 * k + 0.001 * run.seed, 0.1, 40.0 - k, 0.6, 512)
                  for k in range(EVALUATION_POINTS)]
        registry.add_evaluations(run.id, points)
    keys = [f"loss/term{k}" for k in range(METRIC_KEYS)]
    rows = [(keys[r % METRIC_KEYS], 128 * (r // METRIC_KEYS + 1), r / METRIC_CHUNK) for r in range(METRIC_CHUNK)]
    with_metrics = finished[: population.metric_rows // METRIC_CHUNK]
    for run in with_metrics:
        registry.add_metrics(run.id, rows)
    return len(with_metrics) * METRIC_CHUNK


def fill(path: Path, population: Population) -> float:
    from igx.runs.registry import Registry

    started = time.monotonic()
    path.mkdir(parents=True, exist_ok=True)
    with Registry(f"sqlite:///{path / 'registry.db'}") as registry:
        runs = enqueue_everything(registry, population)
        print(f"queued {len(runs)} runs ({time.monotonic() - started:.0f} s)", file=sys.stderr)
        settle_statuses(registry, runs)
        print(f"statuses settled ({time.monotonic() - started:.0f} s)", file=sys.stderr)
        written = add_results(registry, runs, population)
    seconds = time.monotonic() - started
    (path / "population.json").write_text(json.dumps({**asdict(population), "metric_rows_written": written,
                                                      "fill_seconds": seconds}))
    return seconds


def timed(home: Path, args: list[str], repeats: int) -> float:
    """Median wall time of `igx ARGS` as a fresh process, output discarded."""
    env = dict(os.environ, IGX_HOME=str(home))
    env.pop("IGX_DATABASE_URL", None)
    times = []
    for _ in range(repeats):
        started = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "igx", *args], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
        times.append(time.monotonic() - started)
        if done.returncode != 0:
            raise SystemExit(f"igx {' '.join(args)} failed: {done.stderr.strip()}")
    return statistics.median(times)


def in_process(home: Path, args: list[str]) -> float:
    """Wall time of `igx ARGS` inside this process with its imports already done: the part of a
    command that grows with the registry, apart from interpreter start and imports."""
    import contextlib
    import io

    from igx.cli import app

    previous = os.environ.get("IGX_HOME")
    os.environ["IGX_HOME"] = str(home)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            app(args, standalone_mode=False)  # warms the imports this command needs
            started = time.monotonic()
            app(args, standalone_mode=False)
            return time.monotonic() - started
    finally:
        os.environ["IGX_HOME"] = previous or ""
        if previous is None:
            del os.environ["IGX_HOME"]


def commands(registry) -> dict[str, list[str]]:
    """The timed command lines; `show` takes a compared run (16 evaluations, a status history)."""
    shown = registry.list_runs(env=COMPARE_ENV, limit=1)[0].id
    return {"ls": ["ls"], "ls --all -q": ["ls", "--all", "-q"], "show": ["show", shown],
            "compare (720 runs)": ["compare", "--env", COMPARE_ENV, "--json"]}


def wait_until_stale(registry) -> None:
    """The runs meant to read `lost` must have heartbeats older than the 60 s rule."""
    from datetime import datetime, timezone

    from igx.runs.liveness import LOST_AFTER_SECONDS

    beats = [run.heartbeat_at for run in registry.list_runs(status="lost", limit=1)]
    if not beats:
        running = registry.list_runs(status="running", limit=None)
        oldest = min(run.heartbeat_at for run in running)
        age = (datetime.now(timezone.utc) - oldest).total_seconds()
        time.sleep(max(0.0, LOST_AFTER_SECONDS + 1 - age))


def report(path: Path, repeats: int) -> dict:
    from igx.runs.registry import Registry

    empty = path.parent / (path.name + "-empty")
    empty.mkdir(exist_ok=True)
    with Registry(f"sqlite:///{path / 'registry.db'}") as registry:
        wait_until_stale(registry)
        lines = commands(registry)
        counts = {"runs": len(registry.list_runs(limit=None)), "lost": len(registry.list_runs(status="lost", limit=None))}
    Registry(f"sqlite:///{empty / 'registry.db'}").close()
    rows = {}
    for name, args in lines.items():
        baseline_args = args if name != "show" else ["ls", "--limit", "1"]  # no run to show when empty
        rows[name] = {"seconds": timed(path, args, repeats), "empty_registry_seconds": timed(empty, baseline_args, repeats),
                      "in_process_seconds": in_process(path, args), "target": TARGETS[name]}
    return {"population": json.loads((path / "population.json").read_text()), "counts": counts,
            "load_average": os.getloadavg(), "commands": rows}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m igx.bench.registry_load", description=__doc__.splitlines()[0])
    parser.add_argument("--path", type=Path, default=Path("/tmp/igx-loadbench"), help="where the filled registry is kept")
    parser.add_argument("--refill", action="store_true", help="fill a new registry even if one is kept there")
    parser.add_argument("--repeats", type=int, default=3, help="timings per command (the median is reported)")
    parser.add_argument("--runs", type=int, default=RUNS, help="runs in a new registry (try the bench small)")
    parser.add_argument("--metric-rows", type=int, default=METRIC_ROWS, help="metric rows in a new registry")
    parser.add_argument("--writers", type=int, default=WRITERS, help="processes writing at once in the write bench")
    parser.add_argument("--flushes", type=int, default=FLUSHES, help="sink flushes per writer")
    parser.add_argument("--rows-per-flush", type=int, default=ROWS_PER_FLUSH, help="metric rows per flush")
    parser.add_argument("--writes-only", action="store_true", help="only the write bench (no 100,000-run registry)")
    args = parser.parse_args(argv)
    writes = write_throughput(args.path.parent / (args.path.name + "-writes"), args.writers, args.flushes,
                              args.rows_per_flush)
    print(f"writes: {writes['rows_per_second']:,.0f} metric rows/s, {writes['commits_per_second']:,.0f} commits/s"
          f" ({args.writers} writers x {args.flushes} flushes of {args.rows_per_flush} rows; flush median"
          f" {writes['flush_median_ms']:.1f} ms, p99 {writes['flush_p99_ms']:.1f} ms)", file=sys.stderr)
    if args.writes_only:
        print(json.dumps({"writes": writes, "load_average": os.getloadavg()}, indent=2))
        return 0
    population = Population(runs=args.runs, metric_rows=args.metric_rows)
    kept = args.path / "population.json"
    if kept.exists() and {k: v for k, v in json.loads(kept.read_text()).items() if k in asdict(population)} != asdict(population):
        args.refill = True  # the kept registry was filled for another population
    if args.refill or not (args.path / "population.json").exists():
        if (args.path / "registry.db").exists():
            for suffix in ("", "-wal", "-shm"):
                Path(f"{args.path / 'registry.db'}{suffix}").unlink(missing_ok=True)
        print(f"filled in {fill(args.path, population):.0f} s", file=sys.stderr)
    result = {**report(args.path, args.repeats), "writes": writes}
    print(json.dumps(result, indent=2))
    for name, row in result["commands"].items():
        verdict = "ok" if row["seconds"] < row["target"] else "MISSED"
        print(f"{name:<20} {row['seconds']:6.2f} s  (empty registry {row['empty_registry_seconds']:.2f} s,"
              f" in-process {row['in_process_seconds']:.2f} s, target {row['target']:.1f} s) {verdict}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
