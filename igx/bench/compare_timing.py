"""`python -m igx.bench.compare_timing`: time `igx compare --figure 2` and `igx ls` on a full Figure-2 registry.

Fills a temporary registry through the public API (add_runs, claim, add_evaluations, set_status)
with 720 runs (8 maps x 9 algorithms x 10 seeds) of 128 evaluation points each
(`registry_fill.py`), then times: the Figure-2 pipeline in this process (what the command does
after start-up, default 2,000 resamples), and the commands as a user starts them
(`python -m igx ...`, interpreter start and imports included). Targets: compare --figure 2 under
5 s, ls under 0.5 s.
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

from igx.bench.registry_fill import fill_figure2_registry

COMPARE_TARGET_S, LS_TARGET_S = 5.0, 0.5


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
    parser = argparse.ArgumentParser(prog="python -m igx.bench.compare_timing", description=__doc__.split("\n\n")[0])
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
