"""Comparing what vector envs return and hold (the environment tests' shared checks)."""

from __future__ import annotations

import numpy as np


def same_step(alone, rows, joined) -> bool:
    """Whether a step's five values `alone` are rows `rows` of the step `joined`."""
    obs, reward, terminated, truncated, info = alone
    j_obs, j_reward, j_terminated, j_truncated, j_info = joined
    return (all(np.array_equal(obs[k], j_obs[k][rows]) for k in obs)
            and all(np.array_equal(info["final_obs"][k], j_info["final_obs"][k][rows]) for k in obs)
            and np.array_equal(reward, j_reward[rows]) and np.array_equal(terminated, j_terminated[rows])
            and np.array_equal(truncated, j_truncated[rows]) and np.array_equal(info["success"], j_info["success"][rows]))


def same(a, b) -> bool:
    """Deep equality of state dicts: numpy arrays, rng states, nested lists and dicts."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return a == b
