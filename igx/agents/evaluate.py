"""Evaluation: fresh evaluation envs, a fixed number of whole episodes each, sampled actions.

No bias toward short episodes and no discarded episodes (docs/decisions.md "Evaluation runs whole
episodes on fresh environments"). Minigrid and the graph
examples run one env per episode (512 envs, one episode each); ViZDoom runs a pool of 16 engines
for 8 episodes each (128 engines in one process would not fit), which keeps both properties: every
env contributes the same number of complete episodes. The evaluator has its own env pool (env j
seeded from SeedSequence([seed, 1, j]); their generators continue across evaluations) and its own
torch generator, so evaluating never perturbs training. Nothing learns during an evaluation, so a
feed-forward policy's logits on an input are the same at every step of it: `EvalLogits` computes
them once per distinct input of the whole evaluation (docs/decisions.md "An evaluation computes
each input's logits once"); actions are still drawn per env.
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


def recurrent_logits(network, obs: dict[str, np.ndarray], memory: torch.Tensor):
    """(logits, memory after) of a recurrent network's step on the rows of `obs`."""
    logits, _, _, memory_after = network.step(to_tensors(obs), memory)
    return logits, memory_after


class EvalLogits:
    """A feed-forward policy's logits over one evaluation, by input key (the network's own
    `input_keys`: equal exactly where the inputs are), computed where an input first shows.

    A Minigrid evaluation of a trained policy steps 512 envs a few dozen times through a few
    dozen to a few hundred distinct inputs: most steps show nothing new, so most steps run no
    network at all. A new input's logits come from a pass over that step's new inputs, as the
    per-step pass over its distinct inputs computed them before: equal to a full pass to rounding.
    """

    def __init__(self, network):
        self.network = network
        self.keys = np.empty(0, dtype=np.int64)  # sorted
        self.slots = np.empty(0, dtype=np.int64)  # row of `logits` of each of `keys`
        self.logits: torch.Tensor | None = None

    def __call__(self, obs: dict[str, np.ndarray]) -> torch.Tensor:
        keys = self.network.input_keys(obs)
        where = self.find(keys)
        missing = where < 0
        if missing.any():
            self.add(obs, keys, np.flatnonzero(missing))
            where = self.find(keys)
        return self.logits[torch.from_numpy(where)]

    def find(self, keys: np.ndarray) -> np.ndarray:
        """Each key's row of `logits`, -1 where the table does not hold it."""
        if not len(self.keys):
            return np.full(len(keys), -1, dtype=np.int64)
        at = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        return np.where(self.keys[at] == keys, self.slots[at], -1)

    def add(self, obs: dict[str, np.ndarray], keys: np.ndarray, rows: np.ndarray) -> None:
        new_keys, first = np.unique(keys[rows], return_index=True)
        picked = rows[first]
        logits = self.network.policy_logits(to_tensors({k: v[picked] for k, v in obs.items()}))
        start = 0 if self.logits is None else len(self.logits)
        self.logits = logits if self.logits is None else torch.cat([self.logits, logits])
        keys_now = np.concatenate([self.keys, new_keys])
        order = np.argsort(keys_now, kind="stable")
        self.keys = keys_now[order]
        self.slots = np.concatenate([self.slots, np.arange(start, start + len(new_keys))])[order]


@torch.no_grad()
def evaluate(network: ActorCritic, env, generator: torch.Generator, frames: int, episodes: int | None = None) -> EvalResult:
    """`episodes` episodes on `env`'s N envs, episodes / N each (N = episodes by default). Only the
    envs whose episodes the evaluation still waits for step (`step_envs`): the others stand."""
    n = env.num_envs
    episodes = n if episodes is None else episodes
    remaining = np.full(n, episodes // n, dtype=np.int64)
    obs, memory = env.reset(), network.initial_memory(n)
    rows = np.flatnonzero(remaining > 0)  # the envs the evaluation waits for; `obs` holds their rows
    obs = {k: v[rows] for k, v in obs.items()}
    table = None if network.recurrent else EvalLogits(network)
    running_return, running_length = np.zeros(n), np.zeros(n, dtype=np.int64)
    returns, lengths, successes = [], [], []  # arrays of the envs ended at each step, in env order
    while len(rows):
        if table is not None:
            logits = table(obs)
        else:
            logits, memory[rows] = recurrent_logits(network, obs, memory[rows])
        obs, reward, terminated, truncated, info = env.step_envs(rows, sample_actions(logits, generator).numpy())
        running_return[rows] += reward
        running_length[rows] += 1
        ended = terminated | truncated
        if ended.any():
            done = rows[ended]
            returns.append(running_return[done])
            lengths.append(running_length[done])
            successes.append(info["success"][ended].astype(bool))
            running_return[done], running_length[done] = 0.0, 0
            remaining[done] -= 1
            if memory is not None:
                memory[done] = 0.0
            waiting = remaining[rows] > 0
            rows, obs = rows[waiting], {k: v[waiting] for k, v in obs.items()}
    returns, lengths, successes = (np.concatenate(parts) for parts in (returns, lengths, successes))
    return EvalResult(
        frames=frames,
        return_mean=float(np.mean(returns)),
        return_std=float(np.std(returns)),
        episode_length_mean=float(np.mean(lengths)),
        success_rate=float(np.mean(successes)),
        episodes=len(returns),
    )
