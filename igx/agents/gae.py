"""Generalised advantage estimation with terminations and truncations told apart.

Reaching the time limit is a truncation, and GAE bootstraps through it with the value of the true
final observation; only a termination stops the bootstrap (docs/decisions.md "Minigrid time limit
is a truncation"; tests/agents/test_gae.py).
"""

from __future__ import annotations

import numpy as np
import torch


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and lambda-returns for a (T, N) rollout.

    `next_values[t]` is V(s_{t+1}) of the same episode: the next stored observation, or the final
    observation's value where the episode was truncated at t (ignored where it terminated).

        delta_t = r_t + gamma * V(s_{t+1}) * (1 - terminated_t) - V(s_t)
        A_t     = delta_t + gamma * lam * (1 - done_t) * A_{t+1},   done = terminated | truncated
    """
    steps = rewards.shape[0]
    not_terminated = 1.0 - terminated.float()
    continues = (1.0 - (terminated | truncated).float()).numpy()
    deltas = (rewards + gamma * next_values * not_terminated - values).detach().numpy()
    # The backward recursion in numpy: T steps of three small elementwise operations, which cost
    # torch's dispatch a few microseconds each (2% of a 10-seed update). The same IEEE float32
    # operations in the same order, a Python float scaling an array as it scales a tensor, so the
    # advantages are bit-identical to the torch loop's (tests/agents/test_gae.py).
    decay = gamma * lam
    advantages = np.zeros_like(deltas)
    running = np.zeros_like(deltas[0])
    for t in reversed(range(steps)):
        running = deltas[t] + decay * continues[t] * running
        advantages[t] = running
    advantages_t = torch.from_numpy(advantages)
    return advantages_t, values + advantages_t
