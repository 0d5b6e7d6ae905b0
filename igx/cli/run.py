"""`igx run`: enqueue runs in the registry, start workers, watch them finish.

What to train comes from the options (--algo/--env or --figure 2, --seeds, --set ...) or from a
sweep file (--config, igx.cli.sweepfile); either way every option is checked and every group
resolved before anything is queued, and a command never ends with one of its runs still `queued`:
what it did not start is cancelled (`interrupted`), so a plain `igx resume` picks it up.
Execution (executors, storage, the outcome) is igx.cli.executing's and igx.cli.outcomes'.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.choices import complete_algorithm, complete_environment
from igx.cli.executing import (CPUS_PER_RUN_OPTION, EXECUTOR_OPTION, GPUS_PER_RUN_OPTION, RAY_ADDRESS_OPTION,
                               STORAGE_OPTION, ExecutorKind, Placement, batch_size, check_reachable,
                               check_storage, execute)
from igx.cli.outcomes import plan_seeds
from igx.cli.resume import resume_command
from igx.cli.run_options import (BATCH_SEEDS_OPTION, JOBS_OPTION, PROGRESS_EVERY_OPTION, THREADS_OPTION,
                                 Precision, build_overrides, check_counts, default_jobs, help_paragraphs,
                                 open_registry, progress_every)
from igx.cli.seeds import MAX_SEED, MAX_SEEDS, Seeds, parse_seeds
from igx.errors import ConfigError

# Importers of the names that lived here before the split (igx.cli's registration, manage.py's
# --storage, tests that replace `execute` in this module) keep finding them here.
__all__ = ["run_command", "resume_command", "execute", "ExecutorKind", "batch_size", "STORAGE_OPTION"]


def run_command(
    algo: Optional[list[str]] = typer.Option(None, "--algo", "-a", autocompletion=complete_algorithm, help="Algorithm id or alias (see `igx algos`); repeatable: every --algo x every --env."),
    env: Optional[list[str]] = typer.Option(None, "--env", "-e", autocompletion=complete_environment, help="Environment id or gymnasium id (see `igx envs`); repeatable."),
    figure: Optional[int] = typer.Option(None, "--figure", help="Queue the paper's Figure-2 grid (every panel x the 9 algorithms); --algo/--env narrow it."),
    minigrid: bool = typer.Option(False, "--minigrid", help="With --figure 2: only the eight Minigrid panels."),
    vizdoom: bool = typer.Option(False, "--vizdoom", help="With --figure 2: only the two ViZDoom panels."),
    config_file: Optional[Path] = typer.Option(
        None, "--config", metavar="SWEEP.toml",
        help="Queue the sweep a TOML file describes (algorithms, environments, seeds, frames, eval_every, "
             "eval_episodes, precision, a \\[set] table; a list is a grid); not with the options that say what to "
             "train. `igx show ID --toml` writes a run in this format."),
    seeds: Optional[str] = typer.Option(
        None, "--seeds", "-n", metavar="N|A..B",
        help=f"N: seeds 0..N-1 (1..{MAX_SEEDS}); A..B: seeds A to B inclusive (e.g. 3..9). Default: seed 0. "
             "More seeds later add the missing ones."),
    seed: Optional[int] = typer.Option(None, "--seed", help=f"One seed (0..{MAX_SEED}), e.g. --seed 7."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Training frames per run (default 2^20), rounded up to whole updates."),
    eval_every: Optional[int] = typer.Option(
        None, "--eval-every",
        help="Evaluate every N frames (default 8192; ViZDoom 65536), rounded up to whole updates; "
             "the initial network (frame 0) and the final policy are always evaluated too."),
    eval_episodes: Optional[int] = typer.Option(
        None, "--eval-episodes", help="Episodes per evaluation (default 512; ViZDoom 128), each run to its end."),
    sets: Optional[list[str]] = typer.Option(
        None, "--set", help="Override any configuration key: --set lr=5e-4 (repeatable); not a key that --frames, "
                            "--eval-every, --eval-episodes or --precision also sets."),
    precision: Optional[Precision] = typer.Option(
        None, "--precision",
        help="fp32 (default) or bf16: the matrix products of the updates and of acting in bf16 (fast on "
             "CPUs with AMX or AVX-512 BF16; evaluation stays fp32); a different configuration, so a group of its own."),
    jobs: Optional[int] = JOBS_OPTION,
    batch_seeds: Optional[int] = BATCH_SEEDS_OPTION,
    threads_per_run: int = THREADS_OPTION,
    executor: ExecutorKind = EXECUTOR_OPTION,
    ray_address: Optional[str] = RAY_ADDRESS_OPTION,
    cpus_per_run: Optional[float] = CPUS_PER_RUN_OPTION,
    gpus_per_run: Optional[float] = GPUS_PER_RUN_OPTION,
    storage: Optional[Path] = STORAGE_OPTION,
    progress: Optional[float] = PROGRESS_EVERY_OPTION,
) -> None:
    """Train ALGO on ENV for N seeds (or the Figure-2 grid, or a sweep file); re-running the same command resumes or skips what exists.

    Runs of the sweep that another igx command is training are waited for, and count in the exit
    code: 0 only when every run of the sweep finished. A stalled run (see `igx resume --help`) is
    reported and left alone. Ctrl-C checkpoints this command's runs; those it never started are
    marked interrupted, and `igx resume` (or the same `igx run`) continues all of them.
    """
    from igx.cli.live import StopSignals
    from igx.cli.sweepfile import read_sweep

    if config_file is not None:
        refuse_with_config(config_file, {"--algo": algo, "--env": env, "--figure": figure, "--minigrid": minigrid,
                                         "--vizdoom": vizdoom, "--seeds": seeds, "--seed": seed, "--frames": frames,
                                         "--eval-every": eval_every, "--eval-episodes": eval_episodes,
                                         "--set": sets, "--precision": precision})
        sweep = read_sweep(config_file)
        chosen, points, source = sweep.seeds, sweep.points, f"{config_file}: "
    else:
        chosen = parse_seeds(seeds, seed)
        points, source = command_points(algo, env, figure, minigrid, vizdoom,
                                        build_overrides(frames, eval_every, eval_episodes, sets, precision)), ""
    check_counts(jobs, batch_seeds, threads_per_run)
    every = progress_every(progress)
    placement = Placement(executor, ray_address, cpus_per_run, gpus_per_run, storage)
    resolved = resolve_points(points, source)  # all checked before any write
    root = check_storage(placement.storage)
    with StopSignals() as stop:
        registry = open_registry()
        for _, config in resolved:
            check_reachable(registry, registry.group_runs(config.group), root)
        to_train: list[str] = []
        others: list[str] = []
        for target, config in resolved:
            train, rest = enqueue(registry, target, config, chosen)
            to_train, others = to_train + train, others + rest
        code = execute(registry, to_train, jobs or default_jobs(), batch_seeds, threads_per_run, placement,
                       others=others, stop=stop, progress_every=every)
    raise typer.Exit(code)


# what a sweep file says instead of each option, for the message refusing the two together
IN_THE_FILE = {"--algo": "algorithms = [...]", "--env": "environments = [...]",
               "--figure": "algorithms and environments", "--minigrid": "environments = [...]",
               "--vizdoom": "environments = [...]", "--seeds": "seeds = ...", "--seed": "seed = ...",
               "--frames": "frames = ...", "--eval-every": "eval_every = ...", "--eval-episodes": "eval_episodes = ...",
               "--set": "its [set] table", "--precision": "precision = ..."}


def refuse_with_config(path: Path, given: dict) -> None:
    """--config says what to train: an option saying it too is refused (no precedence to remember)."""
    for option, value in given.items():
        if value is not None and value is not False and value != [] and value != ():  # --seed 0 is given
            raise ConfigError(f"--config {path} and {option} both say what to train: write it in the file"
                              f" ({IN_THE_FILE[option]}) or leave {option} out")


def command_points(algo, env, figure, minigrid, vizdoom, overrides: dict) -> list:
    from igx.cli.sweep import targets_for
    from igx.cli.sweepfile import SweepPoint

    return [SweepPoint(target, overrides) for target in targets_for(algo, env, figure, minigrid, vizdoom)]


def resolve_points(points, source: str = "") -> list:
    """(target, resolved configuration) of each point, once per group: two points of a grid that
    resolve to the same configuration (lr = [1e-3, 0.001]) are one group, queued once."""
    resolved, seen = [], set()
    for point in points:
        try:
            config = resolve_target(point.target, point.overrides)
        except ConfigError as exc:
            raise ConfigError(f"{source}{exc}") from None
        if config.group in seen:
            output.notice(f"{source}{point.target.env} x {point.target.algo} with {point.overrides}: the same"
                          f" configuration as a group already listed ({config.group}), queued once")
            continue
        seen.add(config.group)
        resolved.append((point.target, config))
    return resolved


def resolve_target(target, overrides: dict):
    from igx.agents.config import resolve

    resolved = resolve(target.algo, target.env, target.family, overrides)
    for line in resolved.notices:
        output.notice(f"{target.env} x {target.algo}: {line}")
    return resolved


def enqueue(registry, target, resolved, seeds: Seeds) -> tuple[list[str], list[str]]:
    """Add the group's seeds (existing ones are kept) and say what happens to each:
    (ids to train, the group's other ids)."""
    from igx.runs.records import NewRun

    new = [NewRun(group=resolved.group, algo=target.algo, env=target.env, seed=s,
                  frames_total=int(resolved.config["frames"]), config={**resolved.config, "seed": s})
           for s in seeds.values()]
    runs = registry.add_runs(new)
    output.notice(f"group {resolved.group}: {target.env} x {target.algo}, {seeds.describe()}, "
                  f"{resolved.config['frames']} frames each")
    to_train, others, report = plan_seeds(registry, runs)
    for line in report:
        output.notice(line)
    return to_train, others


run_command.__doc__ = help_paragraphs(run_command.__doc__)
