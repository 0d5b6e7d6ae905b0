"""Env steps per second of ``VizdoomVecEnv`` in one process: ``python -m environments.vizdoom.bench``.

For N = 1 and N = 16 engines, unpinned and pinned. Pinned means this process and every engine run
on one core (the first core this process may use), which is fastest (docs/reference.md "Running
ViZDoom headless and fast"):
an engine is a child process that takes turns with Python over IPC, so one core does all the work
and the figure is steps/s per core. Unpinned, the OS may spread Python and the engines over
several cores; the figure is then steps/s of the process, not per core.

Actions are uniformly random (drawn before timing), so episodes end often (mostly by the
early-stop rules) and resets, image resizing and expert labels are all included, as in training.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np

from environments.vizdoom.vector import VizdoomVecEnv


def steps_per_second(env_id: str, n: int, seconds: float, pinned: bool) -> float:
    core = min(os.sched_getaffinity(0))
    previous = os.sched_getaffinity(0)
    if pinned:
        os.sched_setaffinity(0, {core})
    try:
        env = VizdoomVecEnv(env_id, list(range(n)), engine_core=core if pinned else None)
        try:
            return _time_steps(env, n, seconds)
        finally:
            env.close()
    finally:
        os.sched_setaffinity(0, previous)


def _time_steps(env: VizdoomVecEnv, n: int, seconds: float) -> float:
    actions = np.random.default_rng(0).integers(0, 4, size=(256, n))
    env.reset()
    for t in range(4):  # warm up
        env.step(actions[t])
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        env.step(actions[(steps // n) % len(actions)])
        steps += n
    return steps / elapsed


def bench(env_id: str = "monster_room_1", ns: tuple[int, ...] = (1, 16), seconds: float = 5.0) -> dict[str, Any]:
    rows = [{"n": n, "pinned": pinned, "steps_per_s": steps_per_second(env_id, n, seconds, pinned)}
            for n in ns for pinned in (False, True)]
    return {"env_id": env_id, "seconds": seconds, "cores_available": len(os.sched_getaffinity(0)), "results": rows}


def format_results(result: dict[str, Any]) -> str:
    lines = [f"{result['env_id']}, {result['seconds']:g} s per measurement, "
             f"{result['cores_available']} cores available",
             f"{'N':>4} {'pinned to 1 core':>17} {'steps/s':>10}"]
    for row in result["results"]:
        lines.append(f"{row['n']:>4} {'yes' if row['pinned'] else 'no':>17} {row['steps_per_s']:>10,.0f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="monster_room_1")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--n", type=int, nargs="+", default=[1, 16])
    args = parser.parse_args(argv)
    print(format_results(bench(args.env, tuple(args.n), args.seconds)))


if __name__ == "__main__":
    main()
