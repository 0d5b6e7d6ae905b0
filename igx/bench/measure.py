"""Every measurement a child process can run, by name (the child's task says which, with what).

Each returns plain JSON data; timing samples stay in it so the parent can take medians. SB3 is
imported only by the measurements that need it.
"""

from __future__ import annotations

from typing import Callable

from igx.bench.timing import median


def measure_env_steps(ns: list[int], seconds: float, repeats: int, map_id: str = "late_explore") -> dict:
    """igx's MinigridVecEnv against the Farama env under SyncVectorEnv, per N (environments' bench)."""
    from environments.minigrid.bench import bench_env_steps

    runs = [bench_env_steps(ns=tuple(ns), seconds=seconds, map_id=map_id, sync_max_n=max(ns))
            for _ in range(repeats)]
    by_n = {}
    for index, n in enumerate(ns):
        vec = [run["results"][index]["vec_steps_per_s"] for run in runs]
        sync = [run["results"][index]["sync_steps_per_s"] for run in runs]
        by_n[str(n)] = {
            "igx_vec_steps_per_s": median(vec),
            "sync_vector_env_steps_per_s": median(sync),
            "speedup": median(vec) / median(sync),
            "samples": {"igx_vec": vec, "sync_vector_env": sync},
        }
    return {"map_id": map_id, "by_n": by_n}


def igx_training(**params) -> dict:
    from igx.bench.training import measure_igx_training

    return measure_igx_training(**params)


def igx_profile(**params) -> dict:
    from igx.bench.training import profile_igx_training

    return profile_igx_training(**params)


def igx_evaluation(**params) -> dict:
    from igx.bench.training import measure_evaluation

    return measure_evaluation(**params)


def igx_trained_group(**params) -> dict:
    from igx.bench.trained import measure_trained_group

    return measure_trained_group(**params)


def igx_trained_batch(**params) -> dict:
    from igx.bench.trained import measure_trained_batch

    return measure_trained_batch(**params)


def igx_worker_costs(**params) -> dict:
    from igx.bench.worker_costs import measure_worker_costs

    return measure_worker_costs(**params)


def arithmetic(**params) -> dict:
    from igx.bench.arithmetic import measure_arithmetic

    return measure_arithmetic(**params)


def sb3_training(**params) -> dict:
    from igx.bench.sb3_baseline import measure_sb3_training

    return measure_sb3_training(**params)


def sb3_profile(**params) -> dict:
    from igx.bench.sb3_baseline import profile_sb3_training

    return profile_sb3_training(**params)


def vizdoom_env_steps(env_id: str, n: int, seconds: float) -> dict:
    """ViZDoom engines stepped from one process pinned to one core (the engines with it)."""
    from environments.vizdoom.bench import steps_per_second

    return {"env_id": env_id, "n": n, "steps_per_s_per_core": steps_per_second(env_id, n, seconds, pinned=True)}


def vizdoom_training(**params) -> dict:
    from igx.bench.training import measure_igx_training

    return measure_igx_training(**params)


MEASUREMENTS: dict[str, Callable[..., dict]] = {
    "vizdoom_env_steps": vizdoom_env_steps,
    "vizdoom_training": vizdoom_training,
    "env_steps": measure_env_steps,
    "igx_training": igx_training,
    "igx_profile": igx_profile,
    "igx_evaluation": igx_evaluation,
    "igx_trained_group": igx_trained_group,
    "igx_trained_batch": igx_trained_batch,
    "igx_worker_costs": igx_worker_costs,
    "arithmetic": arithmetic,
    "sb3_training": sb3_training,
    "sb3_profile": sb3_profile,
}
