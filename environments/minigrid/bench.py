"""Env steps per second: ``MinigridVecEnv`` against the Farama env under gymnasium's ``SyncVectorEnv``.

Both get the same random actions (toggle and done about 2% each, the other five actions uniform, so
episodes end by ``done``, ``toggle`` and truncation as in the replay test), and both produce expert
labels and full observations on every step. Everything runs in one thread (numpy's elementwise
operations and integer indexing are single-threaded; no BLAS call is involved). Actions are drawn
before timing, so only stepping is measured.

``SyncVectorEnv`` at N=4096 takes long to build and to step; it is measured for at most
``sync_seconds_4096`` seconds (default: half of ``seconds``), and skipped entirely when
``sync_max_n`` is below N (the result then says so under ``"note"``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

RARE_ACTION_PROBABILITY = 0.02  # toggle (5) and done (6) each


def random_actions(rng: np.random.Generator, shape: int | tuple[int, ...]) -> np.ndarray:
    """int64 actions: toggle and done with probability 0.02 each, the other five uniform."""
    probabilities = np.full(7, (1.0 - 2 * RARE_ACTION_PROBABILITY) / 5)
    probabilities[5:] = RARE_ACTION_PROBABILITY
    return rng.choice(7, size=shape, p=probabilities).astype(np.int64)


def _steps_per_second(step, n: int, seconds: float, rng: np.random.Generator) -> float:
    actions = random_actions(rng, (64, n))
    for t in range(8):  # warm caches (layout tables, expert answers) before timing
        step(actions[t])
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for t in range(8):
            step(actions[(steps // n + t) % 64])
        steps += 8 * n
    return steps / elapsed


def bench_vec(map_id: str, n: int, seconds: float) -> float:
    from environments.minigrid.vector import MinigridVecEnv

    env = MinigridVecEnv(map_id, list(range(n)))
    env.reset()
    return _steps_per_second(env.step, n, seconds, np.random.default_rng(0))


def bench_sync(map_id: str, n: int, seconds: float) -> float:
    import gymnasium

    from environments.minigrid.env import ImpossiblyGoodEnv

    envs = gymnasium.vector.SyncVectorEnv(
        [lambda: ImpossiblyGoodEnv(map_id) for _ in range(n)],
        autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP,
    )
    envs.reset(seed=list(range(n)))
    try:
        return _steps_per_second(envs.step, n, seconds, np.random.default_rng(0))
    finally:
        envs.close()


def bench_env_steps(ns: tuple[int, ...] = (16, 256, 4096), seconds: float = 2.0, map_id: str = "late_explore",
                    sync_max_n: int = 4096, sync_seconds_4096: float | None = None) -> dict[str, Any]:
    """Steps/s per N for both paths and their ratio: ``{"map_id", "seconds", "results": [...]}``."""
    results = []
    for n in ns:
        row: dict[str, Any] = {"n": n, "vec_steps_per_s": bench_vec(map_id, n, seconds)}
        if n <= sync_max_n:
            sync_seconds = seconds if n < 4096 else (sync_seconds_4096 or seconds / 2)
            row["sync_steps_per_s"] = bench_sync(map_id, n, sync_seconds)
            row["speedup"] = row["vec_steps_per_s"] / row["sync_steps_per_s"]
            if sync_seconds != seconds:
                row["note"] = f"SyncVectorEnv measured for {sync_seconds:g} s (slow to build at this N)"
        else:
            row["note"] = f"SyncVectorEnv skipped at N={n} (sync_max_n={sync_max_n})"
        results.append(row)
    return {"map_id": map_id, "seconds": seconds, "threads": 1, "results": results}


def format_results(bench: dict[str, Any]) -> str:
    lines = [f"map {bench['map_id']}, {bench['seconds']:g} s per measurement, one thread",
             f"{'N':>6} {'MinigridVecEnv':>16} {'SyncVectorEnv':>15} {'speedup':>9}"]
    for row in bench["results"]:
        sync = f"{row['sync_steps_per_s']:>15,.0f}" if "sync_steps_per_s" in row else f"{'-':>15}"
        speedup = f"{row['speedup']:>8.1f}x" if "speedup" in row else f"{'-':>9}"
        lines.append(f"{row['n']:>6} {row['vec_steps_per_s']:>16,.0f} {sync} {speedup}"
                     + (f"  ({row['note']})" if "note" in row else ""))
    return "\n".join(lines)


def main() -> None:
    print(format_results(bench_env_steps()))


if __name__ == "__main__":
    main()
