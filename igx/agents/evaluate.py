"""Evaluation: N fresh evaluation envs, exactly one episode each, sampled actions.

decisions.md: no bias toward short episodes and no discarded episodes; the evaluator has its own
env pool (env j seeded from SeedSequence([seed, 1, j]); their generators continue across
evaluations) and its own torch generator, so evaluating never perturbs training.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from igx.agents.nets import ActorCritic
from igx.agents.rollout import to_tensors
from igx.agents.sampling import sample_actions


@dataclass(frozen=True)
class EvalResult:
    frames: int
    return_mean: float
    return_std: float
    episode_length_mean: float
    success_rate: float
    episodes: int


@torch.no_grad()
def evaluate(network: ActorCritic, env, generator: torch.Generator, frames: int) -> EvalResult:
    n = env.num_envs
    obs = env.reset()
    active = np.ones(n, dtype=bool)
    returns = np.zeros(n, dtype=np.float64)
    lengths = np.zeros(n, dtype=np.int64)
    success = np.zeros(n, dtype=bool)
    while active.any():
        actions = np.zeros(n, dtype=np.int64)
        rows = np.flatnonzero(active)
        logits, _ = network(to_tensors({k: v[rows] for k, v in obs.items()}))
        actions[rows] = sample_actions(logits, generator).numpy()
        obs, reward, terminated, truncated, info = env.step(actions)
        returns[active] += reward[active]
        lengths[active] += 1
        ended = active & (terminated | truncated)
        success[ended] = info["success"][ended]
        active &= ~ended
    return EvalResult(
        frames=frames,
        return_mean=float(returns.mean()),
        return_std=float(returns.std()),
        episode_length_mean=float(lengths.mean()),
        success_rate=float(success.mean()),
        episodes=n,
    )
