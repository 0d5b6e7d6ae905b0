"""What `igx run` and `igx resume` check before anything is queued: counts, overrides, intervals.

A refused command leaves the registry as it was: every check here runs before the first write.
"""

from __future__ import annotations

import os
from enum import Enum

import typer

from igx.cli import output
from igx.cli.seeds import MAX_SEEDS
from igx.errors import ConfigError

MAX_JOBS = 1_024  # worker processes (and torch threads each) on one machine: more is a typo too
MAX_THREADS = 1_024
PROGRESS_EVERY_ENV = "IGX_PROGRESS_EVERY"
PROGRESS_EVERY_SECONDS = 30.0
MAX_PROGRESS_EVERY = 7 * 86400.0

JOBS_OPTION = typer.Option(None, "--jobs", "-j", help="Worker processes (default: the cores this process may run on,"
                                                        " its CPU affinity: what taskset or a scheduler left it).")
THREADS_OPTION = typer.Option(1, "--threads-per-run", help="torch threads per worker process.")
BATCH_SEEDS_OPTION = typer.Option(
    None, "--batch-seeds",
    help="Runs a worker trains together, in one stacked pass (results do not change): seeds of one "
         "configuration, and on Minigrid one configuration's runs on several maps. "
         "Default: 20 for Minigrid and the graph examples, 1 for ViZDoom; fewer when --jobs would idle.")
PROGRESS_EVERY_OPTION = typer.Option(
    None, "--progress-every", metavar="SECONDS",
    help=f"When stderr is no terminal (nohup, slurm, a redirect): every SECONDS, one plain line"
         f" 'name frames/total status last-eval' per running run and per other run whose line changed;"
         f" 0: none. Default ${PROGRESS_EVERY_ENV}, else {PROGRESS_EVERY_SECONDS:g}. A terminal shows the"
         f" live table instead.")


class Precision(str, Enum):
    fp32 = "fp32"
    bf16 = "bf16"


def default_jobs() -> int:
    """A worker a core this process may use: under `taskset -c 0` or a cluster's CPU set the
    machine's count would start more single-thread workers than cores."""
    from igx.cpu import usable_cores

    return max(1, len(usable_cores()))


def open_registry():
    from igx.runs import paths
    from igx.runs.registry import Registry

    if not paths.url_is_explicit():
        paths.ensure_home()
    return Registry()


# The options that set one configuration key each; `--set KEY=...` of the same key is refused with them.
KEY_OPTIONS = {"frames": "--frames", "eval_every": "--eval-every", "eval_episodes": "--eval-episodes",
               "precision": "--precision"}


def build_overrides(frames, eval_every, eval_episodes, sets: list[str], precision: Precision | None = None) -> dict:
    """The configuration overrides of `--set` and of the options that set one key each. One key
    set both ways is refused: which one wins would be a rule to remember, not a choice made."""
    from igx.agents.config import parse_overrides

    overrides: dict = parse_overrides(sets or [])
    given = {"frames": frames, "eval_every": eval_every, "eval_episodes": eval_episodes,
             "precision": precision.value if precision is not None else None}
    for key, value in given.items():
        if value is None:
            continue
        if key in overrides:
            raise ConfigError(f"--set {key}={overrides[key]} and {KEY_OPTIONS[key]} {value} both set {key}:"
                              " give one of them")
        overrides[key] = value
    if overrides.get("precision") == "bf16":
        warn_without_bf16_units()
    return overrides


def warn_without_bf16_units() -> None:
    from igx.cpu import BF16_FLAGS, bf16_units

    if not bf16_units():
        output.notice(f"this CPU has no bf16 matrix units ({' or '.join(BF16_FLAGS)}): bf16 training works, "
                      "emulated, and is slower than fp32 here")


def check_counts(jobs: int | None, batch_seeds: int | None, threads: int) -> None:
    for flag, value, high in (("--jobs", jobs, MAX_JOBS), ("--batch-seeds", batch_seeds, MAX_SEEDS)):
        if value is not None:
            check_range(flag, value, 1, high)
    check_range("--threads-per-run", threads, 1, MAX_THREADS)


def check_range(flag: str, value: int, low: int, high: int) -> None:
    if value < low:
        raise ConfigError(f"{flag} must be at least {low} (valid: {low}..{high}), got {value}")
    if value > high:
        raise ConfigError(f"{flag} must be at most {high} (valid: {low}..{high}), got {value}")


def progress_every(option: float | None) -> float:
    """Seconds between plain progress lines: --progress-every, else $IGX_PROGRESS_EVERY, else 30; 0: none."""
    if option is not None:
        value, setting = option, "--progress-every"
    elif os.environ.get(PROGRESS_EVERY_ENV, "").strip():
        raw, setting = os.environ[PROGRESS_EVERY_ENV].strip(), PROGRESS_EVERY_ENV
        try:
            value = float(raw)
        except ValueError:
            raise ConfigError(f"{setting} must be a number of seconds (0: no progress lines), got {raw!r}") from None
    else:
        return PROGRESS_EVERY_SECONDS
    if not 0 <= value <= MAX_PROGRESS_EVERY:  # NaN fails both comparisons
        raise ConfigError(f"{setting} must lie in 0..{MAX_PROGRESS_EVERY:g} seconds (0: no progress lines),"
                          f" got {value:g}")
    return value


def help_paragraphs(text: str) -> str:
    """A docstring as Typer's Rich help shows it well: each paragraph one line (it keeps single
    line breaks, which wrap mid-sentence at the terminal's width)."""
    import inspect

    return "\n\n".join(" ".join(p.split()) for p in inspect.cleandoc(text).split("\n\n"))
