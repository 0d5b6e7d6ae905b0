"""A group's collection of one stream as one (S, N) batch: feed-forward networks.

Every step is one stacked forward for all S seeds, one step of their env sets (joined where the
env type joins sets) and the bookkeeping of all S x N envs at once. Only what draws randomness
is per seed, each seed from its own generator in the order it draws alone (its action uniforms,
then its data policy's episode draws), and the few bootstrap values of truncated episodes are a
seed's own stack-of-one pass, as they are alone. A trainer alone takes this path with S = 1, so a
seed's rollout does not depend on what else shares its process. Each Collector's state (obs,
running episode sums, starts) is read at the start and written back at the end, so checkpoints
see exactly what the per-seed collection leaves.

Recurrent networks collect through `Collector.collection` (their memory is per seed and step).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from igx.agents.rollout import STEP_RECORDS, Collector, Rollout, build_rollout, pick, to_tensors

RECORDS = tuple(k for k in STEP_RECORDS if k not in ("obs", "memory"))  # obs kept as dicts; no memory


class GroupForward(Protocol):
    """What the group collection asks of the networks (given by `group.GroupAnswer`)."""

    def all(self, network: str, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits (S, N, A), values (S, N)) of every seed's network named `network` on its rows of obs."""

    def one(self, seed: int, network: str, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits, values) of seed `seed`'s network alone on (B, ...) rows."""


@torch.no_grad()
def collect_stacked(collectors: list[Collector], network: str, generators: list[torch.Generator],
                  forward: GroupForward, step_envs) -> list[Rollout]:
    """Each collector's rollout of `steps` steps under its data policy; `step_envs(actions (S, N))`
    steps the env sets and answers (obs, reward, terminated, truncated, info), all (S, N, ...)."""
    policies = [c.policy for c in collectors]
    act = type(policies[0]).act_stacked
    peer_network = policies[0].peer_network
    episodes = GroupEpisodes(collectors)
    records: dict[str, list] = {k: [] for k in RECORDS}
    observations: list[dict[str, torch.Tensor]] = []
    truncations: list[list] = [[] for _ in collectors]
    obs = stack_rows([c.obs for c in collectors])
    obs_t = to_tensors(obs)
    starts = torch.stack([c.starts for c in collectors])
    logits, values = forward.all(network, obs_t)
    for t in range(collectors[0].steps):
        peer_logits = forward.all(peer_network, obs_t)[0] if peer_network is not None else None
        actions, controlled = act(policies, obs_t, logits, generators, peer_logits)
        next_obs, reward, terminated, truncated, info = step_envs(actions.numpy())
        done = terminated | truncated
        next_obs_t = to_tensors(next_obs)
        next_logits, next_values = forward.all(network, next_obs_t)
        bootstrap = next_values.clone()
        for seed in np.flatnonzero(truncated.any(axis=1)):
            envs = torch.from_numpy(np.flatnonzero(truncated[seed]))
            final = {k: torch.from_numpy(np.ascontiguousarray(v[seed][truncated[seed]])) for k, v in info["final_obs"].items()}
            bootstrap[seed, envs] = forward.one(int(seed), network, final)[1]
            truncations[seed].append((t, envs, final))
        log_probs = torch.log_softmax(logits, dim=-1)  # once for the action taken and the expert's
        step = {"actions": actions, "log_probs": pick(log_probs, actions), "values": values,
                "next_values": bootstrap, "rewards": torch.from_numpy(reward.astype(np.float32)),
                "terminated": torch.from_numpy(terminated), "truncated": torch.from_numpy(truncated),
                "expert_log_prob": pick(log_probs, obs_t["expert"].long()), "controlled": controlled,
                "starts": starts}
        for key, value in step.items():
            records[key].append(value)
        observations.append(obs_t)
        episodes.track(reward, done, info["success"])
        for policy, ended, generator in zip(policies, done, generators):
            policy.episodes_ended(ended, generator)
        obs, obs_t, logits, values, starts = next_obs, next_obs_t, next_logits, next_values, torch.from_numpy(done)
    episodes.write_back(collectors)
    for seed, collector in enumerate(collectors):
        collector.obs = {k: v[seed] for k, v in obs.items()}
        collector.starts = starts[seed].clone()
    return split_by_seed(records, observations, obs_t, truncations, episodes.finished)


def stack_rows(per_seed: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Per-seed dicts of (N, ...) arrays -> one dict of (S, N, ...) arrays."""
    return {key: np.stack([obs[key] for obs in per_seed]) for key in per_seed[0]}


def split_by_seed(records, observations, last_obs, truncations, finished) -> list[Rollout]:
    """Per-step (S, N, ...) records -> one Rollout per seed, each with (T, N, ...) tensors of its
    own (stacked seed-major, so every seed's slice is contiguous)."""
    stacked = {k: torch.stack(v, dim=1) for k, v in records.items()}  # (S, T, N, ...)
    stacked_obs = {k: torch.stack([o[k] for o in observations], dim=1) for k in last_obs}
    return [build_rollout({**{k: v[seed] for k, v in stacked.items()}, "obs": {k: v[seed] for k, v in stacked_obs.items()}},
                          {k: v[seed] for k, v in last_obs.items()}, truncations[seed], finished[seed])
            for seed in range(len(truncations))]


class GroupEpisodes:
    """Running episode returns and lengths of S x N envs, and each seed's finished episodes."""

    def __init__(self, collectors: list[Collector]):
        self.running_return = np.stack([c.running_return for c in collectors])
        self.running_length = np.stack([c.running_length for c in collectors])
        self.finished = [{"returns": [], "lengths": [], "successes": []} for _ in collectors]

    def track(self, reward: np.ndarray, done: np.ndarray, success: np.ndarray) -> None:
        self.running_return += reward
        self.running_length += 1
        for seed, env in zip(*np.nonzero(done)):  # row-major: each seed's envs in order, as alone
            mine = self.finished[seed]
            mine["returns"].append(float(self.running_return[seed, env]))
            mine["lengths"].append(int(self.running_length[seed, env]))
            mine["successes"].append(bool(success[seed, env]))
        self.running_return[done] = 0.0
        self.running_length[done] = 0

    def write_back(self, collectors: list[Collector]) -> None:
        for seed, collector in enumerate(collectors):
            collector.running_return = self.running_return[seed].copy()
            collector.running_length = self.running_length[seed].copy()
