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


class BenchPrecision(str, Enum):
    auto = "auto"
    fp32 = "fp32"
    bf16 = "bf16"


class BenchIsa(str, Enum):
    native = "native"
    avx2 = "avx2"


def measures_bf16(precision: BenchPrecision, isa: BenchIsa = BenchIsa.native) -> bool:
    """auto: bf16 too where the CPU has bf16 matrix units (and --isa leaves them); bf16: required
    (else a usage error)."""
    from igx.cpu import BF16_FLAGS, bf16_units

    if precision is BenchPrecision.fp32:
        return False
    if isa is not BenchIsa.native:
        if precision is BenchPrecision.bf16:
            raise ConfigError(f"--precision bf16 is unavailable with --isa {isa.value}: {isa.value.upper()} has no "
                              "bf16 matrix instructions; use --precision fp32 or auto, or --isa native")
        return False
    if not bf16_units():
        if precision is BenchPrecision.bf16:
            raise ConfigError(f"--precision bf16 is unavailable: this CPU has no bf16 matrix units "
                              f"({' or '.join(BF16_FLAGS)}); use --precision fp32 or auto")
        return False
    return True


def check_arguments(precision: BenchPrecision, isa: BenchIsa, repeats: Optional[int], seconds: Optional[float],
                    burn_in: Optional[int], core: Optional[int]) -> None:
    measures_bf16(precision, isa)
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
    vizdoom: bool = typer.Option(False, "--vizdoom", help="ViZDoom only: env steps/s per core and ELF training frames/s on monster_room_1: one worker, each of its levers undone in turn, bf16 (per --precision), one worker per core side by side, and the arithmetic of an update against this core's product peak, the ceiling it puts on frames/s (several minutes: one ELF update is 4,096 recurrent frames)."),
    precision: BenchPrecision = typer.Option(
        BenchPrecision.auto, "--precision",
        help="auto: fp32, and bf16 too where the CPU has bf16 matrix units (AMX, AVX-512 BF16); fp32: fp32 only; "
             "bf16: require the bf16 figures (exit 2 without such units). fp32 is always measured."),
    isa: BenchIsa = typer.Option(
        BenchIsa.native, "--isa",
        help="Instruction set of every measuring process, SB3's too: native (this CPU's own) or avx2 (torch, MKL "
             "and oneDNN capped at AVX2, to measure on an AVX-512 machine what a CPU with AVX2 only would run; "
             "no bf16). The report names the kernels each measurement ran."),
) -> None:
    """Env steps/s and training frames/s of igx against SB3 PPO, time shares, memory, Figure-2 hours
    (--vizdoom: ViZDoom's env steps/s per core and ELF's training frames/s, one and two workers,
    with the most frames/s the arithmetic of an update allows on this core)."""
    check_arguments(precision, isa, repeats, seconds, burn_in, core)
    from igx.bench.report import render
    from igx.bench.runner import make_options, run_all
    from igx.bench.summary import summarise

    if vizdoom:
        bench_vizdoom(quick, repeats, seconds, core, as_json, bf16=measures_bf16(precision, isa), isa=isa.value)
        return
    options = make_options(quick, repeats, seconds, burn_in, core, bf16=measures_bf16(precision, isa), isa=isa.value)
    summary = summarise(run_all(options, progress=output.notice), options)
    if as_json:
        output.print_json(summary)
    else:
        sys.stdout.write(render(summary))


def bench_vizdoom(quick: bool, repeats: Optional[int], seconds: Optional[float], core: Optional[int],
                  as_json: bool, bf16: bool, isa: str) -> None:
    from igx.bench.report import render_vizdoom
    from igx.bench.runner import make_options, run_vizdoom
    from igx.bench.summary import vizdoom_summary

    options = make_options(quick, repeats, seconds, 0, core, bf16=bf16, isa=isa)
    summary = vizdoom_summary(run_vizdoom(options, progress=output.notice), options)
    if as_json:
        output.print_json(summary)
    else:
        sys.stdout.write(render_vizdoom(summary))
