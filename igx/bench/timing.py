"""Timing windows, medians and peak memory: the small tools every measurement shares."""

from __future__ import annotations

import math
import statistics
import time
from typing import Callable


def timed_windows(step: Callable[[], int], seconds: float, repeats: int,
                  warm_up: Callable[[], object] | None = None) -> dict:
    """Rates (units/s) of `repeats` windows of whole steps, each at least `seconds` long.

    `step()` does one unit of work (an update, a learn call) and returns how many units (frames)
    it consumed. A warm-up (default: one step) runs first and is not timed: first calls pay for
    lazy initialisation (imports, allocator growth, layout tables) that a long run pays once.
    Rates per second of wall time are the figures; rates per second of this process's CPU time
    are kept beside them, because on a shared machine they suffer less from other processes
    taking turns on the core.
    """
    (warm_up or step)()
    return alternating_windows({"only": step}, seconds, repeats)["only"]


def alternating_windows(steps: dict[str, Callable[[], int]], seconds: float, repeats: int) -> dict[str, dict]:
    """`timed_windows` (without its warm-up) of several steps, taken in turn: each round times one
    window of every step, in order, so that their ratios are read within the same spells of a
    host whose speed drifts (a ratio of windows minutes apart carries the drift).
    "ratio_samples" in each step's result: its rate over the first step's, round by round."""
    found = {name: {"samples": [], "cpu_samples": [], "steps_per_window": []} for name in steps}
    for _ in range(repeats):
        for name, step in steps.items():
            units = []
            count, wall, cpu = timed_run(lambda: units.append(step()), seconds)
            found[name]["samples"].append(sum(units) / wall)
            found[name]["cpu_samples"].append(sum(units) / cpu)
            found[name]["steps_per_window"].append(count)
    first = found[next(iter(steps))]["samples"]
    for result in found.values():
        result["median"] = statistics.median(result["samples"])
        result["cpu_median"] = statistics.median(result["cpu_samples"])
        if len(steps) > 1:
            result["ratio_samples"] = [mine / theirs for mine, theirs in zip(result["samples"], first)]
    return found


def run_steps(step: Callable[[], object], count: int) -> None:
    for _ in range(count):
        step()


def timed_run(step: Callable[[], object], seconds: float) -> tuple[int, float, float]:
    """(steps, wall seconds, CPU seconds) of whole steps run for at least `seconds` of wall time."""
    steps, start, cpu_start = 0, time.perf_counter(), time.process_time()
    while steps == 0 or time.perf_counter() - start < seconds:
        step()
        steps += 1
    return steps, time.perf_counter() - start, time.process_time() - cpu_start


def timed_calls(call: Callable[[], object], repeats: int) -> list[float]:
    """Wall seconds of `repeats` calls, after one untimed warm-up call."""
    call()
    durations = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        durations.append(time.perf_counter() - start)
    return durations


def median(values) -> float:
    return float(statistics.median(values))


def finite_ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator > 0 and math.isfinite(denominator) else float("nan")


def peak_rss_mb() -> float:
    """This process's peak resident set size (VmHWM), in MiB; getrusage where /proc is absent."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    import sys

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0
