"""`igx bench`: training and env speed on this machine, side by side with Stable-Baselines3.

Everything heavy (torch, SB3, the measurements) is imported inside the command, so registering
it costs `igx ls` nothing.
"""

from __future__ import annotations

import importlib.util
import sys
from enum import Enum
from typing import Optional

import typer

from igx.cli import output
from igx.errors import ConfigError


class Precision(str, Enum):
    fp32 = "fp32"
    bf16 = "bf16"


def check_arguments(precision: Precision, repeats: Optional[int], seconds: Optional[float], burn_in: Optional[int],
                    core: Optional[int]) -> None:
    if precision is Precision.bf16:
        raise ConfigError("--precision bf16 is not available in this build: the trainer trains in fp32 only")
    if repeats is not None and repeats < 1:
        raise ConfigError(f"--repeats must be at least 1, got {repeats}")
    if seconds is not None and not seconds > 0:
        raise ConfigError(f"--seconds must be positive, got {seconds}")
    if burn_in is not None and burn_in < 0:
        raise ConfigError(f"--burn-in must be 0 or more, got {burn_in}")
    if importlib.util.find_spec("stable_baselines3") is None:
        raise ConfigError("igx bench compares against Stable-Baselines3, which is not installed: "
                          "pip install 'igx[bench]'")
    if core is not None:
        from igx.bench.runner import usable_cores

        if core not in usable_cores():
            raise ConfigError(f"--core {core} is not one this process may use: {usable_cores()}")


def bench_command(
    quick: bool = typer.Option(False, "--quick", help="A smaller version of every measurement (about a minute)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object naming every comparison."),
    repeats: Optional[int] = typer.Option(None, "--repeats", help="Timed windows per figure, whose median is reported (default 5; --quick 3)."),
    seconds: Optional[float] = typer.Option(None, "--seconds", help="Length of one timed window in seconds (default 2; --quick 0.5)."),
    burn_in: Optional[int] = typer.Option(None, "--burn-in", help="Untimed training updates before timing (default 32, where Adam's state has reached its steady, slower regime; --quick 0)."),
    core: Optional[int] = typer.Option(None, "--core", help="Core every measuring process is pinned to (default: the last usable one)."),
    precision: Precision = typer.Option(Precision.fp32, "--precision", help="Training precision; only fp32 exists in this build."),
) -> None:
    """Env steps/s and training frames/s of igx against SB3 PPO, time shares, memory, Figure-2 hours."""
    check_arguments(precision, repeats, seconds, burn_in, core)
    from igx.bench.report import render
    from igx.bench.runner import make_options, run_all
    from igx.bench.summary import summarise

    options = make_options(quick, repeats, seconds, burn_in, core)
    summary = summarise(run_all(options, progress=output.notice), options)
    if as_json:
        output.print_json(summary)
    else:
        sys.stdout.write(render(summary))
