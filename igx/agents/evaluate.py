"""Evaluation: fresh evaluation envs, a fixed number of whole episodes each, sampled actions.

No bias toward short episodes and no discarded episodes (docs/decisions.md "Evaluation runs whole
episodes on fresh environments"). Minigrid and the graph
examples run one env per episode (512 envs, one episode each); ViZDoom runs a pool of 16 engines
for 8 episodes each (128 engines in one process would not fit), which keeps both properties: every
env contributes the same number of complete episodes. The evaluator has its own env pool (env j
seeded from SeedSequence([seed, 1, j]); their generators continue across evaluations) and its own
torch generator, so evaluating never perturbs training. Each step computes the policy once per
distinct observation (`policy_logits`); actions are still drawn per env.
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


def policy_logits(network, obs: dict[str, np.ndarray], memory: torch.Tensor | None):
    """(logits, memory after) of the rows of `obs`. A feed-forward network runs its policy head
    only (nothing else is read) and once per distinct input: a Minigrid batch of 512 envs shows far
    fewer distinct 3x3 views than envs. Rows get equal keys exactly where the network reads equal
    inputs (tests/agents/test_evaluate_distinct.py), so the logits are those of a full pass."""
    if memory is not None or getattr(network, "recurrent", False):
        logits, _, _, memory_after = network.step(to_tensors(obs), memory)
        return logits, memory_after
    _, first, inverse = np.unique(network.input_keys(obs), return_index=True, return_inverse=True)
    distinct = network.policy_logits(to_tensors({k: v[first] for k, v in obs.items()}))
    return distinct[torch.from_numpy(inverse.reshape(-1))], None


@torch.no_grad()
def evaluate(network: ActorCritic, env, generator: torch.Generator, frames: int, episodes: int | None = None) -> EvalResult:
    """`episodes` episodes on `env`'s N envs, episodes / N each (N = episodes by default)."""
    n = env.num_envs
    episodes = n if episodes is None else episodes
    remaining = np.full(n, episodes // n, dtype=np.int64)
    obs, memory = env.reset(), network.initial_memory(n)
    running_return, running_length = np.zeros(n), np.zeros(n, dtype=np.int64)
    returns, lengths, successes = [], [], []
    while remaining.any():
        active = remaining > 0
        rows = np.flatnonzero(active)
        actions = np.zeros(n, dtype=np.int64)
        logits, memory_after = policy_logits(network, {k: v[rows] for k, v in obs.items()},
                                             None if memory is None else memory[rows])
        actions[rows] = sample_actions(logits, generator).numpy()
        obs, reward, terminated, truncated, info = env.step(actions)
        running_return[active] += reward[active]
        running_length[active] += 1
        ended = active & (terminated | truncated)
        for i in np.flatnonzero(ended):
            returns.append(running_return[i])
            lengths.append(running_length[i])
            successes.append(bool(info["success"][i]))
        running_return[ended], running_length[ended] = 0.0, 0
        remaining[ended] -= 1
        if memory is not None:
            memory[rows] = memory_after
            memory[torch.from_numpy(terminated | truncated)] = 0.0
    return EvalResult(
        frames=frames,
        return_mean=float(np.mean(returns)),
        return_std=float(np.std(returns)),
        episode_length_mean=float(np.mean(lengths)),
        success_rate=float(np.mean(successes)),
        episodes=len(returns),
    )
